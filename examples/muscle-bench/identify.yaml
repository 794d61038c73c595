# Identify the muscle bench from the synthetic logs: pamid identify identify.yaml (run in
# this folder, after pamid synth synth.yaml). From scratch: no initial guesses, only the
# search ranges (model.py's defaults unless given below).
seed: 1
output_dir: runs/identify
model: {python: model.py:MuscleBench}
constants: {L0_mm: 200.0, p_atm_kPa: 101.3}     # measured on the rig

format:
  time: {column: time_s, unit: s}
  signals:
    p_cmd: {column: p_cmd_kPa, unit: kPa, reference: gauge, hold: zoh}   # regulator command
    x: {column: x_mm, unit: mm}                                          # contraction (laser / encoder)
    p: {column: p_kPa, unit: kPa, reference: gauge}                      # muscle pressure sensor

experiments:
  - {name: steps, log: logs/steps.csv}
  - {name: multisine, log: logs/multisine.csv}

parameters:
  # only n^2 m, c/m, Fc/m, b and tau shape the logs: the mass is weighed and held
  m: {fixed: 8.0}

simulator:
  step_ms: 5            # 2 RK4 steps per 10 ms sample

ga:
  population: 60
  generations: 30
  pc: 0.9
  pm: 0.5
  elite: 2
  tournament: 3
  polish: {enabled: true, method: least-squares}   # the logs' residuals: a few Jacobians from the GA's best

fitness:
  units: {x: mm, p: kPa}
  weights: {x: 10.0, p: 1.0}    # 0.05 mm of position noise weighs as much as 0.5 kPa of pressure
