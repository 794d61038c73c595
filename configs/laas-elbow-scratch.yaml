# The LAAS-CNRS McKibben elbow fitted from scratch: configs/laas-elbow.yaml without any initial
# values, CMA-ES with restarts instead of a seeded population.
# Four real runs of ../shared/data/laas-elbow (not part of this repository; see its README).
# From the repository root (add --workers 2 or --scheduler tcp://HOST:8786 for a Dask cluster;
# same result):
#   pamid identify configs/laas-elbow-scratch.yaml
seed: 3
output_dir: ../runs/laas-elbow-scratch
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
  J: {lower: 0.002, upper: 0.05}
  B: {lower: 0.0, upper: 2.0}
  Fc: {lower: 0.0, upper: 0.3}
  mgl: {lower: 0.0, upper: 8.0}
  offset: {lower: -60.0, upper: 60.0}
  tau: {lower: 0.01, upper: 0.5}
  r0: {lower: 4.0, upper: 12.0}
  alpha0: {lower: 15.0, upper: 35.0}
  k: {lower: 1.0, upper: 2.0}
  eps0: {lower: 0.0, upper: 0.25}
  l0: {fixed: 185.0}     # the authors' simulator constants
  R: {fixed: 15.0}
  theta0: {lower: -30.0, upper: 120.0}
  Fp: {lower: 0.0, upper: 0.3}    # braid friction per bar of p1 + p2
  Fs: {lower: 0.0, upper: 1.0}    # static (Stribeck) friction above the Dahl level
  ws: {lower: 0.01, upper: 1.0}
  rex: {lower: 0.2, upper: 5.0}   # exhaust lag / fill lag of the regulators
  dpmax: {lower: 1.0, upper: 60.0}   # regulator rate limit while filling (bar/s)
  rexdp: {lower: 0.2, upper: 5.0}   # exhaust rate limit / fill rate limit
  deps2: {lower: -0.1, upper: 0.1}  # extra contraction of muscle 2
  zh: {lower: 0.05, upper: 10.0}   # Dahl pre-sliding angle (deg)
  pth: {lower: 0.0, upper: 1.5}   # threshold pressure of the muscles (bar)

simulator:
  step_ms: 5             # the search's RK4 step; the step check then shortens it to 2.5 ms for
                         # each log where 5 ms is not within 0.01 deg (simulator.step_check: refine)

ga:                      # from scratch: no initial values (see docs/validation.md)
  method: cma-es         # CMA-ES with restarts: the GA's islands stop in a strongly damped basin
  generations: 100000    # no limit of its own: the time budget ends the search
  max_time_s: 1080       # the search's share of a 20-minute budget on 2 cores
  cma:
    sigma0: 0.3
    popsize: 16          # fills two blocks of 8 lanes on 2 threads, where 12 leaves a quarter idle
    restarts: 9
    incpopsize: 1        # restarts keep the population: more, shorter runs (two basins, 48 and 52.5)
    restart_after: 250   # a run ends when its best rose by less than 1 % over 250 generations
    restart_tol: 0.01
  polish: {enabled: true, method: CMA-ES, maxiter: 30}

fitness:
  units: {theta: rad}
