"""Tests of the local polish of a GA result."""

from __future__ import annotations

import numpy as np
import pytest

from pamid.errors import OptimizerError
from pamid.ga import POLISH_METHODS, PolishResult, polish

TARGET = np.array([0.2, 0.7, 0.45, 0.9])


def smooth(x: np.ndarray) -> np.ndarray:
    """Fitness (maximised) of a smooth, ill-scaled quadratic bowl with optimum TARGET."""
    w = np.array([1.0, 10.0, 100.0, 3.0])
    return -np.sum(w * (x - TARGET) ** 2, axis=1)


@pytest.mark.parametrize("method", ["Powell", "L-BFGS-B", "Nelder-Mead"])
def test_polish_improves_a_point_on_a_smooth_function(method):
    calls = []

    def fn(x):
        calls.append(x.shape)
        return smooth(x)

    x0 = np.array([0.5, 0.5, 0.5, 0.5])
    res = polish(fn, x0, method=method)
    assert isinstance(res, PolishResult)
    assert res.fitness > smooth(x0[None])[0] + 0.1
    assert res.fitness > -1e-6
    assert np.allclose(res.x, TARGET, atol=2e-3)
    assert res.fitness == smooth(res.x[None])[0]
    assert res.nfev == len(calls) and all(s == (1, 4) for s in calls)
    assert res.success and "improved" in res.message


def test_polish_stays_in_bounds_and_keeps_fixed_genes():
    seen = []

    def fn(x):
        seen.append(x[0].copy())
        # optimum outside the cube in gene 0: the bound must hold
        return -np.sum((x - np.array([-1.0, 0.3, 0.6])) ** 2, axis=1)

    res = polish(fn, np.array([0.5, 0.5, 0.5]), fixed={2: 0.25})
    seen = np.array(seen)
    assert np.all((seen >= 0.0) & (seen <= 1.0))
    assert np.all(seen[:, 2] == 0.25)
    assert res.x[2] == 0.25
    assert res.x[0] == pytest.approx(0.0, abs=1e-6) and res.x[1] == pytest.approx(0.3, abs=1e-4)


def test_polish_never_returns_a_worse_point():
    x0 = np.array([0.6, 0.4])

    def spike(x):
        # x0 is an isolated spike: every other point is worse, and the local
        # optimiser ends somewhere else (near the smooth optimum at 0)
        f = -np.sum(x**2, axis=1)
        f[np.all(x == x0, axis=1)] = 1.0
        return f

    for method in ("Powell", "L-BFGS-B"):
        res = polish(spike, x0, method=method)
        assert res.fitness == 1.0 and np.array_equal(res.x, x0)
        assert "no better point" in res.message


def test_polish_handles_non_finite_fitness():
    def fn(x):
        f = smooth(x)
        f[x[:, 1] > 0.8] = np.nan
        return f

    x0 = np.array([0.4, 0.6, 0.5, 0.6])
    res = polish(fn, x0)
    assert np.isfinite(res.fitness) and res.fitness > fn(x0[None])[0]
    # a start point with non-finite fitness is still improved
    res = polish(fn, np.array([0.4, 0.9, 0.5, 0.6]))
    assert np.isfinite(res.fitness)


def test_polish_custom_loss_for_inverse_rmse_fitness():
    def inv_rmse(x):
        return 1.0 / (1e-3 + np.sqrt(np.mean((x - TARGET) ** 2, axis=1)))

    x0 = np.full(4, 0.5)
    res = polish(inv_rmse, x0, loss=lambda f: 1.0 / f)
    assert res.fitness > 900.0  # RMSE + 1e-3 < 1.1e-3


def test_polish_maxiter_limits_the_work():
    short = polish(smooth, np.full(4, 0.5), maxiter=1)
    full = polish(smooth, np.full(4, 0.5))
    assert short.nfev < full.nfev
    assert short.fitness <= full.fitness


def test_polish_with_every_gene_fixed_only_evaluates_x0():
    res = polish(smooth, np.full(4, 0.5), fixed={0: 0.5, 1: 0.5, 2: 0.5, 3: 0.5})
    assert res.nfev == 1 and res.success and np.array_equal(res.x, np.full(4, 0.5))


def _smooth_residuals(_genome):
    """The residuals of :func:`smooth` (the same at every genome): their squares sum to minus
    its fitness."""
    w = np.sqrt(np.array([1.0, 10.0, 100.0, 3.0]))
    return lambda genomes: w * (genomes - TARGET)


def test_polish_methods_are_all_accepted():
    for method in POLISH_METHODS:
        extra = {"residuals": _smooth_residuals} if method == "least-squares" else {}
        res = polish(smooth, np.full(4, 0.5), method=method.lower(), maxiter=10, **extra)
        assert res.fitness >= smooth(np.full((1, 4), 0.5))[0]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "BFGS"}, "polish.method: method must be one of Powell, Nelder-Mead, L-BFGS-B"),
        ({"maxiter": 0}, "polish.maxiter: maxiter must be a positive integer or None, got 0"),
        ({"x0": np.array([0.5, 1.5])}, "polish.x0: x0 must lie in the unit cube [0, 1], got [0.5, 1.5]"),
        ({"x0": np.zeros((2, 2))}, "polish.x0: x0 must be a non-empty 1-D genome, got shape (2, 2)"),
        ({"fixed": {3: 0.5}}, "polish.fixed: fixed gene index must be an integer in [0, 1], got 3"),
        ({"fixed": {0: -0.5}}, "polish.fixed: fixed gene 0 has value -0.5, outside [0, 1]"),
        ({"loss": 3}, "polish.loss: loss must be callable or None, got int"),
    ],
)
def test_polish_validation_messages(kwargs, message):
    args = {"x0": np.array([0.5, 0.5])}
    args.update(kwargs)
    x0 = args.pop("x0")
    with pytest.raises(OptimizerError) as err:
        polish(lambda x: -np.sum(x**2, axis=1), x0, **args)
    assert message in str(err.value)


def test_polish_reports_a_bad_evaluate_shape():
    with pytest.raises(OptimizerError, match=r"polish.evaluate: evaluate must return 1 value"):
        polish(lambda x: np.zeros(3), np.array([0.5, 0.5]))


def test_cma_polish_evaluates_whole_generations_and_depends_only_on_its_seed():
    batches = []

    def fn(x):
        batches.append(x.shape[0])
        return smooth(x)

    x0 = np.array([0.5, 0.5, 0.5, 0.5])
    res = polish(fn, x0, method="CMA-ES", seed=3)
    assert res.fitness > -1e-8 and np.allclose(res.x, TARGET, atol=1e-4)
    assert res.nfev == sum(batches) and max(batches) > 1  # populations, not single genomes
    np.random.seed(99)  # the global numpy state plays no part
    again = polish(smooth, x0, method="CMA-ES", seed=3)
    other = polish(smooth, x0, method="CMA-ES", seed=4, maxiter=3)
    assert np.array_equal(again.x, res.x) and again.nfev == res.nfev
    assert not np.array_equal(other.x, res.x)


def test_cma_polish_keeps_fixed_genes_and_bounds():
    seen = []

    def fn(x):
        seen.append(x.copy())
        return -np.sum((x - np.array([-1.0, 0.3, 0.6])) ** 2, axis=1)

    res = polish(fn, np.array([0.5, 0.5, 0.5]), fixed={2: 0.25}, method="CMA-ES", seed=0)
    allx = np.concatenate(seen)
    assert np.all((allx >= 0) & (allx <= 1)) and np.all(allx[:, 2] == 0.25)
    assert res.x[0] == pytest.approx(0.0, abs=1e-3) and res.x[1] == pytest.approx(0.3, abs=1e-3)


def test_cma_polish_step_sizes_run_in_turn_each_from_the_best_so_far():
    batches = []

    def fn(x):
        batches.append(x.copy())
        return smooth(x)

    x0 = np.array([0.5, 0.5, 0.5, 0.5])
    res = polish(fn, x0, method="CMA-ES", maxiter=5, sigma0=[0.2, 0.002], seed=1)
    lam = 4 + int(3 * np.log(4))  # CMA-ES's default population for 4 genes
    assert [len(b) for b in batches] == [1] + [lam] * 10 and res.nfev == 1 + 10 * lam
    first = np.concatenate(batches[:6])
    best = first[int(np.argmax(smooth(first)))]
    start = batches[6]  # the second run's first generation: around the best so far, at its own scale
    assert np.abs(start.mean(axis=0) - best).max() < 5 * 0.002
    assert 0.0005 < start.std(axis=0).mean() < 0.006
    assert 0.05 < batches[1].std(axis=0).mean() < 0.4  # the first run's at 0.2
    assert res.fitness >= smooth(first).max()
    assert "; " in res.message  # why each run stopped


def test_cma_polish_one_step_size_is_the_default_run():
    x0 = np.array([0.3, 0.5, 0.6, 0.5])
    base = polish(smooth, x0, method="CMA-ES", maxiter=20, seed=5)
    for sigma0 in (0.1, [0.1]):
        same = polish(smooth, x0, method="CMA-ES", maxiter=20, seed=5, sigma0=sigma0)
        assert np.array_equal(same.x, base.x) and same.nfev == base.nfev
    other = polish(smooth, x0, method="CMA-ES", maxiter=20, seed=5, sigma0=0.05)
    assert not np.array_equal(other.x, base.x)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"method": "Powell", "sigma0": 0.1}, "polish.sigma0: sigma0 is CMA-ES's step size; method Powell has none"),
        ({"method": "CMA-ES", "sigma0": 0.0}, "polish.sigma0: sigma0 must be a step size in (0, 1]"),
        ({"method": "CMA-ES", "sigma0": [0.1, 2.0]}, "polish.sigma0: sigma0 must be a step size in (0, 1]"),
        ({"method": "CMA-ES", "sigma0": []}, "or a non-empty list of them, got []"),
        ({"method": "CMA-ES", "sigma0": [True]}, "polish.sigma0: sigma0 must be a step size"),
    ],
)
def test_polish_sigma0_validation(kwargs, message):
    with pytest.raises(OptimizerError) as err:
        polish(smooth, np.array([0.5, 0.5, 0.5, 0.5]), **kwargs)
    assert message in str(err.value)


@pytest.mark.parametrize("islands", [False, True])
def test_the_search_and_its_polish_may_maximise_different_functions(islands):
    """``Polish(evaluate=...)``: the GA on one function, the polish from its best
    (each archive member's, with islands) on another; evaluations of both are counted."""
    from pamid.ga import GAOptions
    from pamid.ga.islands import IslandOptions
    from pamid.ga.search import Objective, Optimizer, Polish, Search

    def near(x):  # the search's: optimum at 0.3 in every gene
        return -np.sum((x - 0.3) ** 2, axis=1)

    calls = []

    def whole(x):  # the polish's: TARGET
        calls.append(len(x))
        return smooth(x)

    opt = GAOptions(population=20, generations=30)
    isl = IslandOptions(count=2, migration_every=5, archive=2) if islands else None
    search = Search(Optimizer.of("ga", opt, isl), Objective(near, 4), polish=Polish("Powell", evaluate=whole))
    run = search.run(3)
    assert np.allclose(run.ga.x, 0.3, atol=0.1)  # the GA found its own optimum
    assert np.allclose(run.x, TARGET, atol=2e-3)  # the polish went to the other one
    assert run.polish["fitness_before"] == run.ga.fitness and run.polish["fitness_after"] == smooth(run.x[None])[0]
    assert run.polish["nfev"] == sum(calls) and run.evaluations == run.ga.evaluations + sum(calls)
