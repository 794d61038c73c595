"""Which SIMD layout is fastest on this CPU: a sweep of the replay kernel's layouts.

    python benchmarks/layout.py [--lanes 32,64,128] [--vector-lanes 0,4,8,16] [--rounds 6]

Compiles the arm's replay kernel once per forced vectorisation factor (``vector_lanes``;
0 is LLVM's cost model) and runs the shipped sample's two logs for a population of 500
near the optimum (every candidate runs to the end, at the default 5 ms step) with each
block width (``lanes``), on all threads and on one. The layouts are timed in alternation,
round after round, so that a machine whose speed drifts (a shared VM) treats them alike;
the table gives each layout's best and median candidate-steps per second and its ratio
to the host layout's median. Every layout must give the same sums of squares bit for bit
(checked). The last line is the environment to set for the fastest (see
``pamid.sim.layout``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", default="32,64,128")
    ap.add_argument("--vector-lanes", default="0,4,8,16")
    ap.add_argument("--rounds", type=int, default=6)
    args = ap.parse_args()

    from pamid.api import build_problem
    from pamid.sim import layout as L, replay as R
    from pamid.sim.parallel import run_tasks

    host = L.host_layout()
    problem = build_problem(ROOT / "configs" / "quickstart.yaml")
    model = problem.model
    spec = model.params
    rng = np.random.default_rng(2021)
    vals = np.clip(spec.defaults * (1 + 0.05 * rng.standard_normal((500, len(spec)))), spec.lower, spec.upper)
    c, valid = model.pack(spec.to_si(vals))
    n = vals.shape[0]
    jobs = [
        (problem._initial_states(e, c), e.inputs, e.dt / s, s, e.measured)
        for e, s in zip(problem.experiments, problem.substeps, strict=True)
    ]
    steps = sum(n * (u.shape[0] - 1) * s for _, u, _, s, _ in jobs)

    widths = [int(w) for w in args.lanes.split(",")]
    if max(widths) > R.LANES:
        # the kernels' work arrays hold R.LANES lanes: widen them for the sweep
        R.LANES = max(widths)
        print(f"(work arrays widened to {R.LANES} lanes; the host layout has {host.lanes})")
    kernels = {}
    for vf in (int(v) for v in args.vector_lanes.split(",")):
        lay = L.Layout(host.isa, host.cpu, host.lanes, host.vector_bits, vf, "sweep")
        kern = R.make_kernel(model, "layout-sweep" + lay.key).dispatcher
        kernels[vf] = (kern, lay)

    def run(vf, width):
        kern, lay = kernels[vf]
        sums = []
        for x0, u, h, s, y in jobs:
            queues, w = R.lane_blocks(n, numba.get_num_threads())
            per_queue = -(-n // queues)
            w = min(width, 8 * -(-per_queue // 8))
            sse = np.zeros((y.shape[1], n))
            status, fail = np.zeros(n, np.int8), np.full(n, -1, np.int64)
            a = (x0, u, c, valid, h, s, y, False, np.full((1, y.shape[1], 1), np.nan), sse, status, fail, queues, w)
            a += (False, np.zeros(y.shape[1]), np.zeros((y.shape[1], n)), np.full(n, np.inf), np.zeros(1, np.int64))
            L.compile_for(kern, (*a, 0, queues), lay)
            run_tasks(lambda first, last, a=a: kern(*a, first, last), queues, numba.get_num_threads())
            sums.append(sse)
        return sums

    t0 = time.perf_counter()
    ref = run(next(iter(kernels)), widths[0])
    for vf in kernels:  # compile (or load) every kernel before any timing
        got = run(vf, widths[0])
        assert all(np.array_equal(a, b) for a, b in zip(got, ref, strict=True)), vf
    print(f"compiled {len(kernels)} kernels in {time.perf_counter() - t0:.0f} s")
    threads = numba.get_num_threads()
    rates: dict = {}
    for _ in range(args.rounds):
        for vf in kernels:
            for width in widths:
                for thr in (threads, 1):
                    numba.set_num_threads(thr)
                    t = time.perf_counter()
                    got = run(vf, width)
                    rates.setdefault((vf, width, thr), []).append(steps / (time.perf_counter() - t))
                    assert all(np.array_equal(a, b) for a, b in zip(got, ref, strict=True)), (vf, width)
    numba.set_num_threads(threads)
    base = np.median(rates.get((host.vector_lanes, host.lanes, threads), [np.nan]))
    print(f"host layout: {host.describe()}")
    print(f"{'vector_lanes':>12} {'lanes':>6} {'threads':>7} {'best':>10} {'median':>10} {'vs host':>8}")
    for (vf, width, thr), r in sorted(rates.items()):
        ratio = np.median(r) / base if thr == threads else float("nan")
        print(f"{vf:>12} {width:>6} {thr:>7} {max(r):>10.3g} {np.median(r):>10.3g} {ratio:>8.2f}")
    best = max((k for k in rates if k[2] == threads), key=lambda k: np.median(rates[k]))
    print("all layouts gave the same sums of squares bit for bit")
    print(f"fastest here ({threads} threads, median): PAMID_VECTOR_LANES={best[0]} PAMID_LANES={best[1]}")


if __name__ == "__main__":
    main()
