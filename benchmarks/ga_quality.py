"""The GA's quality at equal budget: pamid's GA vs scipy's differential_evolution vs pymoo's GA.

    pip install -e ".[bench]"        # pymoo, for this benchmark only
    python benchmarks/ga_quality.py [--seeds 5] [--out benchmarks/ga_quality.json]

The identification is also run with pamid's early stop (``ga.cutoff_quantile: 0.5``), to
show what it costs in quality at the same number of evaluations.

Problems (all minimised; pamid's GA maximises the negative): the identification of the
shipped sample (the sum of the three pooled RMSEs, deg + kPa + kPa, i.e. 1 / eq. 20),
Rastrigin-10 on [-5.12, 5.12]^10 and Rosenbrock-10 on [-2.048, 2.048]^10. Every optimiser
gets the same number of objective evaluations and works in the unit cube; the table shows
the median (and worst) best value over the seeds. Defaults of each library otherwise,
population 50 for all (scipy's popsize is per dimension: 5 x d = 45-50).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def rastrigin(z):
    x = -5.12 + 10.24 * z
    return 10 * x.shape[1] + np.sum(x * x - 10 * np.cos(2 * np.pi * x), axis=1)


def rosenbrock(z):
    x = -2.048 + 4.096 * z
    return np.sum(100 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1 - x[:, :-1]) ** 2, axis=1)


def identification():
    from pamid.api import build_problem

    p = build_problem(ROOT / "configs" / "quickstart.yaml")
    free = [i for i in range(p.dim) if i not in p.ga_fixed()]

    def f(z, cutoff=None):
        """Sum of RMSEs; with ``cutoff`` (a sum) candidates certainly above it may stop early
        and return a lower bound that is still above it."""
        fit = p.evaluate(z, cutoff=None if cutoff is None else 1.0 / cutoff)
        return np.where(fit > 0, 1.0 / np.maximum(fit, 1e-300), 1e6)

    return f, len(free)


class Counted:
    """Counts evaluations and keeps the best value seen (batch objective ``(n, d) -> (n,)``)."""

    def __init__(self, f):
        self.f, self.n, self.best = f, 0, np.inf

    def __call__(self, z, **kw):
        z = np.atleast_2d(z)
        v = self.f(np.clip(z, 0, 1), **kw)
        self.n += z.shape[0]
        self.best = min(self.best, float(np.min(v)))
        return v


def run_pamid(f, d, budget, seed, pop=50):
    from pamid.ga import GAOptions, GeneticAlgorithm

    cf = Counted(f)
    ga = GeneticAlgorithm(
        lambda z: -cf(z), d, GAOptions(population=pop, generations=10**6), np.random.default_rng(seed)
    )
    state = ga.init()
    while cf.n < budget:
        state = ga.step(state)
    return cf.best, cf.n


def run_pamid_cut(f, d, budget, seed, pop=50):
    """pamid's GA with the early stop (``cutoff_quantile 0.5``): children certainly worse than
    the population's median stop simulating (identification only)."""
    from pamid.ga import GAOptions, GeneticAlgorithm

    cf = Counted(f)

    def neg(z, cutoff=None):  # the GA maximises -sum; its cutoff is a -sum
        return -cf(z, cutoff=None if cutoff is None or cutoff >= 0 else -cutoff)

    ga = GeneticAlgorithm(
        neg, d, GAOptions(population=pop, generations=10**6, cutoff_quantile=0.5), np.random.default_rng(seed)
    )
    state = ga.init()
    while cf.n < budget:
        state = ga.step(state)
    return cf.best, cf.n


def run_scipy(f, d, budget, seed, pop=50):
    from scipy.optimize import differential_evolution

    cf = Counted(f)
    popsize = max(1, pop // d)
    try:
        differential_evolution(
            lambda zt: cf(zt.T),
            [(0, 1)] * d,
            popsize=popsize,
            maxiter=10**6,
            tol=0,
            atol=0,
            polish=False,
            seed=seed,
            vectorized=True,
            updating="deferred",
            callback=lambda *a, **k: cf.n >= budget,
        )
    except StopIteration:
        pass
    return cf.best, cf.n


def run_pymoo(f, d, budget, seed, pop=50):
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    cf = Counted(f)

    class P(Problem):
        def __init__(self):
            super().__init__(n_var=d, n_obj=1, xl=0.0, xu=1.0)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = cf(x)

    minimize(P(), GA(pop_size=pop), ("n_evals", budget), seed=seed, verbose=False)
    return cf.best, cf.n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "ga_quality.json"))
    args = ap.parse_args()
    ident, d_ident = identification()
    problems = {
        "identification (sum of RMSEs)": (ident, d_ident, 3000),
        "Rastrigin-10": (rastrigin, 10, 20000),
        "Rosenbrock-10": (rosenbrock, 10, 20000),
    }
    runners = {"pamid GA": run_pamid, "scipy DE": run_scipy}
    try:
        import pymoo  # noqa: F401

        runners["pymoo GA"] = run_pymoo
    except ImportError:
        print("pymoo is not installed (pip install -e '.[bench]'): its column is left out")
    runners["pamid GA, early stop"] = run_pamid_cut
    results = {}
    for pname, (f, d, budget) in problems.items():
        results[pname] = {"budget": budget}
        for rname, run in runners.items():
            if run is run_pamid_cut and f is not ident:
                continue  # the early stop needs an objective that can stop (a simulation)
            t0 = time.perf_counter()
            vals = [run(f, d, budget, seed)[0] for seed in range(args.seeds)]
            results[pname][rname] = {
                "median": float(np.median(vals)),
                "worst": float(np.max(vals)),
                "values": vals,
                "seconds": time.perf_counter() - t0,
            }
    names = list(runners)
    print(f"{'problem (evaluations)':<40}" + "".join(f"{n:>24}" for n in names))
    for pname, r in results.items():
        cells = "".join((f"{r[n]['median']:>12.4g} ({r[n]['worst']:.3g})" if n in r else "-").rjust(24) for n in names)
        print(f"{pname + ' (' + str(r['budget']) + ')':<40}{cells}")
    print(f"median best over {args.seeds} seeds (worst in parentheses); lower is better")
    Path(args.out).write_text(json.dumps(results, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
