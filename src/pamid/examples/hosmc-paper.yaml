# HOSMC with the paper's Table 5 gains on the paper plant (Table 4), Ts 10 ms,
# +-0.22 rad sine at 0.1 Hz, at theta2 = 0 (short) and theta2 = 180 deg (long).
#   pamid control hosmc-paper.yaml      (from this folder)
seed: 0
output_dir: runs/hosmc-paper
controller:
  type: hosmc
  gains: {lambda: 17.6953, G: 384.302, phi: 776.93}
simulation:
  sample_time_ms: 10
  step_ms: 1
  duration_s: 20
  initial_pressure_kPa: [300, 300]
  start_on_reference: true
scenarios:
  - name: short
    theta2_deg: 0
    reference: {kind: sine, amplitude: 0.22, unit: rad, frequency_hz: 0.1}
  - name: long
    theta2_deg: 180
    reference: {kind: sine, amplitude: 0.22, unit: rad, frequency_hz: 0.1}
