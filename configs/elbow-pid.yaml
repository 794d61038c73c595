# PID on the LAAS-CNRS elbow (model: pam-joint) in closed-loop simulation: the identified
# parameters (laas-elbow.params.yaml) with the model options of laas-elbow.yaml (Tondu's law,
# Dahl friction). The command is the differential pressure p1 - p2 (bar) around the mean
# pressure 2.1 bar (the logs' p1 + p2 = 4.2 bar), in the regulators' range 0-4 bar.
#   pamid control configs/elbow-pid.yaml
#   pamid tune-controller configs/elbow-pid.yaml
seed: 1
output_dir: ../runs/elbow-pid
model: pam-joint

constants:                      # as in laas-elbow.yaml
  p_atm_kPa: 101.3
  force_law: tondu
  dead_time_ms: 0
  friction: dahl
  coulomb_velocity_rad_s: 0.02

plant:
  parameters: laas-elbow.params.yaml
  mean_pressure_bar: 2.1
  regulator_bar: [0, 4]

controller:
  type: pid                     # kp in bar of differential pressure per rad of error
  error_unit: rad

simulation:
  sample_time_ms: 10
  step_ms: 2.5                  # identification's step
  duration_s: 20

sensors:
  encoder_counts_per_rev: 61000 # the rig's quantum, about 1.03e-4 rad
  velocity: difference

scenarios:
  - name: sine                  # 30-70 deg at 0.4 Hz
    reference: {kind: sine, offset: 50, amplitude: 20, unit: deg, frequency_hz: 0.4}
  - name: steps                 # 15-30 deg steps between 35 and 65 deg, 1 s ramps (inside the regulators' rate limits)
    reference: {kind: step, offset: 50, times_s: [2, 7, 12, 16], levels: [65, 35, 55, 50], unit: deg, rise_s: 1.0}

ga:                             # about 10 s with the kernels compiled, 1-2 min compiling them (2 cores)
  population: 60
  generations: 60
