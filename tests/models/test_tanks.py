"""The cascaded tanks model: hand-computed rates, a scipy reference, and a GA fit through
the same simulator and engine as the arm (the model interface at work)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pamid.ga import GAOptions, GeneticAlgorithm
from pamid.identification.problem import Experiment, FitnessSpec, IdentificationProblem
from pamid.models.tanks import TANKS_PARAMS, TanksModel, tanks_rhs
from pamid.sim.replay import replay

TRUE = TANKS_PARAMS.from_dict(
    {
        "k1": 0.06,
        "k2": 0.05,
        "k3": 0.04,
        "k4": 0.05,
        "k5": 0.3,
        "h1": 8.0,
        "h2": 9.0,
        "gain": 1.1,
        "offset": 0.4,
        "x1_0": 4.0,
        "x2_0": 3.0,
    }
)


def rates(x, u, vals):
    c, _ = TanksModel().pack(vals[None, :])
    dx = np.empty((2, 1))
    tanks_rhs(np.array(x, dtype=float).reshape(2, 1), np.array([u]), c, dx)
    return dx[:, 0]


def test_rates_by_hand():
    d = rates([4.0, 3.0], 2.0, TRUE)
    assert d[0] == pytest.approx(0.05 * 2 - 0.06 * 2.0)
    assert d[1] == pytest.approx(0.05 * 2.0 - 0.04 * math.sqrt(3.0))
    # overflow: the upper tank stays full and a share k5 of the excess reaches the lower one
    d = rates([8.0, 3.0], 10.0, TRUE)
    excess = 0.05 * 10 - 0.06 * math.sqrt(8.0)
    assert d[0] == pytest.approx(0.0, abs=1e-15)
    assert d[1] == pytest.approx(0.05 * math.sqrt(8.0) + 0.3 * excess - 0.04 * math.sqrt(3.0))
    # the lower tank saturates: no rise beyond h2, draining still allowed
    assert rates([8.0, 9.0], 10.0, TRUE)[1] == 0.0
    assert rates([0.0, 9.5], 0.0, TRUE)[1] == pytest.approx(-0.04 * math.sqrt(9.5))


def _inputs(n, rng):
    u = np.repeat(rng.uniform(1.0, 4.0, n // 25 + 1), 25)[:n]
    return u[:, None]


@pytest.mark.slow
def test_replay_matches_scipy_without_overflow():
    rng = np.random.default_rng(0)
    u = _inputs(200, rng) * 0.5  # low inputs: no overflow, smooth right-hand side
    m = TanksModel()
    c, valid = m.pack(TRUE[None, :])
    dt = 4.0
    r = replay(m, c, valid, m.initial_state({}, {}, c), u, dt, 8, record=True)

    def f(_t, x, uk):
        dx = np.empty((2, 1))
        tanks_rhs(x.reshape(2, 1), uk, c, dx)
        return dx[:, 0]

    x = np.array([4.0, 3.0])
    ref = [1.1 * x[1] + 0.4]
    for k in range(u.shape[0] - 1):
        x = solve_ivp(f, (0, dt), x, method="DOP853", rtol=1e-10, atol=1e-12, args=(u[k],)).y[:, -1]
        ref.append(1.1 * x[1] + 0.4)
    assert np.max(np.abs(r.traces[:, 0, 0] - np.array(ref))) < 1e-6  # V


@pytest.mark.slow
def test_ga_fits_a_synthetic_record_through_the_shared_engine():
    """The same IdentificationProblem, replay kernel, GA and polish as the arm, on another model.

    The sensor gain/offset and the overflow/saturation constants are held at the truth: the
    level scale of a tank is not observable from y alone (x1 -> s x1 with k4 -> s k4,
    k1 -> sqrt(s) k1, k2 -> k2 / sqrt(s) gives the same output), so the test checks the fit,
    not the parameters."""
    from pamid.ga import polish

    rng = np.random.default_rng(1)
    m = TanksModel()
    u = _inputs(400, rng)
    c, valid = m.pack(TRUE[None, :])
    y = replay(m, c, valid, m.initial_state({}, {}, c), u, 4.0, 4, record=True).traces[:, :, 0]
    y = y + rng.normal(0, 0.02, y.shape)
    e = Experiment(name="synthetic", time=np.arange(400) * 4.0, dt=4.0, inputs=u, measured=y, used=np.array([True]))
    spec = FitnessSpec(signals=("y",), units=("V",), scales=np.array([1.0]), weights=np.array([1.0]))
    lo, hi = TANKS_PARAMS.lower.copy(), TANKS_PARAMS.upper.copy()
    hi[:4] = 0.2
    fixed = {k: float(TRUE[TANKS_PARAMS.index(k)]) for k in ("k5", "h1", "h2", "gain", "offset")}
    problem = IdentificationProblem(m, [e], spec, lo, hi, fixed=fixed, step=1.0)
    truth = problem.evaluate_params(TRUE[None, :]).rmse[0, 0]
    ga = GeneticAlgorithm(
        problem.evaluate,
        problem.dim,
        GAOptions(population=100, generations=200),
        np.random.default_rng(3),
        fixed=problem.ga_fixed(),
    )
    res = ga.run()
    pr = polish(
        problem.evaluate,
        res.x,
        fixed=problem.ga_fixed(),
        method="L-BFGS-B",
        loss=lambda f: 1.0 / f if f > 0 else math.inf,
    )
    best = problem.evaluate_params(problem.decode(pr.x[None, :])).rmse[0, 0]
    assert truth == pytest.approx(0.02, rel=0.15)  # the noise floor (V)
    assert best < 2 * truth  # measured: 0.028 V against the truth's 0.019 V
