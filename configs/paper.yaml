# The paper's GA settings (Lin et al., Actuators 2021, 10(3), 66, section 4): population 500, 1000 generations,
# mutation 0.4, crossover 0.6, one elite, on the shipped sample logs.
#   pamid identify configs/paper.yaml                    # about 70 s on 2 cores (docs/performance.md)
#   pamid identify configs/paper.yaml --generations 100  # a shorter look
seed: 2021
output_dir: ../runs/paper
format:
  time: {column: time_s, unit: s}
  signals:
    command: {column: valve_V, unit: V, neutral: 5, span: 5, hold: zoh}
    theta1: {column: theta1_deg, unit: deg}
    p_left: {column: p_left_kPa, unit: kPa, reference: gauge}
    p_right: {column: p_right_kPa, unit: kPa, reference: gauge}
experiments:
  - {name: short, log: ../data/sample_short.csv, configuration: short}
  - {name: long, log: ../data/sample_long.csv, configuration: long}
parameters: {}            # Table 4 ranges for every parameter
simulator:
  step_ms: 5.0   # the paper's step (the arm's default is 2.5 ms): within 1.4e-4 rad, 61 Pa of a 0.1 ms reference near this sample's optimum;
                 # candidates with J_S below ~1000 kg mm^2 go unstable (score 0): if your arm may be that light,
                 # use 2 (docs/model.md section 11). The result is checked by step doubling and each log's
                 # step shortened where it must be (simulator.step_check).
  backend: numba
ga:
  population: 500
  generations: 1000
  pm: 0.4
  pc: 0.6
  elite: 1
  tournament: 2
  cutoff_quantile: 0.5   # children surely worse than the median stop simulating (docs/ga.md); null: all exact
fitness:
  variant: rmse
  units: {theta1: deg, p_left: kPa, p_right: kPa}
