"""The identification problem: eq. 20 fitness, genome mapping, metrics."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from pamid.errors import ConfigError
from pamid.identification.initial import noise_level, noise_std
from pamid.identification.metrics import fit_percent, nrmse, rmse
from pamid.identification.problem import IdentificationProblem
from pamid.models.arm import ARM_PARAMS


def test_metrics_by_hand():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    yh = np.array([1.0, 2.0, 3.0, 6.0])
    assert rmse(y, yh) == pytest.approx(1.0)  # sqrt(4 / 4)
    # ||y - yhat|| = 2, ||y - mean|| = sqrt(5): 100 (1 - 2 / sqrt 5)
    assert fit_percent(y, yh) == pytest.approx(100 * (1 - 2 / math.sqrt(5)))
    assert fit_percent(y, y) == 100.0
    assert nrmse(y, yh) == pytest.approx(1.0 / np.std(y))
    assert rmse(y, [np.nan] * 4) == math.inf
    assert fit_percent(y, [np.inf] * 4) == -math.inf


def test_fitness_is_inverse_sum_of_pooled_rmse(sample_problem):
    p = sample_problem
    values = ARM_PARAMS.defaults * np.array([1.05, 0.97, 1.1, 1, 1, 1, 1.02, 1, 1])
    ev = p.evaluate_params(values[None, :])
    sims = p.simulate(values)
    # pool the squared errors of all samples of both logs, in deg and kPa, by hand
    err = {j: np.concatenate([s["simulated"][:, j] - s["measured"][:, j] for s in sims]) for j in range(3)}
    pooled = [math.sqrt(np.mean(err[j] ** 2)) for j in range(3)]
    assert ev.rmse[0] == pytest.approx(pooled, rel=1e-9)
    assert ev.fitness[0] == pytest.approx(1.0 / sum(pooled), rel=1e-9)
    assert sims[0]["rmse"]["theta1"] == pytest.approx(
        math.sqrt(np.mean((sims[0]["simulated"][:, 0] - sims[0]["measured"][:, 0]) ** 2))
    )


def test_units_and_weights_change_the_fitness(sample_problem):
    p = sample_problem
    spec = p.fitness_spec
    from dataclasses import replace

    rad = IdentificationProblem(
        p.model,
        p.experiments,
        replace(
            spec, scales=np.array([1.0, 1e-3, 1e-3]), units=("rad", "kPa", "kPa"), weights=np.array([2.0, 1.0, 0.0])
        ),
        p.lower,
        p.upper,
        step=p.step,
    )
    v = ARM_PARAMS.defaults[None, :]
    base = p.evaluate_params(v)
    other = rad.evaluate_params(v)
    assert other.rmse[0, 0] == pytest.approx(math.radians(base.rmse[0, 0]), rel=1e-9)
    assert other.fitness[0] == pytest.approx(1.0 / (2 * other.rmse[0, 0] + other.rmse[0, 1]), rel=1e-9)
    nr = IdentificationProblem(p.model, p.experiments, replace(spec, variant="nrmse"), p.lower, p.upper, step=p.step)
    meas = [np.concatenate([e.measured[:, j] * spec.scales[j] for e in p.experiments]) for j in range(3)]
    expected = 1.0 / sum(base.rmse[0, j] / np.std(meas[j]) for j in range(3))
    assert nr.evaluate_params(v).fitness[0] == pytest.approx(expected, rel=1e-9)
    # the noise variant: each RMSE over its noise level, the per-log levels pooled by samples
    nz = IdentificationProblem(p.model, p.experiments, replace(spec, variant="noise"), p.lower, p.upper, step=p.step)
    levels = []
    for j in range(3):
        n = np.array([e.measured.shape[0] for e in p.experiments], float)
        s2 = np.array([noise_level(e.measured[:, j] * spec.scales[j]) ** 2 for e in p.experiments])
        levels.append(math.sqrt(np.sum(n * s2) / np.sum(n)))
    assert all(x > 0 for x in levels)
    expected = 1.0 / sum(base.rmse[0, j] / levels[j] for j in range(3))
    assert nz.evaluate_params(v).fitness[0] == pytest.approx(expected, rel=1e-9)


def test_noise_level_reads_white_noise_and_the_spread_of_a_quantised_signal():
    rng = np.random.default_rng(0)
    t = np.linspace(0, 10, 2001)
    smooth = np.sin(0.5 * t)
    assert noise_level(smooth + 0.01 * rng.standard_normal(t.size)) == pytest.approx(0.01, rel=0.1)
    # an encoder of 0.1 counts per sample: the second differences are mostly 0, the median
    # reads nothing, the spread of the steps still gives a level of a fraction of a count
    q = 0.01
    coded = np.round(smooth / q) * q
    assert noise_std(coded) == 0.0
    assert 0.02 * q < noise_level(coded) < q
    assert noise_level(np.full(100, 3.0)) == 0.0


def test_the_noise_fitness_refuses_a_signal_that_never_changes(sample_problem):
    p = sample_problem
    spec = replace(p.fitness_spec, variant="noise")
    e = p.experiments[0]
    flat = replace(e, measured=np.column_stack([e.measured[:, 0], np.full(e.measured.shape[0], 2e5), e.measured[:, 2]]))
    with pytest.raises(ConfigError, match="p_left"):
        IdentificationProblem(p.model, (flat,), spec, p.lower, p.upper, step=p.step)
    # weight 0 leaves the signal out: accepted, and the fitness stays finite
    zero = replace(spec, weights=np.array([1.0, 0.0, 1.0]))
    ok = IdentificationProblem(p.model, (flat,), zero, p.lower, p.upper, step=p.step)
    assert np.isfinite(ok.evaluate_params(ARM_PARAMS.defaults[None, :]).fitness).all()


def test_noise_weighted_is_the_noise_variant_and_falls_back_on_a_flat_signal(sample_problem):
    p = sample_problem
    weighted = p.noise_weighted()
    nz = IdentificationProblem(
        p.model, p.experiments, replace(p.fitness_spec, variant="noise"), p.lower, p.upper, step=p.step
    )
    v = ARM_PARAMS.defaults[None, :] * np.array([[1.0] * 9, [1.05, 0.97, 1.1, 1, 1, 1, 1.02, 1, 1]])
    assert np.array_equal(weighted.evaluate_params(v).fitness, nz.evaluate_params(v).fitness)
    # the problem itself is untouched: its fitness stays the paper's sum of RMSEs
    ev = p.evaluate_params(v)
    assert ev.fitness == pytest.approx(1.0 / ev.rmse.sum(axis=1), rel=1e-12)
    assert nz.noise_weighted() is nz
    e = p.experiments[0]
    flat = replace(e, measured=np.column_stack([e.measured[:, 0], np.full(e.measured.shape[0], 2e5), e.measured[:, 2]]))
    assert (
        IdentificationProblem(p.model, (flat,), p.fitness_spec, p.lower, p.upper, step=p.step).noise_weighted() is None
    )


def test_invalid_and_unstable_candidates_score_zero_and_do_not_poison(sample_problem):
    p = sample_problem
    good = ARM_PARAMS.defaults
    bad_b = good.copy()
    bad_b[ARM_PARAMS.index("b")] = 250.0  # b <= L0: no volume
    stiff = good.copy()
    stiff[ARM_PARAMS.index("J_S")] = 1e-6
    ev = p.evaluate_params(np.stack([bad_b, good, stiff]))
    alone = p.evaluate_params(good[None, :])
    assert ev.fitness[0] == 0.0 and ev.fitness[2] == 0.0
    assert ev.status.tolist() == [1, 0, 2]
    assert ev.fitness[1] == alone.fitness[0] > 0


def test_decode_encode_and_fixed(sample_problem):
    p = sample_problem
    lo, hi = ARM_PARAMS.lower.copy(), ARM_PARAMS.upper.copy()
    fixed = IdentificationProblem(p.model, p.experiments, p.fitness_spec, lo, hi, fixed={"Gain": 1.0}, step=p.step)
    g = np.full((1, 9), 0.25)
    vals = fixed.decode(g)
    assert vals[0, 0] == pytest.approx(lo[0] + 0.25 * (hi[0] - lo[0]))
    assert vals[0, ARM_PARAMS.index("Gain")] == 1.0
    assert fixed.ga_fixed() == {ARM_PARAMS.index("Gain"): pytest.approx((1.0 - 0.8) / 0.4)}
    assert np.allclose(fixed.encode(ARM_PARAMS.defaults), p.encode(ARM_PARAMS.defaults))
    assert np.allclose(p.decode(p.encode(ARM_PARAMS.defaults)), ARM_PARAMS.defaults)


def test_bad_bounds_are_refused(sample_problem):
    p = sample_problem
    lo, hi = ARM_PARAMS.lower.copy(), ARM_PARAMS.upper.copy()
    lo[0], hi[0] = hi[0], lo[0]
    with pytest.raises(ConfigError, match=r"parameters.J_S: lower bound .* is above upper bound .*swap"):
        IdentificationProblem(p.model, p.experiments, p.fitness_spec, lo, hi)
    with pytest.raises(ConfigError, match=r"parameters.Gain.fixed: fixed value 2.0 lies outside"):
        IdentificationProblem(
            p.model, p.experiments, p.fitness_spec, ARM_PARAMS.lower, ARM_PARAMS.upper, fixed={"Gain": 2.0}
        )


def test_cutoff_keeps_the_good_exact_and_bounds_the_rest(sample_problem):
    """evaluate_params(cutoff=f): every candidate at or above f is exact; the others stop
    early (status 3) with a fitness between their exact one and f."""
    from pamid.models.arm import ARM_PARAMS
    from pamid.sim.replay import STATUS_STOPPED

    p = sample_problem
    rng = np.random.default_rng(3)
    vals = np.clip(
        ARM_PARAMS.defaults * (1 + 0.08 * rng.standard_normal((60, len(ARM_PARAMS)))),
        ARM_PARAMS.lower,
        ARM_PARAMS.upper,
    )
    exact = p.evaluate_params(vals)
    f = float(np.median(exact.fitness))
    cut = p.evaluate_params(vals, cutoff=f)
    above = exact.fitness >= f
    np.testing.assert_allclose(cut.fitness[above], exact.fitness[above], rtol=1e-12)
    stopped = cut.status == STATUS_STOPPED
    assert stopped.sum() >= 10 and not np.any(stopped & above)
    assert np.all(cut.fitness[stopped] < f)
    assert np.all(cut.fitness[stopped] >= exact.fitness[stopped] * (1 - 1e-12))
    np.testing.assert_allclose(cut.fitness[~stopped], exact.fitness[~stopped], rtol=1e-12)
