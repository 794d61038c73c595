"""Open- and closed-loop throughput of this checkout against another commit's, in one run.

    git worktree add /tmp/base ff8a648
    python benchmarks/ab.py --base /tmp/base [--rounds 5] [--population 500]

Each round runs one fresh process per checkout (``PYTHONPATH`` set to its ``src``), in
alternation, so that a machine whose speed drifts treats both alike. A process builds the
shipped sample's identification problem (configs/quickstart.yaml, both logs, 5 ms step) and
the tune-quick closed loop (configs/tune-quick.yaml), evaluates a population near the
optimum once to load (or compile) the kernels, then times the best of three evaluations of
each: open-loop candidate-steps per second (RK4 steps of every candidate over both logs)
and closed-loop candidates per second. Both checkouts must give the same fitness values
bit for bit (checked). The table gives each checkout's median over the rounds and the ratio
this / base (1.00 = the same; below 0.95 is more than 5 % slower).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

PROBE = r"""
import json, sys, time
import numpy as np
from pathlib import Path
root, n = Path(sys.argv[1]), int(sys.argv[2])
try:
    from pamid.pipeline.problem import build_problem
    from pamid.pipeline.control import _tuning_problem, _as_control_config
except ImportError:  # an older checkout: the pipeline lived in api.py
    from pamid.api import build_problem, _tuning_problem, _as_control_config
rng = np.random.default_rng(7)
p = build_problem(root / "configs" / "quickstart.yaml")
g = np.clip(0.5 + 0.05 * rng.standard_normal((n, p.dim)), 0, 1)
p.evaluate(g)
best = min((lambda t0: (p.evaluate(g), time.perf_counter() - t0)[1])(time.perf_counter()) for _ in range(3))
f_open = p.evaluate(g)
cfg = _as_control_config(root / "configs" / "tune-quick.yaml")
t = _tuning_problem(cfg)
m = max(8, n // 8)
gt = np.clip(0.5 + 0.1 * rng.standard_normal((m, t.dim)), 0, 1)
t.evaluate(gt)
best_c = min((lambda t0: (t.evaluate(gt), time.perf_counter() - t0)[1])(time.perf_counter()) for _ in range(3))
f_closed = t.evaluate(gt)
print(json.dumps({"open_s": best, "open_n": n, "closed_s": best_c, "closed_n": m,
                  "open_sum": repr(float(np.sum(f_open[np.isfinite(f_open)]))),
                  "closed_sum": repr(float(np.sum(f_closed[np.isfinite(f_closed)])))}))
"""


def _run(src: Path, population: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src / "src")}
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(ROOT), str(population)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=str(src),
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the other checkout (a git worktree)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--population", type=int, default=500)
    args = ap.parse_args()
    trees = {"this": ROOT, "base": Path(args.base).resolve()}
    for tree in trees.values():  # compile (or load) each checkout's kernels once
        _run(tree, args.population)
    rows: dict[str, list[dict]] = {k: [] for k in trees}
    for _ in range(args.rounds):
        for name, tree in trees.items():
            rows[name].append(_run(tree, args.population))
    sums = {k: (v[0]["open_sum"], v[0]["closed_sum"]) for k, v in rows.items()}
    assert sums["this"] == sums["base"], f"the checkouts' fitness values differ: {sums}"
    from pamid.sim.layout import cpu_model

    closed_n = rows["this"][0]["closed_n"]
    print(f"{cpu_model()}, {args.rounds} rounds, population {args.population} (closed loop: {closed_n})")
    print(f"{'checkout':<8} {'open loop [candidates/s]':>25} {'closed loop [candidates/s]':>27}")
    med = {}
    for name, rs in rows.items():
        o = float(np.median([r["open_n"] / r["open_s"] for r in rs]))
        c = float(np.median([r["closed_n"] / r["closed_s"] for r in rs]))
        med[name] = (o, c)
        print(f"{name:<8} {o:25.1f} {c:27.1f}")
    ratio = [med["this"][k] / med["base"][k] for k in (0, 1)]
    print(f"ratio this / base: open loop {ratio[0]:.3f}, closed loop {ratio[1]:.3f}")
    print(f"fitness sums identical: open {sums['this'][0]}, closed {sums['this'][1]}")


if __name__ == "__main__":
    main()
