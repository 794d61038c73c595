# A PID on the regulator holds the mass at a height: pamid control control.yaml (run in this
# folder); pamid tune-controller control.yaml tunes the gains. The plant is the model with the
# true parameters (after pamid identify identify.yaml, name its params.yaml instead).
seed: 1
output_dir: runs/control
model: {python: model.py:MuscleBench}
constants: {L0_mm: 200.0, p_atm_kPa: 101.3}

plant:
  parameters: truth.params.yaml
  track: x                     # the mass's height, mm in reports (the model's report unit)
  drive: p_cmd                 # the regulator command
  command: {unit: kPa, reference: gauge, p_atm_kPa: 101.3, range: [0, 600], initial: 280}
  noise: 0.05                  # mm (std), the height sensor

controller:
  type: pid
  gains: {kp: 8.0, ki: 40.0, kd: 0.2, tf: 0.02}   # kPa per mm of error (and per mm s, mm/s)
  bounds: {kp: [0, 40], ki: [0, 400], kd: [0, 2], tf: [0.005, 0.1]}

simulation:
  sample_time_ms: 10
  step_ms: 2
  duration_s: 10

scenarios:
  - name: steps                # the reference's unit: the tracked output's (mm)
    reference: {kind: step, offset: 40, times_s: [1, 4, 7], levels: [50, 30, 40], rise_s: 0.3}
  - name: sine
    reference: {kind: sine, offset: 45, amplitude: 10, frequency_hz: 0.3}

ga:
  population: 40
  generations: 20
