# Quick GA tuning of the HOSMC gains on the paper's two scenarios (+-0.22 rad sine at
# 0.1 Hz, theta2 = 0 and 180 deg), Table 5 ranges.
#   pamid tune-controller tune-quick.yaml      (from this folder)
seed: 5
output_dir: runs/tune-quick
controller:
  type: hosmc
  bounds: {lambda: [0, 100], G: [0, 10000], phi: [0, 10000]}
simulation:
  sample_time_ms: 10
  step_ms: 2
  duration_s: 10
  initial_pressure_kPa: [300, 300]
scenarios:
  - name: short
    theta2_deg: 0
    reference: {kind: sine, amplitude: 0.22, unit: rad, frequency_hz: 0.1}
  - name: long
    theta2_deg: 180
    reference: {kind: sine, amplitude: 0.22, unit: rad, frequency_hz: 0.1}
ga:
  population: 40
  generations: 25
