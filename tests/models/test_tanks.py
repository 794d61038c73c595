"""The cascaded tanks model: hand-computed rates, a scipy reference, and a GA fit through
the same simulator and engine as the arm (the model interface at work)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pamid.ga import GAOptions, GeneticAlgorithm
from pamid.identification.problem import Experiment, FitnessSpec, IdentificationProblem
from pamid.models.tanks import TANKS_PARAMS, TanksModel, TanksOptionsModel, tanks_options_rhs, tanks_rhs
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


def _replay_error(model, rhs, vals, u, dt=4.0):
    """Largest difference (V) between the compiled replay (8 RK4 substeps a sample) and DOP853
    at rtol 1e-10 of the column form ``rhs``, from the levels (4, 3) V; output 1.1 x2 + 0.4."""
    c, valid = model.pack(vals[None, :])
    r = replay(model, c, valid, model.initial_state({}, {}, c), u, dt, 8, record=True)

    def f(_t, x, uk):
        dx = np.empty((2, 1))
        rhs(x.reshape(2, 1), uk, c, dx)
        return dx[:, 0]

    x = np.array([4.0, 3.0])
    ref = [1.1 * x[1] + 0.4]
    for k in range(u.shape[0] - 1):
        x = solve_ivp(f, (0, dt), x, method="DOP853", rtol=1e-10, atol=1e-12, args=(u[k],)).y[:, -1]
        ref.append(1.1 * x[1] + 0.4)
    return float(np.max(np.abs(r.traces[:, 0, 0] - np.array(ref))))


@pytest.mark.slow
def test_replay_matches_scipy_without_overflow():
    rng = np.random.default_rng(0)
    u = _inputs(200, rng) * 0.5  # low inputs: no overflow, smooth right-hand side
    assert _replay_error(TanksModel(), tanks_rhs, TRUE, u) < 1e-6  # V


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


# the options (constants.outflow: power, constants.pump: threshold)

OPT = TanksOptionsModel(outflow="power", pump="threshold")
TRUE_OPT = OPT.params.from_dict({**dict(zip(TANKS_PARAMS.names, TRUE, strict=True)), "a1": 0.7, "a3": 0.3, "u0": 0.8})


def option_rates(x, u, vals, model=OPT):
    c, valid = model.pack(vals[None, :])
    assert valid[0]
    dx = np.empty((2, 1))
    tanks_options_rhs(np.array(x, dtype=float).reshape(2, 1), np.array([u]), c, dx)
    return dx[:, 0]


def test_option_rates_by_hand():
    d = option_rates([4.0, 3.0], 2.0, TRUE_OPT)
    assert d[0] == pytest.approx(0.05 * (2.0 - 0.8) - 0.06 * 4.0**0.7, rel=1e-14)
    assert d[1] == pytest.approx(0.05 * 4.0**0.7 - 0.04 * 3.0**0.3, rel=1e-14)
    # below the threshold the pump delivers nothing (not a negative flow)
    assert option_rates([4.0, 3.0], 0.5, TRUE_OPT)[0] == pytest.approx(-0.06 * 4.0**0.7, rel=1e-14)
    # overflow and saturation as without the options
    excess = 0.05 * (10.0 - 0.8) - 0.06 * 8.0**0.7
    d = option_rates([8.0, 3.0], 10.0, TRUE_OPT)
    assert d[0] == pytest.approx(0.0, abs=1e-15)
    assert d[1] == pytest.approx(0.05 * 8.0**0.7 + 0.3 * excess - 0.04 * 3.0**0.3, rel=1e-14)
    assert option_rates([8.0, 9.0], 10.0, TRUE_OPT)[1] == 0.0
    # an empty tank has no outflow; a level below empty (an RK4 stage) none either
    assert option_rates([0.0, 0.0], 0.0, TRUE_OPT).tolist() == [0.0, 0.0]
    assert option_rates([-0.01, -0.02], 0.0, TRUE_OPT).tolist() == [0.0, 0.0]


def test_the_options_at_their_neutral_values_are_the_textbook_model():
    for outflow, pump in (("power", "linear"), ("torricelli", "threshold")):
        m = TanksOptionsModel(outflow=outflow, pump=pump)
        names = m.params.names
        assert names[: len(TANKS_PARAMS)] == TANKS_PARAMS.names
        assert ("a1" in names) == (outflow == "power") and ("u0" in names) == (pump == "threshold")
        neutral = {"a1": 0.5, "a3": 0.5, "u0": 0.0}
        base = dict(zip(TANKS_PARAMS.names, TRUE, strict=True))
        vals = m.params.from_dict({**base, **{k: neutral[k] for k in names[11:]}})
        for x, u in (([4.0, 3.0], 2.0), ([8.0, 3.0], 10.0), ([8.0, 9.0], 10.0), ([0.3, 12.0], 0.4)):
            assert option_rates(x, u, vals, m).tolist() == rates(x, u, TRUE).tolist()


def test_options_select_the_model_and_bad_exponents_are_invalid():
    from pamid.models.tanks import TanksConstants

    assert type(TanksConstants().model()) is TanksModel
    m = TanksConstants(outflow="power").model()
    assert isinstance(m, TanksOptionsModel) and m.params.names[-2:] == ("a1", "a3")
    with pytest.raises(ValueError):
        TanksConstants(outflow="laminar")
    bad = np.tile(TRUE_OPT, (3, 1))
    bad[0, OPT.params.index("a1")] = 0.0
    bad[1, OPT.params.index("a3")] = np.nan
    bad[2, OPT.params.index("u0")] = np.inf
    _, valid = OPT.pack(bad)
    assert not valid.any()


@pytest.mark.slow
def test_the_options_replay_matches_scipy():
    rng = np.random.default_rng(2)
    # no overflow, no saturation, and the lower tank never empty (x^0.3 is stiff at 0):
    # x1 stays within 0.18-3.6 V, x2 within 1.5-7.3 V
    u = _inputs(200, rng)
    assert _replay_error(OPT, tanks_options_rhs, TRUE_OPT, u) < 1e-5  # V


def test_an_exponent_above_one_at_a_tiny_level_gives_a_tiny_outflow():
    from pamid.errors import ModelError

    vals = TRUE_OPT.copy()
    vals[OPT.params.index("a3")] = 2.0
    for level in (1e-300, 1e-200, 1e-160):
        d = option_rates([4.0, level], 2.0, vals)
        assert d[1] == pytest.approx(0.05 * 4.0**0.7, rel=1e-12)  # no outflow to speak of
    with pytest.raises(ModelError, match="unknown tanks options"):
        TanksOptionsModel(outflow="Power")
