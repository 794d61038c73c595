# Synthetic logs of the muscle bench: pamid synth synth.yaml (run in this folder) writes
# logs/steps.csv and logs/multisine.csv, two open-loop runs of the regulator command (random
# steps, then a multisine) with noisy sensors.
seed: 7
model: {python: model.py:MuscleBench}
constants: {L0_mm: 200.0, p_atm_kPa: 101.3}
parameters: truth.params.yaml
sample_time_ms: 10
duration_s: 30
step_ms: 1                     # the truth is integrated finer than identify's 5 ms

inputs:
  p_cmd:                       # in the p_cmd column's unit: kPa gauge
    kind: steps
    offset: 280
    amplitude: 180             # levels uniform in 100..460 kPa gauge
    hold_s: [0.8, 2.5]         # long enough for the ringing to die down
# no initial: the mass starts at rest at its equilibrium for the first command
noise:
  x: 0.05                      # mm (std)
  p: 0.5                       # kPa (std)

format:
  time: {column: time_s, unit: s}
  signals:
    p_cmd: {column: p_cmd_kPa, unit: kPa, reference: gauge, hold: zoh}
    x: {column: x_mm, unit: mm}
    p: {column: p_kPa, unit: kPa, reference: gauge}

output_dir: logs
logs:
  - {name: steps, path: steps.csv}          # the top-level inputs: random steps
  - name: multisine
    path: multisine.csv
    inputs:                                 # this log's own waveform
      p_cmd: {kind: multisine, offset: 280, amplitude: 170, frequencies_hz: [0.1, 0.23, 0.41, 0.7, 1.1],
              minimum: 20}
