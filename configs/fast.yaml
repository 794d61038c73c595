# A quick fit: the settings pamid ships for getting to a good fit soon (no hand-picked starting
# values), here on the shipped synthetic sample. What each part buys is measured by
# benchmarks/time_to_fit.py (docs/performance.md, "Time to a good fit").
#   pamid identify configs/fast.yaml
seed: 1
output_dir: ../runs/fast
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
simulator:
  step_ms: 5.0   # the paper's step (the arm's default is 2.5 ms): within 1.4e-4 rad, 61 Pa of a 0.1 ms reference near this sample's optimum;
                 # candidates with J_S below ~1000 kg mm^2 go unstable (score 0): if your arm may be that light,
                 # use 2 (docs/model.md section 11). The result is checked by step doubling and each log's
                 # step shortened where it must be (simulator.step_check).
  backend: numba
ga:
  cutoff_quantile: 0.5   # children surely worse than the median stop simulating (docs/ga.md); null: all exact
  population: 160
  generations: 200
  stall_generations: 25  # stop once 25 generations bring no improvement, then polish
  screen_generations: 200  # rank the generations by a float32 simulation (1.6-2.6x the throughput), each new
                           # best checked in float64; only float64 numbers are reported (docs/ga.md)
  polish: {enabled: true, method: Powell}
fitness:
  variant: rmse
  units: {theta1: deg, p_left: kPa, p_right: kPa}
