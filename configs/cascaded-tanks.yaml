# The cascaded tanks benchmark (Schoukens, Mattsson, Wigren, Noel 2016) fitted on its
# estimation record (../shared/data/cascaded-tanks, not part of this repository).
# From the repository root:
#   pamid identify configs/cascaded-tanks.yaml
#   pamid simulate configs/cascaded-tanks.yaml --params configs/cascaded-tanks.params.yaml \
#       --log ../shared/data/cascaded-tanks/test_input.csv --out runs/tanks-test
# Model and parameters: docs/validation.md and src/pamid/models/tanks.py.
seed: 1
output_dir: ../runs/cascaded-tanks
model: cascaded-tanks
constants:
  outflow: power         # outflows k x^a with fitted exponents (Torricelli: a = 0.5); pump: threshold adds u0

format:
  time: {column: time_s, unit: s}
  signals:
    u: {column: u_V, unit: V, hold: zoh}   # pump voltage (input)
    y: {column: y_V, unit: V}              # lower tank level sensor (output)

experiments:
  - name: estimation
    log: ../../shared/data/cascaded-tanks/estimation.csv

parameters:
  # levels are only known up to a scale: hold the sensor gain at 1, and the lower tank's level
  # is in sensor volts; the upper tank's scale stays free (docs/validation.md section 2)
  gain: {fixed: 1.0}
  k1: {lower: 0.005, upper: 0.2}
  k2: {lower: 0.005, upper: 0.2}
  k3: {lower: 0.005, upper: 0.2}
  k4: {lower: 0.005, upper: 0.2}
  h1: {lower: 4.0, upper: 15.0}
  h2: {lower: 5.0, upper: 15.0}
  offset: {lower: -3.0, upper: 3.0}
  x1_0: {lower: 0.0, upper: 15.0}
  x2_0: {lower: 0.0, upper: 12.0}
  a1: {lower: 0.05, upper: 1.0}   # exponent of the upper tank's outflow
  a3: {lower: 0.05, upper: 1.0}   # exponent of the lower tank's outflow

simulator:
  step_ms: 1000          # 4 RK4 steps per 4 s sample (the levels move over minutes)

ga:                      # from scratch (no initial values): the default search with a longer CMA-ES polish
  population: 30         # per island
  generations: 500
  cutoff_quantile: 0.5
  stall_generations: 150
  islands: {count: 8, migration_every: 10, migrants: 1, topology: random, restart_after: 30, restart_tol: 0.001, archive: 4}
  polish: {enabled: true, method: CMA-ES, maxiter: 1000}   # from each of the 4 archive members

fitness:
  units: {y: V}
