"""The least-squares polish (pamid.ga.lsq) on problems with known optima, and the identification
problem's residual vector against its fitness."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from scipy.optimize import minimize

from pamid.ga.polish import polish

T = np.linspace(0.0, 2.0, 41)


def _decay(genomes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two signals of a decay: amplitude a in [0, 4] and rate k in [0, 5] from the unit cube."""
    a = 4.0 * genomes[:, 0:1]
    k = 5.0 * genomes[:, 1:2]
    return a * np.exp(-k * T), a * k * np.exp(-k * T)  # y and -y'


TRUE = np.array([[0.6, 0.44]])  # a = 2.4, k = 2.2
Y1, Y2 = (s[0] for s in _decay(TRUE))
NOISE = np.random.default_rng(3).normal(0.0, 0.01, size=(2, T.size))
M1, M2 = Y1 + NOISE[0], Y2 + NOISE[1]
W = np.array([1.0, 0.5])  # the fitness: 1 / (w1 RMSE1 + w2 RMSE2), pamid's form


def _fitness(genomes: np.ndarray) -> np.ndarray:
    y1, y2 = _decay(np.atleast_2d(genomes))
    d = W[0] * np.sqrt(np.mean((y1 - M1) ** 2, axis=1)) + W[1] * np.sqrt(np.mean((y2 - M2) ** 2, axis=1))
    return 1.0 / d


def _residuals(genome: np.ndarray):
    """The residual vector weighted at ``genome``: sqrt(a_j) r_j with a_j = c_j / sqrt(SSE_j)."""
    y1, y2 = (s[0] for s in _decay(genome[None, :]))
    coef = W / math.sqrt(T.size)
    a = coef / np.sqrt([np.sum((y1 - M1) ** 2), np.sum((y2 - M2) ** 2)])

    def fun(genomes):
        g1, g2 = _decay(genomes)
        return np.concatenate([(g1 - M1) * math.sqrt(a[0]), (g2 - M2) * math.sqrt(a[1])], axis=1)

    return fun


def test_the_weighted_residuals_square_to_the_fitness_denominator():
    x = np.array([0.5, 0.5])
    assert np.sum(_residuals(x)(x[None, :]) ** 2) == pytest.approx(1.0 / _fitness(x)[0], rel=1e-12)


def test_least_squares_reaches_the_fitness_optimum_that_nelder_mead_finds():
    x0 = np.array([0.45, 0.6])
    res = polish(_fitness, x0, method="least-squares", residuals=_residuals)
    ref = minimize(lambda z: 1.0 / _fitness(z)[0], x0, method="Nelder-Mead", options={"xatol": 1e-11, "fatol": 1e-14})
    assert res.fitness >= _fitness(ref.x)[0] * (1 - 1e-9)
    np.testing.assert_allclose(res.x, ref.x, atol=2e-6)
    assert "rank" not in res.message and res.nfev < 400


def test_a_product_alone_determined_is_reported_and_still_fitted():
    # y = (a b) t: only the product is determined; the Jacobian has rank 1
    meas = 1.5 * T

    def fit(genomes):
        g = np.atleast_2d(genomes)
        return 1.0 / (np.sqrt(np.mean((4 * g[:, :1] * g[:, 1:2] * T - meas) ** 2, axis=1)) + 1e-12)

    def resid(genome):
        def fun(genomes):
            return 4 * genomes[:, :1] * genomes[:, 1:2] * T - meas

        return fun

    res = polish(fit, np.array([0.3, 0.4]), method="least-squares", residuals=resid)
    assert 4 * res.x[0] * res.x[1] == pytest.approx(1.5, rel=1e-6)
    assert "rank 1 of 2" in res.message


def test_without_residuals_it_is_one_error():
    from pamid.errors import OptimizerError

    with pytest.raises(OptimizerError, match="residual vector"):
        polish(_fitness, np.array([0.5, 0.5]), method="least-squares")


def test_a_failed_candidate_shrinks_the_step_and_never_returns_worse(monkeypatch):
    def resid(genome):
        inner = _residuals(genome)

        def fun(genomes):
            out = inner(genomes)
            out[genomes[:, 1] > 0.5] = np.nan  # k above 2.5 fails to simulate
            return out

        return fun

    x0 = np.array([0.45, 0.3])
    res = polish(_fitness, x0, method="least-squares", residuals=resid)
    assert res.fitness >= _fitness(x0)[0] and res.x[1] <= 0.5


def test_identification_residuals_square_to_one_over_the_fitness(sample_problem):
    p = sample_problem
    rng = np.random.default_rng(0)
    x = rng.uniform(0.3, 0.7, size=p.dim)
    fun = p.residual_function(x)
    r = fun(np.stack([x, x]))
    assert r.shape[0] == 2 and np.array_equal(r[0], r[1])
    assert np.sum(r[0] ** 2) == pytest.approx(1.0 / p.evaluate(x[None, :])[0], rel=1e-9)


def test_tune_controller_refuses_it_in_one_line(tmp_path, root):
    from pamid.config.control import load_control_config
    from pamid.errors import ConfigError

    cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    cfg["ga"] = {**cfg.get("ga", {}), "polish": {"enabled": True, "method": "least-squares"}}
    p = tmp_path / "t.yaml"
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="least-squares needs a residual vector") as info:
        load_control_config(p)
    assert "\n" not in str(info.value)
