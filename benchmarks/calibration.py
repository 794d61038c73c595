"""Calibration of the parameter intervals: do the 95 % intervals contain the truth 95 % of the time?

    python benchmarks/calibration.py [--seeds 20] [--duration 10] [--no-profiles] [--variants ...] [--out FILE]

For each of the seeds, ``configs/synth-sample.yaml`` (the paper's Table 4 parameters, a PID
closed loop on a multisine reference whose phases the seed draws, the 8000-count encoder,
10 ms sampling, 1 ms RK4 step; both arm configurations) makes the two logs with noise-free
pressures; the benchmark then adds the sensor noise itself, 0.5 kPa Gaussian on both
pressures, in two variants of the same logs:

- ``realistic``: noise on every sample, as ``pamid synth`` writes it (the replay then starts
  from a noisy measured pressure: an error of the initial state, which the fit cannot remove);
- ``exact-start``: the first sample left noise-free (the replay's initial state is the truth),
  which is the noise model the intervals assume (only the sensor noise separates fit and truth);
- ``estimated``: the ``realistic`` logs fitted with ``simulator.initial_state: estimate`` (each
  log's first-sample values are nuisance parameters of the fit, :mod:`pamid.identification.initial`),
  started from the measured first samples; the truth of those is the noise-free first sample.

Each variant is fitted with the quick start's mapping at the synthesis's 1 ms step (so the
model is exact) by :func:`pamid.identification.uncertainty.refine` (Gauss-Newton steps on the
eq. 20 fitness) started at the truth: the GA's global search is not needed to calibrate the
intervals, whose question is the spread of the optimum around the truth, but a fit that stops
short of the optimum would make the coverage look better than it is, so the fit must reach the
noise floor (its fitness at least the truth's; both are recorded). Then
:func:`pamid.identification.uncertainty.assess` gives the covariance and profile intervals.
Counts, per parameter and over the seeds where it is reported determined (an irregular one,
:attr:`pamid.models.base.Model.irregular`, which is never reported determined: over every
seed), how many intervals contain the truth (target: 17 to 20 of 20), and the rms of the
z-scores ``(estimate - truth) / std`` (1 when the standard deviations are right).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the pressure sensors' noise (kPa), as configs/synth-sample.yaml
NOISE_KPA = 0.5
VARIANTS = ("realistic", "exact-start", "estimated")


def _noisy_logs(clean: list[Path], folder: Path, rng: np.random.Generator) -> dict[str, list[Path]]:
    """The noisy copies of the clean logs (pressure columns + N(0, NOISE_KPA)), per variant."""
    import pandas as pd

    out: dict[str, list[Path]] = {v: [] for v in VARIANTS if v != "estimated"}
    for path in clean:
        df = pd.read_csv(path)
        noise = {c: rng.normal(0.0, NOISE_KPA, len(df)) for c in ("p_left_kPa", "p_right_kPa")}
        for v in out:
            d = df.copy()
            for c, n in noise.items():
                n = n.copy()
                if v == "exact-start":
                    n[0] = 0.0
                d[c] = d[c] + n
            target = folder / f"{path.stem}-{v}.csv"
            d.to_csv(target, index=False, float_format="%.6f")
            out[v].append(target)
    return out


def run(seeds: int = 20, duration_s: float = 10.0, profiles: bool = True, variants=VARIANTS, log=print) -> dict:
    """Fit and assess ``seeds`` synthetic data sets (see the module docstring); the counts."""
    from pamid.api import build_problem, synth
    from pamid.config import load_identify_config
    from pamid.identification.uncertainty import assess, refine

    cfg = load_identify_config(ROOT / "configs" / "quickstart.yaml", {"simulator": {"step_ms": 1.0}})
    rows: dict[str, list] = {v: [] for v in variants}
    estimated = cfg.model_copy(
        update={"simulator": cfg.simulator.model_copy(update={"initial_state": "estimate"})}, deep=True
    )
    truth = None
    t0 = time.perf_counter()
    for seed in range(seeds):
        with tempfile.TemporaryDirectory() as d:
            clean = synth(
                ROOT / "configs" / "synth-sample.yaml",
                out_dir=d,
                overrides={"seed": 1000 + seed, "duration_s": duration_s, "sensors": {"pressure_noise_kPa": 0.0}},
            )
            noisy = _noisy_logs(clean, Path(d), np.random.default_rng([2026, seed]))
            exact = build_problem(
                cfg.model_copy(
                    update={
                        "experiments": [
                            e.model_copy(update={"log": p})
                            for e, p in zip(cfg.experiments, noisy["exact-start"], strict=True)
                        ]
                    }
                )
            )
            for v in variants:
                base = estimated if v == "estimated" else cfg
                logs = noisy["realistic" if v == "estimated" else v]
                exps = [e.model_copy(update={"log": p}) for e, p in zip(base.experiments, logs, strict=True)]
                problem = build_problem(base.model_copy(update={"experiments": exps}))
                truth = problem.spec.defaults if truth is None else truth
                # the truth of an estimated first sample: the noise-free one (the exact-start log's)
                sc = problem.fitness_spec.scales
                true_x0 = [exact.experiments[x.log].measured[0, x.output] * sc[x.output] for x in problem.initial]
                true_full = np.concatenate([truth, true_x0])
                t1 = time.perf_counter()
                est = refine(problem, problem.full(truth), iterations=20)
                fit_s = time.perf_counter() - t1
                a = assess(problem, est, profiles=profiles)
                f = problem.evaluate_params(np.array([true_full, est])).fitness
                row = {
                    "seed": 1000 + seed,
                    "fitness_truth": float(f[0]),
                    "fitness": float(f[1]),
                    "fit_s": fit_s,
                    "assess_s": a.elapsed_s,
                    "notes": a.notes(),
                    "parameters": {},
                }
                for i, n in enumerate(a.names):
                    t = float(true_full[problem.names.index(n)])
                    pci = a.profile_ci95[i]
                    row["parameters"][n] = {
                        "value": float(a.values[i]),
                        "std": float(a.std[i]),
                        "truth": t,
                        "determined": bool(a.determined[i]),
                        "regular": n not in a.irregular,
                        "covered": bool(a.ci95[i, 0] <= t <= a.ci95[i, 1]),
                        "profile_covered": (bool(pci[0] <= t <= pci[1]) if np.all(np.isfinite(pci)) else None),
                    }
                rows[v].append(row)
                log(
                    f"seed {row['seed']} {v:11s}: fitness {row['fitness_truth']:.5f} (truth) -> {row['fitness']:.5f}; "
                    + ", ".join(
                        f"{n} {'in' if p['covered'] else 'OUT'}"
                        for n, p in row["parameters"].items()
                        if p["determined"]
                    )
                )
    summary = {v: _summary(rows[v]) for v in variants}
    return {
        "seeds": seeds,
        "duration_s": duration_s,
        "noise_kPa": NOISE_KPA,
        "profiles": profiles,
        "elapsed_s": time.perf_counter() - t0,
        "machine": _machine(),
        "summary": summary,
        "runs": rows,
    }


def _summary(rows: list[dict]) -> dict:
    out = {}
    names = [n for n in rows[0]["parameters"] if "(0)" not in n]  # the model's parameters
    x0 = [r["parameters"][n] for r in rows for n in r["parameters"] if "(0)" in n and "theta1" not in n]
    for n in names:
        # an irregular parameter (never reported determined) is counted over every seed
        det = [
            r["parameters"][n] for r in rows if r["parameters"][n]["determined"] or not r["parameters"][n]["regular"]
        ]
        prof = [v["profile_covered"] for v in det if v["profile_covered"] is not None]
        out[n] = {
            "of": len(rows),
            "determined_in": len(det),
            "covered": int(sum(v["covered"] for v in det)),
            "profile_in": len(prof),
            "profile_covered": int(sum(prof)),
            "z_rms": float(np.sqrt(np.mean([((v["value"] - v["truth"]) / v["std"]) ** 2 for v in det])))
            if det
            else None,
        }
    if x0:  # the estimated first-sample pressures, pooled over logs and seeds
        out["initial pressures"] = {
            "of": len(x0),
            "determined_in": int(sum(v["determined"] for v in x0)),
            "covered": int(sum(v["covered"] for v in x0 if v["determined"])),
            "profile_in": 0,
            "profile_covered": 0,
            "z_rms": float(
                np.sqrt(np.mean([((v["value"] - v["truth"]) / v["std"]) ** 2 for v in x0 if v["determined"]]))
            ),
        }
    out["fit"] = {
        "reached_truth": int(sum(r["fitness"] >= r["fitness_truth"] for r in rows)),
        "median_fit_s": float(np.median([r["fit_s"] for r in rows])),
        "median_assess_s": float(np.median([r["assess_s"] for r in rows])),
    }
    return out


def _machine() -> dict:
    cpu = (
        next(
            (
                ln.split(":", 1)[1].strip()
                for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")
            ),
            platform.processor(),
        )
        if Path("/proc/cpuinfo").exists()
        else platform.processor()
    )
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=False
        ).stdout.strip()
    except OSError:
        commit = ""
    return {"cpu": cpu, "commit": commit, "python": platform.python_version()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--duration", type=float, default=10.0, help="log length (s)")
    ap.add_argument("--no-profiles", action="store_true", help="covariance intervals only")
    ap.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    res = run(args.seeds, args.duration, profiles=not args.no_profiles, variants=tuple(args.variants))
    for v, summary in res["summary"].items():
        print(f"{v}:")
        for n, s in summary.items():
            if n == "fit":
                print(f"  fits reaching the truth's fitness: {s['reached_truth']}/{res['seeds']}")
                continue
            z = "-" if s["z_rms"] is None else f"{s['z_rms']:.2f}"
            print(
                f"  {n:5s} determined in {s['determined_in']:2d}/{s['of']}: covariance interval holds the truth "
                f"in {s['covered']:2d}, profile in {s['profile_covered']:2d}/{s['profile_in']:2d}; rms z {z}"
            )
    print(f"{res['elapsed_s']:.0f} s")
    if args.out:
        args.out.write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
