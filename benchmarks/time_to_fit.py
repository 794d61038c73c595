"""Time to a good fit on the shipped sample: how long each GA setting takes to reach a target
fitness (default 0.935, what the paper's full budget, configs/paper.yaml, reaches), median and
worst of several seeds.

    python benchmarks/time_to_fit.py [--seeds 1,2,3,4,5] [--target 0.935] [--out FILE]

Each variant is configs/fast.yaml with some settings changed (``VARIANTS``); the clock starts
when ``pamid.identify`` is called (kernels already compiled: a warm-up run comes first) and
stops at the first generation, or polish evaluation, whose best fitness reaches the target.
Prints one line per variant (median and worst time to the target, how many seeds reached it,
the median final fitness and run time) and, with ``--out``, writes every run as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

from pamid.sim.layout import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FAST = ROOT / "configs" / "fast.yaml"

#: what each part of configs/fast.yaml buys: the shipped settings, then one part changed at a
#: time (changes of the ``ga:`` section; None switches a setting off)
VARIANTS: dict[str, dict] = {
    "fast.yaml": {},
    "no early stop": {"cutoff_quantile": None},
    "no polish": {"polish": {"enabled": False}},
    "no stall stop": {"stall_generations": None},
    "CMA-ES polish": {"polish": {"method": "CMA-ES"}},
    "population 80 (the quick start's)": {"population": 80},
    "population 320": {"population": 320},
    "islands 4 x 40 (no screening)": {
        "population": 40,
        "islands": {"count": 4, "migration_every": 5},
        "screen_generations": 0,
    },
    "no float32 screening": {"screen_generations": 0},
    "float32 screening of 50 generations only": {"screen_generations": 50},
}


def _with_ga(cfg, changes: dict):
    """``cfg`` with its ``ga:`` section changed (validated again; None clears a setting)."""
    ga = cfg.ga.model_dump()
    for k, v in changes.items():
        ga[k] = {**(ga.get(k) or {}), **v} if isinstance(v, dict) else v
    return cfg.model_copy(update={"ga": type(cfg.ga).model_validate(ga)})


def run_once(changes: dict, seed: int, target: float) -> dict:
    """One fit of configs/fast.yaml with ``changes`` to its ``ga:`` section; returns the seconds
    to the target (None if not reached), the final fitness and the run's seconds."""
    import pamid
    from pamid.config import load_identify_config

    cfg = _with_ga(load_identify_config(FAST), changes).model_copy(update={"seed": seed})

    reached: list[float] = []
    t0 = time.perf_counter()

    def progress(p) -> None:
        if not reached and p.best_fitness >= target:
            reached.append(time.perf_counter() - t0)

    r = pamid.identify(cfg, progress=progress)
    total = time.perf_counter() - t0
    if not reached and r.fitness >= target:  # reached by the last step (the polish's end)
        reached.append(total)
    return {
        "seed": seed,
        "to_target_s": reached[0] if reached else None,
        "fitness": float(r.fitness),
        "seconds": total,
        "evaluations": int(r.evaluations),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3,4,5")
    ap.add_argument("--target", type=float, default=0.935)
    ap.add_argument("--only", default="", help="comma-separated variant names")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",") if s]
    only = {s for s in args.only.split(",") if s}
    import numba

    print(f"CPU: {cpu_model()}; numba threads {numba.get_num_threads()}; target fitness {args.target}", flush=True)
    run_once({"generations": 2, "screen_generations": 1}, 1, args.target)  # compile / load both kernels first
    out = {}
    for name, ov in VARIANTS.items():
        if only and name not in only:
            continue
        runs = [run_once(ov, s, args.target) for s in seeds]
        times = [r["to_target_s"] for r in runs]
        hit = [t for t in times if t is not None]
        med = statistics.median([math.inf if t is None else t for t in times])  # not reached: infinitely late
        med = None if math.isinf(med) else med
        line = (
            f"{name:<32} to {args.target}: median {'-' if med is None else f'{med:.1f} s'}, worst "
            f"{'-' if len(hit) < len(times) else f'{max(hit):.1f} s'} ({len(hit)}/{len(times)} reached); "
            f"final median {statistics.median(r['fitness'] for r in runs):.4f} in "
            f"{statistics.median(r['seconds'] for r in runs):.1f} s"
        )
        print(line, flush=True)
        out[name] = {"ga_changes": ov, "runs": runs}
    if args.out:
        Path(args.out).write_text(
            json.dumps({"cpu": cpu_model(), "target": args.target, "variants": out}, indent=1) + "\n"
        )


if __name__ == "__main__":
    sys.exit(main())
