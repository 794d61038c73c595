"""The arm identified from scratch with the default settings, on plants unlike the shipped sample.

    python benchmarks/arm_scratch.py [--plants 5] [--seeds 3] [--theta2 0 90 180]
                                     [--population N --generations N] [--step-ms MS]
                                     [--variant rmse|noise] [--polish METHOD [--polish-maxiter N]]
                                     [--out FILE]

Each plant is a physically valid parameter set drawn inside Table 4's search ranges
(docs/model.md section 7) by a Latin hypercube with a fixed seed and thinned to the most
spread-out points (:func:`plants`); a plant whose logs pamid refuses (a muscle squeezed more
than half an atmosphere above the supply, which no rig logs) is skipped and recorded, and the
next one is taken. For each
plant, ``pamid synth`` makes one noisy log per theta2 (20 s, the PID on a multisine whose
phases the plant's seed draws, as configs/synth-sample.yaml: 8000-count encoder, 0.5 kPa
pressure noise, 10 ms sampling, 1 ms synthesis step); the plant is then identified from
all its logs together with an identify config that has no ``ga:`` section (the default
search) and no ``initial:`` values, for each GA seed. A fit passes when the pooled RMSE of
theta1 and of each pressure is within 1.5 times the noise level, measured as the RMSE of
the true parameters replayed through the same fitness and step check (the noise floor). The table lists,
per (plant, seed), the fit's and the truth's RMSEs, pass or fail, and the time per fit;
``--population`` and ``--generations`` shorten the search (a smoke test, not a result);
``--step-ms`` sets ``simulator.step_ms`` and ``--variant`` the fitness (the defaults: the
arm's 2.5 ms, the paper's ``rmse``); ``--polish`` the default search's local method (and
``--polish-maxiter`` its budget).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
#: a fit passes within this factor of the noise floor
FACTOR = 1.5
#: the column mapping of the synthetic logs (configs/synth-sample.yaml's)
FORMAT = yaml.safe_load((ROOT / "configs" / "synth-sample.yaml").read_text())["format"]


def plants(n: int, seed: int = 2026) -> list[dict[str, float]]:
    """``n`` physically valid parameter sets (user units) spread over Table 4's ranges: the
    valid points of a Latin hypercube of ``max(50 n, 1000)``, thinned by greedy maximin
    distance (in the unit cube) to ``n``, 5 % of each range away from its bounds. Up to 20,
    the first ``k`` plants are the same whatever ``n``."""
    from scipy.stats import qmc

    from pamid.models.arm import ARM_PARAMS, ArmModel

    u = 0.05 + 0.9 * qmc.LatinHypercube(d=len(ARM_PARAMS), seed=np.random.default_rng(seed)).random(max(50 * n, 1000))
    lo, hi = ARM_PARAMS.lower, ARM_PARAMS.upper
    vals = lo + u * (hi - lo)
    _, valid = ArmModel().pack(ARM_PARAMS.to_si(vals))
    u, vals = u[valid], vals[valid]
    if len(vals) < n:
        raise SystemExit(f"only {len(vals)} valid plants drawn; ask for fewer")
    chosen = [0]
    while len(chosen) < n:
        d = np.min(np.linalg.norm(u[:, None, :] - u[None, chosen, :], axis=2), axis=1)
        chosen.append(int(np.argmax(d)))
    return [ARM_PARAMS.as_dict(vals[i]) for i in chosen]


def _configs(
    folder: Path, plant: dict, k: int, theta2: list[float], duration_s: float, step_ms=None, variant="rmse"
) -> Path:
    """Synthesise plant ``k``'s logs into ``folder``; the path of its identify config."""
    from pamid.api import synth

    logs = [{"name": f"t{int(t)}", "configuration": float(t), "path": f"plant{k}_t{int(t)}.csv"} for t in theta2]
    scfg = yaml.safe_load((ROOT / "configs" / "synth-sample.yaml").read_text())
    scfg.update(
        {
            "seed": 3000 + k,
            "parameters": plant,
            "duration_s": duration_s,
            "output_dir": str(folder),
            "logs": logs,
        }
    )
    (folder / f"synth{k}.yaml").write_text(yaml.safe_dump(scfg))
    synth(folder / f"synth{k}.yaml")
    icfg = {
        "seed": 1,
        "output_dir": str(folder / f"run{k}"),
        "format": FORMAT,
        "experiments": [
            {"name": lg["name"], "log": str(folder / lg["path"]), "configuration": lg["configuration"]} for lg in logs
        ],
        "fitness": {"variant": variant, "units": {"theta1": "deg", "p_left": "kPa", "p_right": "kPa"}},
        "uncertainty": {"enabled": False},
    }
    if step_ms is not None:
        icfg["simulator"] = {"step_ms": float(step_ms)}
    path = folder / f"identify{k}.yaml"
    path.write_text(yaml.safe_dump(icfg))
    return path


def run(
    n_plants: int = 5,
    seeds: int = 3,
    theta2=(0.0, 90.0, 180.0),
    duration_s: float = 20.0,
    ga: dict | None = None,
    log=print,
    step_ms: float | None = None,
    variant: str = "rmse",
) -> dict:
    """Fit every plant with every seed (see the module docstring); the rows and the pass count."""
    from pamid.api import identify, simulate

    rows = []
    t0 = time.perf_counter()
    from pamid.errors import LogError

    skipped = []
    done = 0
    with tempfile.TemporaryDirectory() as d:
        for k, plant in enumerate(plants(max(4 * n_plants, 20))):
            if done == n_plants:
                break
            cfg = _configs(Path(d), plant, k, list(theta2), duration_s, step_ms, variant)
            try:
                floor = simulate(
                    cfg, plant, overrides={"fitness": {"variant": "rmse"}}
                )  # the truth through the same fitness and step check
            except LogError as exc:  # e.g. a muscle squeezed far above the supply: no rig logs that
                skipped.append({"plant": k, "truth": plant, "why": exc.what})
                log(f"plant {k} skipped: {exc.what}")
                continue
            done += 1
            signals = tuple(floor.rmse)
            truth = {s: float(floor.rmse[s]) for s in signals}
            for seed in range(1, seeds + 1):
                over = {"seed": seed, **({"ga": ga} if ga else {})}
                t1 = time.perf_counter()
                res = identify(cfg, overrides=over)
                secs = time.perf_counter() - t1
                ok = all(res.rmse[s] <= FACTOR * truth[s] for s in signals)
                row = {
                    "plant": k,
                    "seed": seed,
                    "truth": plant,
                    "identified": res.params,
                    "rmse": res.rmse,
                    "noise_floor": truth,
                    "pass": ok,
                    "seconds": secs,
                    "fitness": res.fitness,
                }
                rows.append(row)
                log(
                    f"plant {k} seed {seed}: "
                    + ", ".join(f"{s} {res.rmse[s]:.4g} (floor {truth[s]:.4g})" for s in signals)
                    + f" -> {'pass' if ok else 'FAIL'}, {secs:.0f} s"
                )
    passed = sum(r["pass"] for r in rows)
    return {
        "plants": n_plants,
        "seeds": seeds,
        "theta2_deg": list(theta2),
        "duration_s": duration_s,
        "ga": ga,
        "step_ms": step_ms,
        "variant": variant,
        "passed": passed,
        "fits": len(rows),
        "median_s": float(np.median([r["seconds"] for r in rows])) if rows else None,
        "elapsed_s": time.perf_counter() - t0,
        "rows": rows,
        "skipped": skipped,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=5)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--theta2", type=float, nargs="+", default=[0.0, 90.0, 180.0], help="deg")
    ap.add_argument("--duration", type=float, default=20.0, help="log length (s)")
    ap.add_argument("--population", type=int, default=None, help="override ga.population (not the default)")
    ap.add_argument("--generations", type=int, default=None, help="override ga.generations (not the default)")
    ap.add_argument("--step-ms", type=float, default=None, help="simulator.step_ms (default: the config default)")
    ap.add_argument("--variant", choices=["rmse", "noise"], default="rmse", help="fitness.variant")
    ap.add_argument("--polish", default=None, help="override ga.polish.method (least-squares, Powell, CMA-ES ...)")
    ap.add_argument("--polish-maxiter", type=int, default=None, help="override ga.polish.maxiter")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    ga: dict = {k: v for k, v in (("population", args.population), ("generations", args.generations)) if v is not None}
    polish = {k: v for k, v in (("method", args.polish), ("maxiter", args.polish_maxiter)) if v is not None}
    if polish:
        ga["polish"] = polish
    res = run(
        args.plants,
        args.seeds,
        tuple(args.theta2),
        args.duration,
        ga or None,
        step_ms=args.step_ms,
        variant=args.variant,
    )
    from pamid.sim.layout import cpu_model

    res["cpu"] = cpu_model()
    print(
        f"{res['passed']}/{res['fits']} fits within {FACTOR}x of the noise floor; "
        f"median {res['median_s']:.0f} s per fit; {res['elapsed_s']:.0f} s in all; CPU {res['cpu']}"
    )
    if args.out:
        args.out.write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
