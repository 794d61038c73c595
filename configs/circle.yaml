# A 100 mm circle in the plane: HOSMC on theta1, the paper's PID (P 3, I 0.12, D 0.04,
# bar per deg of error) on theta2 through the assumed pressure-regulated R axis.
#   pamid control configs/circle.yaml
# The paper's Table 7 HOSMC gains are not used; Table 5's are (set
# controller.gains to change them).
seed: 0
output_dir: ../runs/circle
controller:
  type: hosmc
  gains: {lambda: 17.6953, G: 384.302, phi: 776.93}
theta2_controller: {kp: 3.0, ki: 0.12, kd: 0.04, tf_s: 0.01, error_unit: deg}
simulation:
  sample_time_ms: 10
  step_ms: 1
  duration_s: 20
  initial_pressure_kPa: [300, 300]
sensors:
  encoder_counts_per_rev: 8000
  pressure_noise_kPa: 0.5
  velocity: difference
scenarios:
  - name: circle
    reference: {kind: circle, centre_mm: [400, 0], radius_mm: 100, period_s: 20}
  - name: circle-payload
    payload_kg: 0.91
    reference: {kind: circle, centre_mm: [400, 0], radius_mm: 100, period_s: 20}
