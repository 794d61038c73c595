"""Global search from scratch: pamid's island model against one population and three other
optimisers, at equal numbers of evaluations, on real identification problems.

Every optimiser works on the same objective (the config's identification problem, no
``initial:`` values, its bounds), sees genomes in the unit cube of the free parameters and
is stopped at the same number of evaluations. For each (problem, optimiser) the script runs
``--seeds`` seeds and prints the median and worst final fitness, the median time to reach
the problem's target fitness (if reached) and how many seeds reached it.

Optimisers:
- ``islands``: pamid's island model (4 islands, the config's GA operators);
- ``single``: pamid's GA, one population of the same total size;
- ``de``: ``scipy.optimize.differential_evolution`` (vectorised, deferred updating, no polish);
- ``pymoo-ga``: pymoo's GA (pymoo's defaults);
- ``cma-ipop``: CMA-ES with IPOP restarts (``cma.fmin2``, ``restarts=9``, ``incpopsize=2``);
- ``islands-cma`` / ``single-cma``: pamid's islands / one population for two thirds of the
  budget, then its CMA-ES polish (``ga.polish.method: CMA-ES``) from the archive's distinct
  bests (islands) or the best (one population) for the rest.

No other polish: the comparison is of the global phase.

    python benchmarks/global_search.py --problems arm,tanks --seeds 5 --evaluations 20000
    python benchmarks/global_search.py --problems elbow --seeds 3 --evaluations 40000
    python benchmarks/global_search.py --scaling elbow   # island run on 1 and 2 Dask workers

``elbow`` and ``tanks`` read ../shared/data (skipped with a message when absent). Needs the
``bench`` extra (pymoo, cma).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from pamid.sim.layout import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from pamid.api import build_problem  # noqa: E402
from pamid.ga import GAOptions  # noqa: E402
from pamid.ga.islands import IslandOptions  # noqa: E402
from pamid.ga.search import Objective, Optimizer, Polish, Search  # noqa: E402

#: config, target fitness, and whether it needs ../shared/data
PROBLEMS = {
    "arm": (ROOT / "configs" / "paper.yaml", 0.935, False),
    "tanks": (ROOT / "configs" / "cascaded-tanks.yaml", 1 / 0.25, True),
    "elbow": (ROOT / "configs" / "laas-elbow-scratch.yaml", 50.0, True),
}
#: the GA operators of a problem whose config does not search with the GA (the elbow's
#: config runs CMA-ES); they were its config's before, chosen for it
GA_OPERATORS = {"elbow": {"pc": 0.9, "pm": 0.5, "elite": 2, "tournament": 3}}
#: the island run that ``--scaling elbow`` times (the elbow config's GA before it moved to CMA-ES)
SCALING_GA = {
    "elbow": {
        "method": "ga",
        "population": 40,
        "pc": 0.9,
        "pm": 0.5,
        "elite": 2,
        "tournament": 3,
        "cutoff_quantile": 0.5,
        "islands": {"count": 4, "migration_every": 10, "migrants": 2, "restart_after": 80, "archive": 3},
    }
}
#: overrides of a problem's config: the elbow's tables (docs/performance.md) were measured
#: at the 2.5 ms step its config searched at then (it now searches at 5 ms)
PROBLEM_OVERRIDES = {"elbow": {"simulator": {"step_ms": 2.5}}}
OPTIMISERS = ("islands", "single", "de", "pymoo-ga", "cma-ipop", "islands-cma", "single-cma")


class Counted:
    """The problem's batch objective over the free genes, counting evaluations and keeping
    the best-so-far curve (evaluations, seconds, fitness)."""

    def __init__(self, problem, budget: int):
        self.problem = problem
        self.fixed = problem.ga_fixed()
        self.free = np.array([i for i in range(problem.dim) if i not in self.fixed])
        self.budget = budget
        self.n = 0
        self.best = -math.inf
        self.curve: list[tuple[int, float, float]] = []
        self.t0 = time.perf_counter()

    def full(self, z: np.ndarray) -> np.ndarray:
        g = np.empty((z.shape[0], self.problem.dim))
        for i, v in self.fixed.items():
            g[:, i] = v
        g[:, self.free] = np.clip(z, 0.0, 1.0)
        return g

    def fitness(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(np.asarray(z, dtype=float))
        f = self.problem.evaluate(self.full(z))
        f = np.where(np.isfinite(f), f, 0.0)
        self.n += z.shape[0]
        if f.size and f.max() > self.best:
            self.best = float(f.max())
            self.curve.append((self.n, time.perf_counter() - self.t0, self.best))
        return f

    def loss(self, z: np.ndarray) -> np.ndarray:
        f = self.fitness(z)
        return np.where(f > 0, 1.0 / np.maximum(f, 1e-300), 1e12)

    def time_to(self, target: float) -> float | None:
        for _n, t, b in self.curve:
            if b >= target:
                return t
        return None


def run_one(name: str, problem, budget: int, seed: int, population: int, ga) -> Counted:
    obj = Counted(problem, budget)
    d = obj.free.size
    if name in ("islands", "single", "islands-cma", "single-cma"):

        def evaluate(g):  # the GA works on the full genome; count only free genes
            return obj.fitness(g[:, obj.free])

        gens = 10 * budget // population + 1  # the callback stops at the budget (within one generation)
        islands = name.startswith("islands")
        hybrid = name.endswith("-cma")
        opts = GAOptions(
            population=population // 4 if islands else population,
            generations=gens,
            pc=ga.pc,
            pm=ga.pm,
            elite=ga.elite,
            tournament=ga.tournament,
        )
        isl = IslandOptions(count=4, migration_every=10, migrants=2, restart_after=60, archive=3) if islands else None
        ga_budget = 2 * budget // 3 if hybrid else budget
        starts = 3 if islands else 1
        lam = 4 + int(3 * math.log(d))

        def stop(p):
            return p.phase == "ga" and obj.n >= ga_budget

        polish = None
        if hybrid:
            polish = Polish(
                "CMA-ES",
                maxiter=max(1, (budget - ga_budget) // (starts * lam)),
                loss=lambda f: 1 / f if f > 0 else math.inf,
            )
        Search(
            Optimizer.of("ga", opts, isl), Objective(evaluate, problem.dim, obj.fixed), polish=polish, progress=stop
        ).run(seed)
    elif name == "de":
        from scipy.optimize import differential_evolution

        pop_mult = max(5, population // d)
        maxiter = max(1, budget // (pop_mult * d) - 1)
        differential_evolution(
            lambda z: obj.loss(z.T),
            [(0.0, 1.0)] * d,
            popsize=pop_mult,
            maxiter=maxiter,
            seed=seed,
            polish=False,
            vectorized=True,
            updating="deferred",
            tol=0,
            atol=0,
        )
    elif name == "pymoo-ga":
        from pymoo.algorithms.soo.nonconvex.ga import GA
        from pymoo.core.problem import Problem
        from pymoo.optimize import minimize

        class P(Problem):
            def __init__(self):
                super().__init__(n_var=d, n_obj=1, xl=0.0, xu=1.0)

            def _evaluate(self, x, out, *args, **kwargs):
                out["F"] = obj.loss(x)

        minimize(P(), GA(pop_size=population), ("n_evals", budget), seed=seed, verbose=False)
    elif name == "cma-ipop":
        import cma

        rng = np.random.default_rng(seed)
        x0 = rng.random(d)

        def par(xs):
            return list(obj.loss(np.array(xs)))

        cma.fmin2(
            None,
            x0,
            0.3,
            restarts=9,
            incpopsize=2,
            parallel_objective=par,
            options={
                "bounds": [0.0, 1.0],
                "maxfevals": budget,
                "seed": seed + 1,
                "verbose": -9,
                "tolfun": 1e-12,
                "tolx": 1e-10,
            },
        )
    else:
        raise SystemExit(f"unknown optimiser {name}")
    return obj


def scaling(problem_name: str, generations: int) -> None:
    from pamid import api

    cfg, _, _ = PROBLEMS[problem_name]
    sim = {**PROBLEM_OVERRIDES.get(problem_name, {}).get("simulator", {}), "step_check": "off"}
    over = {
        **PROBLEM_OVERRIDES.get(problem_name, {}),
        "simulator": sim,  # the island run alone: no step check after it (it runs in the client)
        "ga": {
            **SCALING_GA.get(problem_name, {}),
            "generations": generations,
            "max_time_s": None,
            "polish": {"enabled": False},
        },
    }
    times = {}
    results = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        res = api.identify(cfg, overrides={**over, "compute": {"workers": workers}})
        times[workers] = time.perf_counter() - t0
        results[workers] = res.fitness
        print(
            f"{problem_name}: island run, {workers} worker(s): {times[workers]:.1f} s, fitness {res.fitness:.6g}",
            flush=True,
        )
    print(f"speed-up 2 vs 1 workers: {times[1] / times[2]:.2f}x; same result: {results[1] == results[2]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--problems", default="arm,tanks,elbow")
    ap.add_argument("--optimisers", default=",".join(OPTIMISERS))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--evaluations", type=int, default=20000)
    ap.add_argument("--population", type=int, default=160, help="total population of the GAs")
    ap.add_argument("--scaling", default=None, help="time the config's island run on 1 and 2 Dask workers")
    ap.add_argument("--scaling-generations", type=int, default=40)
    ap.add_argument("--out", default=None, help="write the raw results as JSON here")
    args = ap.parse_args()
    print(f"CPU: {cpu_model()}; {args.evaluations} evaluations per run, {args.seeds} seeds", flush=True)
    if args.scaling:
        scaling(args.scaling, args.scaling_generations)
        return
    raw = {}
    for pname in args.problems.split(","):
        cfg, target, shared = PROBLEMS[pname]
        if shared and not (ROOT.parent / "shared" / "data").exists():
            print(f"{pname}: skipped (../shared/data is absent)")
            continue
        problem = build_problem(cfg, overrides=PROBLEM_OVERRIDES.get(pname))
        ga = {**GA_OPERATORS.get(pname, {}), **(yaml.safe_load(Path(cfg).read_text()).get("ga") or {})}
        from pamid.config import GAConfig

        gcfg = GAConfig(**{k: v for k, v in ga.items() if k in ("pc", "pm", "elite", "tournament")})
        problem.evaluate(np.full((1, problem.dim), 0.5))  # compile outside the timings
        print(f"\n{pname} ({Path(cfg).name}, {problem.dim} parameters, target fitness {target:.4g})", flush=True)
        print(f"{'optimiser':10s} {'median':>10s} {'worst':>10s} {'reached':>8s} {'median t (s)':>13s} {'evals':>7s}")
        for oname in args.optimisers.split(","):
            finals, ttt = [], []
            for seed in range(args.seeds):
                obj = run_one(oname, problem, args.evaluations, seed, args.population, gcfg)
                finals.append(obj.best)
                ttt.append(obj.time_to(target))
                raw.setdefault(pname, {}).setdefault(oname, []).append(
                    {
                        "seed": seed,
                        "fitness": obj.best,
                        "evaluations": obj.n,
                        "time_to_target_s": ttt[-1],
                        "curve": obj.curve,
                    }
                )
            reached = [t for t in ttt if t is not None]
            mt = f"{np.median(reached):.1f}" if len(reached) * 2 > len(ttt) else "-"
            print(
                f"{oname:10s} {np.median(finals):10.5g} {min(finals):10.5g} {len(reached):>4d}/{len(ttt):<3d} "
                f"{mt:>13s} {int(np.median([r['evaluations'] for r in raw[pname][oname]])):>7d}",
                flush=True,
            )
    if args.out:
        Path(args.out).write_text(json.dumps(raw, indent=1))


if __name__ == "__main__":
    main()
