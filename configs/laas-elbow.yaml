# The LAAS-CNRS McKibben elbow (pressure-regulated antagonistic pair), fitted on four real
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
  friction: dahl                # (Fc + Fp (p1 + p2)) as Dahl friction of pre-sliding angle zh
  coulomb_velocity_rad_s: 0.02  # smoothing of the Stribeck term Fs exp(-(omega / ws)^2) tanh(omega / 0.02 rad/s)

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
  - {name: multisine2, log: ../../shared/data/laas-elbow/multisinwave2.csv, window: [29.4, 188.3], resample: true}

parameters:
  J: {lower: 0.002, upper: 0.05, initial: 0.0340888}
  B: {lower: 0.0, upper: 2.0, initial: 0.067325}
  Fc: {lower: 0.0, upper: 0.3, initial: 0.0492139}
  mgl: {lower: 0.0, upper: 8.0, initial: 1.17929}
  offset: {lower: -60.0, upper: 60.0, initial: 1.48977}
  tau: {lower: 0.01, upper: 0.5, initial: 0.146935}
  r0: {lower: 4.0, upper: 12.0, initial: 5.14295}
  alpha0: {lower: 15.0, upper: 35.0, initial: 18.6158}
  k: {lower: 1.0, upper: 2.0, initial: 1.312}
  eps0: {lower: 0.0, upper: 0.25, initial: 0.220805}
  l0: {fixed: 185.0}     # the authors' simulator constants
  R: {fixed: 15.0}
  theta0: {lower: -30.0, upper: 120.0, initial: 99.6681}
  Fp: {lower: 0.0, upper: 0.3, initial: 0.0131687}    # braid friction per bar of p1 + p2
  Fs: {lower: 0.0, upper: 1.0, initial: 0.097524}    # static (Stribeck) friction above the Dahl level
  ws: {lower: 0.01, upper: 1.0, initial: 0.432999}
  rex: {lower: 0.2, upper: 5.0, initial: 1.11243}   # exhaust lag / fill lag of the regulators
  dpmax: {lower: 1.0, upper: 60.0, initial: 5.70301}   # regulator rate limit while filling (bar/s)
  rexdp: {lower: 0.2, upper: 5.0, initial: 0.68951}   # exhaust rate limit / fill rate limit
  deps2: {lower: -0.1, upper: 0.1, initial: -0.044114}  # extra contraction of muscle 2
  zh: {lower: 0.05, upper: 10.0, initial: 6.4022}   # Dahl pre-sliding angle (deg)
  pth: {lower: 0.0, upper: 1.5, initial: 0.633727}   # threshold pressure of the muscles (bar)

simulator:
  step_ms: 2.5

ga:                      # seeded with the initial values above (see docs/validation.md)
  population: 60
  generations: 80
  pc: 0.9
  pm: 0.5
  elite: 2
  tournament: 3
  polish: {enabled: true, method: Nelder-Mead, maxiter: 1500}

fitness:
  units: {theta: rad}
