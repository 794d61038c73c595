"""Convergence study of the RK4 step on the shipped sample (docs/model.md).

Replays both sample logs with the paper's parameters at several internal steps and
compares with scipy's DOP853 (rtol 1e-10, atol 1e-12 scaled), restarted at every sample
as the command is held (zero-order hold). Prints the worst angle (deg) and pressure (kPa)
errors and the cost per candidate.

    python benchmarks/convergence.py [--steps-ms 5 2 1 0.5 0.25]
    python benchmarks/convergence.py --start-kpa 400 200 --seconds 3 --steps-ms 5 2.5 1.25 0.625

``--start-kpa PA PB`` replaces the logs' first pressures (absolute) by unequal ones: the arm
then starts away from equilibrium and the short configuration rings at about 13 Hz, the case
the step check of :mod:`pamid.identification.steps` is for; ``--seconds`` keeps the first
seconds of each log. The last column is the step-doubling estimate of the angle's error
(what the step check compares with its tolerance).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from pamid.api import build_problem
from pamid.identification.steps import RICHARDSON
from pamid.models.arm import ARM_PARAMS
from pamid.sim.reference import dop853_replay
from pamid.sim.replay import replay, substeps_for

ROOT = Path(__file__).resolve().parents[1]
ATOL = np.array([1e-12, 1e-10, 1e-4, 1e-4])  # rad, rad/s, Pa, Pa


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "quickstart.yaml"))
    ap.add_argument("--steps-ms", type=float, nargs="+", default=[5.0, 2.0, 1.0, 0.5, 0.25])
    ap.add_argument("--start-kpa", type=float, nargs=2, metavar=("PA", "PB"), help="first pressures (absolute, kPa)")
    ap.add_argument("--seconds", type=float, default=None, help="keep only the first seconds of each log")
    args = ap.parse_args()
    problem = build_problem(args.config)
    model = problem.model
    c, valid = model.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    exps = []
    for e in problem.experiments:
        keep = len(e.time) if args.seconds is None else int(round(args.seconds / e.dt)) + 1
        measured = e.measured[:keep].copy()
        if args.start_kpa is not None:
            measured[0, 1:3] = np.asarray(args.start_kpa) * 1e3
        exps.append(replace(e, time=e.time[:keep], inputs=e.inputs[:keep], measured=measured))
    refs = []
    t0 = time.perf_counter()
    for e in exps:
        x0 = problem._initial_states(e, c)
        refs.append(dop853_replay(model, c, x0, e.inputs, e.dt, atol=ATOL))
    print(f"DOP853 reference: {time.perf_counter() - t0:.1f} s")
    head = f"{'step [ms]':>10} {'substeps':>9} {'max |dtheta| [deg]':>19} {'max |dp| [kPa]':>15} {'us/candidate':>13}"
    print(head + f" {'estimate [deg]':>15}")
    for step in args.steps_ms:
        worst_th = worst_p = worst_est = 0.0
        cost = 0.0
        for e, ref in zip(exps, refs, strict=True):
            sub = substeps_for(e.dt, step * 1e-3)
            x0 = problem._initial_states(e, c)
            replay(model, c, valid, x0, e.inputs, e.dt, sub, record=True)  # warm
            t1 = time.perf_counter()
            r = replay(model, c, valid, x0, e.inputs, e.dt, sub, record=True)
            cost += time.perf_counter() - t1
            y = r.traces[:, :, 0]
            y2 = replay(model, c, valid, x0, e.inputs, e.dt, 2 * sub, record=True).traces[:, :, 0]
            worst_th = max(worst_th, float(np.degrees(np.max(np.abs(y[:, 0] - ref[:, 0])))))
            worst_p = max(worst_p, float(np.max(np.abs(y[:, 1:] - ref[:, 1:])) / 1e3))
            worst_est = max(worst_est, float(np.degrees(RICHARDSON * np.max(np.abs(y[:, 0] - y2[:, 0])))))
        print(f"{step:10.3g} {sub:9d} {worst_th:19.3e} {worst_p:15.3e} {cost * 1e6:13.0f} {worst_est:15.3e}")


if __name__ == "__main__":
    main()
