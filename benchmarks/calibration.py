"""Calibration of the parameter intervals: do the 95 % intervals contain the truth 95 % of the time?

    python benchmarks/calibration.py [--seeds 20] [--out FILE]

For each noise seed, ``pamid synth configs/synth-sample.yaml`` makes the two sample logs from
the paper's Table 4 parameters (encoder quantisation and 0.5 kPa pressure noise, PID closed
loop, 1 ms RK4 step); the arm is fitted to them with the quick start's mapping at the same
1 ms step (so that the model is exact and only the noise separates fit and truth), by
Levenberg-Marquardt steps on the eq. 20 fitness started at the truth
(:func:`pamid.identification.uncertainty.refine`, the GA's job done locally); then
:func:`pamid.identification.uncertainty.assess` gives the 95 % intervals. Counts, per
parameter reported determined, how many of the seeds' intervals contain the truth.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run(seeds: int = 20, duration_s: float = 20.0, profiles: bool = False) -> dict:
    from pamid.api import build_problem, synth
    from pamid.identification.uncertainty import assess, refine
    from pamid.io.config import load_identify_config

    cfg = load_identify_config(ROOT / "configs" / "quickstart.yaml", {"simulator": {"step_ms": 1.0}})
    truth = None
    rows = []
    t0 = time.perf_counter()
    for seed in range(seeds):
        with tempfile.TemporaryDirectory() as d:
            paths = synth(ROOT / "configs" / "synth-sample.yaml",
                          overrides={"seed": 1000 + seed, "duration_s": duration_s}, out_dir=d)
            exps = [e.model_copy(update={"log": p}) for e, p in zip(cfg.experiments, paths, strict=True)]
            problem = build_problem(cfg.model_copy(update={"experiments": exps}))
            truth = problem.spec.defaults if truth is None else truth
            est = refine(problem, truth, iterations=8)
            a = assess(problem, est, profiles=profiles)
        row = {"seed": 1000 + seed, "fitness": float(problem.evaluate_params(est[None]).fitness[0]), "parameters": {}}
        for i, n in enumerate(a.names):
            t = float(truth[problem.spec.index(n)])
            row["parameters"][n] = {"value": float(a.values[i]), "std": float(a.std[i]), "truth": t,
                                    "determined": bool(a.determined[i]),
                                    "covered": bool(a.ci95[i, 0] <= t <= a.ci95[i, 1])}
        rows.append(row)
        print(f"seed {row['seed']}: " + ", ".join(f"{n} {'in' if v['covered'] else 'OUT'}"
                                                   for n, v in row["parameters"].items()), flush=True)
    names = list(rows[0]["parameters"])
    summary = {}
    for n in names:
        det = [r["parameters"][n] for r in rows if r["parameters"][n]["determined"]]
        summary[n] = {"determined_in": len(det), "covered": sum(v["covered"] for v in det),
                      "z_rms": float(np.sqrt(np.mean([((v["value"] - v["truth"]) / v["std"]) ** 2 for v in det])))
                      if det else None}
    return {"seeds": seeds, "duration_s": duration_s, "elapsed_s": time.perf_counter() - t0, "summary": summary,
            "runs": rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--duration", type=float, default=20.0, help="log length (s)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    res = run(args.seeds, args.duration)
    for n, s in res["summary"].items():
        print(f"{n:5s} determined in {s['determined_in']:2d}/{res['seeds']}, truth inside the 95 % interval in "
              f"{s['covered']:2d}, rms z {s['z_rms'] if s['z_rms'] is None else round(s['z_rms'], 2)}")
    print(f"{res['elapsed_s']:.0f} s")
    if args.out:
        args.out.write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
