# The LAAS-CNRS McKibben elbow (pressure-regulated antagonistic pair), fitted on three real
# runs of ../shared/data/laas-elbow (not part of this repository; see its README).
# From the repository root:
#   pamid identify configs/laas-elbow.yaml
#   pamid simulate configs/laas-elbow.yaml --params configs/laas-elbow.params.yaml \
#       --log ../shared/data/laas-elbow/multisinwave3wn2.csv --out runs/elbow-check
# The runs held out for validation and the comparison with the authors' linear model are in
# docs/validation.md (python benchmarks/validation.py).
seed: 3
output_dir: ../runs/laas-elbow
model: pam-joint

constants:
  p_atm_kPa: 101.3
  force_law: tondu              # or chou-hannaford (k = 1)
  dead_time_ms: 0
  coulomb_velocity_rad_s: 0.2   # smoothing of Fc tanh(omega / 0.2 rad/s)

format:
  time: {column: time_s, unit: s}
  signals:
    p1_cmd: {column: p1_cmd_bar, unit: bar, reference: gauge, hold: zoh}
    p2_cmd: {column: p2_cmd_bar, unit: bar, reference: gauge, hold: zoh}
    theta: {column: theta_rad, unit: rad}

experiments:             # windows from rest, through the excitation (the ROS logs jitter: resample)
  - {name: multisine1, log: ../../shared/data/laas-elbow/multisinwave1.csv, window: [20, 126], resample: true}
  - {name: steps2, log: ../../shared/data/laas-elbow/simwithinitpres2step.csv, window: [5, 248], resample: true}
  - {name: sine, log: ../../shared/data/laas-elbow/opensimulationsinwave.csv, window: [45, 200], resample: true}

parameters:
  J: {lower: 0.002, upper: 0.05}
  B: {lower: 0.0, upper: 2.0}
  Fc: {lower: 0.0, upper: 0.3}
  mgl: {lower: 0.0, upper: 8.0}
  offset: {lower: -60.0, upper: 60.0}
  tau: {lower: 0.01, upper: 0.5}
  r0: {lower: 6.0, upper: 12.0}
  alpha0: {lower: 15.0, upper: 35.0}
  k: {lower: 1.0, upper: 2.0}
  eps0: {lower: 0.0, upper: 0.25}
  l0: {fixed: 185.0}     # the authors' simulator constants
  R: {fixed: 15.0}
  theta0: {lower: -30.0, upper: 90.0}
  Fp: {lower: 0.0, upper: 0.3}    # braid friction per bar of p1 + p2
  Fs: {fixed: 0.0}       # options of the model, held at their neutral values: no Stribeck friction,
  ws: {fixed: 0.1}
  rex: {fixed: 1.0}      # one regulator lag for filling and exhausting,
  dpmax: {fixed: 0.0}    # no rate limit,
  deps2: {fixed: 0.0}    # a symmetric pair
  zh: {fixed: 1.0}       # (friction: dahl only)

simulator:
  step_ms: 2.5

ga:
  population: 100
  generations: 150
  pc: 0.9
  pm: 0.5
  elite: 2
  tournament: 3
  polish: {enabled: true, method: Nelder-Mead, maxiter: 1500}

fitness:
  units: {theta: rad}
