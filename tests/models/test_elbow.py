"""The pressure-regulated joint: Tondu's law and the dynamics by hand, replay vs DOP853."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pamid.models.elbow import ELBOW_PARAMS, ElbowModel, elbow_rhs, tondu_force
from pamid.sim.reference import dop853_replay
from pamid.sim.replay import replay


@pytest.fixture(scope="module")
def packed():
    m = ElbowModel()
    c, valid = m.pack(ELBOW_PARAMS.to_si(ELBOW_PARAMS.defaults)[None, :])
    assert valid.all()
    return m, c


def test_tondu_force_by_hand(packed):
    _, c = packed
    r0, a0, k = 8.5e-3, math.radians(20), 1.25
    a, b = 3 / math.tan(a0) ** 2, 1 / math.sin(a0) ** 2
    p, eps = 2e5, 0.15
    expected = math.pi * r0**2 * p * (a * (1 - k * eps) ** 2 - b)
    assert tondu_force(p, eps, c[:, 0]) == pytest.approx(expected, rel=1e-12)
    # by hand: a = 3 / tan^2 20 deg = 22.646, b = 1 / sin^2 20 deg = 8.548, (1 - 1.25 * 0.15)^2 = 0.66016
    assert expected == pytest.approx(math.pi * 8.5e-3**2 * 2e5 * (22.646 * 0.66016 - 8.548), rel=5e-4)
    # beyond the maximal contraction the muscle gives no force, never a push
    assert tondu_force(p, 0.6, c[:, 0]) == 0.0


def test_dynamics_by_hand(packed):
    m, c = packed
    x = np.array([[0.1], [0.2], [3e5], [1e5]])
    dx = np.empty_like(x)
    elbow_rhs(x, np.array([2.5e5, 1.5e5]) + 101_300.0, c, dx)  # commands absolute, states gauge
    cc = c[:, 0]
    e1, e2 = 0.15 + 0.015 * 0.1 / 0.185, 0.15 - 0.015 * 0.1 / 0.185
    torque = 0.015 * (tondu_force(3e5, e1, cc) - tondu_force(1e5, e2, cc))
    acc = (torque - 0.05 * 0.2 - 0.05 * math.tanh(0.2 / 0.01) - 3.5 * math.sin(0.1)) / 0.0036
    assert dx[:, 0] == pytest.approx([0.2, acc, (2.5e5 - 3e5) / 0.1, (1.5e5 - 1e5) / 0.1], rel=1e-9)


@pytest.mark.slow
def test_replay_matches_dop853(packed):
    m, c = packed
    t = np.arange(300) * 0.01
    u = 101_300.0 + np.column_stack(
        [2.1e5 + 0.5e5 * np.sin(2 * np.pi * 0.5 * t), 2.1e5 - 0.5e5 * np.sin(2 * np.pi * 0.5 * t)]
    )  # absolute Pa
    x0 = m.initial_state({"theta": 0.3, "p1_cmd": u[0, 0], "p2_cmd": u[0, 1]}, {}, c)
    assert x0[2:, 0] == pytest.approx([2.1e5, 2.1e5])  # regulated gauge pressures start at the commands
    ref = dop853_replay(m, c, x0, u, 0.01, atol=[1e-12, 1e-10, 1e-3, 1e-3])
    err = {}
    for sub in (10, 40):
        r = replay(m, c, np.array([True]), x0, u, 0.01, sub, record=True)
        assert r.status[0] == 0
        err[sub] = np.max(np.abs(r.traces[:, 0, 0] - ref[:, 0]))
    assert err[10] < 2e-4  # rad, at 1 ms (about the LAAS encoder's quantum, 1.03e-4 rad)
    # converges; slower than fourth order because the smooth Coulomb term Fc tanh(omega / 0.01)
    # is stiff near omega = 0 (Fc / (J omega_c) = 1400 1/s): fit this model with steps <= 1 ms
    assert err[40] < err[10] / 8
    assert np.ptp(ref[:, 0]) > 0.05  # it moves


def test_validity(packed):
    m, _ = packed
    bad = ELBOW_PARAMS.defaults.copy()
    bad[ELBOW_PARAMS.index("J")] = 0.0
    _, valid = m.pack(ELBOW_PARAMS.to_si(np.stack([ELBOW_PARAMS.defaults, bad])))
    assert valid.tolist() == [True, False]


def test_chou_hannaford_is_tondu_with_k_one(packed):
    """docs/model.md's Chou-Hannaford force F = p (3 L^2 - b^2) / (4 pi n^2) written in r0, alpha0, l0
    (D = 2 r0, L = l0 (1 - eps), b = l0 / cos alpha0, n = b sin alpha0 / (pi D)) is Tondu's with k = 1."""
    m, _ = packed
    vals = ELBOW_PARAMS.from_dict({"k": 1.0})
    c, _ = m.pack(ELBOW_PARAMS.to_si(vals)[None, :])
    r0, a0, l0 = 8.5e-3, math.radians(20), 0.185
    b = l0 / math.cos(a0)
    n = b * math.sin(a0) / (math.pi * 2 * r0)
    for p, eps in ((2e5, 0.1), (3.5e5, 0.2), (1e5, 0.0)):
        length = l0 * (1 - eps)
        expected = p * (3 * length**2 - b**2) / (4 * math.pi * n**2)
        assert tondu_force(p, eps, c[:, 0]) == pytest.approx(expected, rel=1e-12)


def _settle(overrides, p1_bar, p2_bar, seconds=20.0):
    m = ElbowModel()
    vals = ELBOW_PARAMS.from_dict(overrides)
    c, valid = m.pack(ELBOW_PARAMS.to_si(vals)[None, :])
    n = int(seconds / 0.01)
    u = np.tile(101_300.0 + np.array([p1_bar, p2_bar]) * 1e5, (n, 1))
    x0 = m.initial_state({"theta": 0.0, "p1_cmd": u[0, 0], "p2_cmd": u[0, 1]}, {}, c)
    r = replay(m, c, valid, x0, u, 0.01, 10, record=True)
    return r.traces[-1, 0, 0]


def test_equilibria_by_hand():
    # no gravity, equal pressures: the muscles balance where both contract by eps0, at theta0
    balanced = _settle({"mgl": 0.0, "theta0": 30.0, "Fc": 0.0, "B": 0.2}, 2.5, 2.5)
    assert balanced == pytest.approx(math.radians(30), abs=1e-6)
    # deflated muscles: the link hangs where the gravity torque vanishes, theta = -offset
    assert _settle({"offset": 10.0, "Fc": 0.0, "B": 0.2}, 0.0, 0.0) == pytest.approx(math.radians(-10), abs=1e-6)
    # a differential pressure moves it the way the torque says: p1 pulls theta up
    assert _settle({"mgl": 0.0, "Fc": 0.0, "B": 0.2}, 3.0, 1.0) > 0.1


def test_braid_friction_grows_with_the_pressures():
    """(Fc + Fp (p1 + p2)) tanh(omega / omega_c) by hand: Fp in N m per bar of gauge pressure."""
    m = ElbowModel()
    base = ELBOW_PARAMS.from_dict({"Fp": 0.0})
    with_fp = ELBOW_PARAMS.from_dict({"Fp": 0.1})
    c, _ = m.pack(ELBOW_PARAMS.to_si(np.stack([base, with_fp])))
    x = np.array([[0.1, 0.1], [0.2, 0.2], [3e5, 3e5], [1e5, 1e5]])
    dx = np.empty_like(x)
    elbow_rhs(x, np.array([[2.5e5, 2.5e5], [1.5e5, 1.5e5]]) + 101_300.0, c, dx)
    extra = 0.1 * (3.0 + 1.0) * math.tanh(0.2 / 0.01)  # N m: 0.1 N m/bar x 4 bar
    assert (dx[1, 0] - dx[1, 1]) * 0.0036 == pytest.approx(extra, rel=1e-9)


def test_options_are_neutral_at_their_defaults():
    """Fs = 0, rex = 1, dpmax = 0, rexdp = 1, deps2 = 0, Kstop = 0, pth = 0 (the defaults) give the plain
    model's derivatives."""
    m = ElbowModel()
    d = ELBOW_PARAMS.defaults
    names = ("Fs", "ws", "rex", "dpmax", "rexdp", "deps2", "zh", "Kstop", "pth")
    assert [d[ELBOW_PARAMS.index(n)] for n in names] == [0.0, 0.1, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0]
    c, _ = m.pack(ELBOW_PARAMS.to_si(d)[None, :])
    x = np.array([[0.1], [0.2], [3e5], [1e5]])
    dx = np.empty_like(x)
    elbow_rhs(x, np.array([1.5e5, 2.5e5]) + 101_300.0, c, dx)  # one muscle filling, one exhausting
    assert dx[2:, 0] == pytest.approx([(1.5e5 - 3e5) / 0.1, (2.5e5 - 1e5) / 0.1], rel=1e-12)


def test_regulator_options_by_hand():
    """Exhausting with lag rex * tau, filling with tau, both limited to |p'| <= dpmax."""
    m = ElbowModel()
    slow_exhaust = ELBOW_PARAMS.from_dict({"rex": 2.0})
    limited = ELBOW_PARAMS.from_dict({"dpmax": 10.0})  # bar/s
    c, _ = m.pack(ELBOW_PARAMS.to_si(np.stack([slow_exhaust, limited])))
    x = np.array([[0.1, 0.1], [0.0, 0.0], [3e5, 3e5], [1e5, 1e5]])
    dx = np.empty_like(x)
    u = np.array([[1.5e5, 1.5e5], [2.5e5, 1.2e5]]) + 101_300.0
    elbow_rhs(x, u, c, dx)
    assert dx[2:, 0] == pytest.approx([(1.5e5 - 3e5) / 0.2, (2.5e5 - 1e5) / 0.1], rel=1e-12)
    assert dx[2:, 1] == pytest.approx([-10e5, (1.2e5 - 1e5) / 0.1], rel=1e-12)  # the exhaust limited, the fill not


def test_asymmetric_rate_limit_by_hand():
    """rexdp scales the exhaust's rate limit only: fill p' <= dpmax, exhaust p' >= -rexdp dpmax."""
    m = ElbowModel()
    vals = ELBOW_PARAMS.from_dict({"dpmax": 10.0, "rexdp": 0.5})  # bar/s; the exhaust limit 5 bar/s
    c, _ = m.pack(ELBOW_PARAMS.to_si(vals)[None, :])
    x = np.array([[0.1], [0.0], [3e5], [1e5]])
    dx = np.empty_like(x)
    elbow_rhs(x, np.array([0.5e5, 4e5]) + 101_300.0, c, dx)  # muscle 1 exhausting fast, muscle 2 filling fast
    assert dx[2:, 0] == pytest.approx([-5e5, 10e5], rel=1e-12)
    elbow_rhs(x, np.array([2.9e5, 1.2e5]) + 101_300.0, c, dx)  # small errors: the lag, not the limits
    assert dx[2:, 0] == pytest.approx([(2.9e5 - 3e5) / 0.1, (1.2e5 - 1e5) / 0.1], rel=1e-12)
    _, valid = m.pack(ELBOW_PARAMS.to_si(ELBOW_PARAMS.from_dict({"rexdp": 0.0}))[None, :])
    assert not valid[0]


def test_stribeck_and_asymmetry_by_hand():
    m = ElbowModel()
    vals = ELBOW_PARAMS.from_dict({"Fs": 0.2, "ws": 0.5, "deps2": 0.03})
    c, _ = m.pack(ELBOW_PARAMS.to_si(vals)[None, :])
    cc = c[:, 0]
    x = np.array([[0.1], [0.2], [3e5], [1e5]])
    dx = np.empty_like(x)
    elbow_rhs(x, np.array([3e5, 1e5]) + 101_300.0, c, dx)
    e1, e2 = 0.15 + 0.015 * 0.1 / 0.185, 0.15 + 0.03 - 0.015 * 0.1 / 0.185
    torque = 0.015 * (tondu_force(3e5, e1, cc) - tondu_force(1e5, e2, cc))
    fr = 0.05 * 0.2 + (0.05 + 0.2 * math.exp(-((0.2 / 0.5) ** 2))) * math.tanh(0.2 / 0.01)
    assert dx[1, 0] == pytest.approx((torque - fr - 3.5 * math.sin(0.1)) / 0.0036, rel=1e-9)


@pytest.mark.slow
def test_dahl_friction_by_hand_and_against_dop853():
    from pamid.models.elbow import ElbowDahlModel, elbow_dahl_rhs

    m = ElbowDahlModel()
    vals = ELBOW_PARAMS.from_dict({"zh": 2.0, "Fc": 0.1, "Fp": 0.02, "J": 0.03, "B": 0.2})
    c, valid = m.pack(ELBOW_PARAMS.to_si(vals)[None, :])
    zh = math.radians(2.0)
    x = np.array([[0.1], [0.3], [3e5], [1e5], [0.5 * zh]])
    dx = np.empty_like(x)
    elbow_dahl_rhs(x, np.array([3e5, 1e5]) + 101_300.0, c, dx)
    cc = c[:, 0]
    e1, e2 = 0.15 + 0.015 * 0.1 / 0.185, 0.15 - 0.015 * 0.1 / 0.185
    torque = 0.015 * (tondu_force(3e5, e1, cc) - tondu_force(1e5, e2, cc))
    fr = 0.2 * 0.3 + (0.1 + 0.02 * 4.0) * 0.5
    assert dx[1, 0] == pytest.approx((torque - fr - 3.5 * math.sin(0.1)) / 0.03, rel=1e-9)
    assert dx[4, 0] == pytest.approx(0.3 - 0.3 * 0.5, rel=1e-12)
    # the replay converges to DOP853 on a sine (the Dahl state is smooth enough for RK4)
    t = np.arange(300) * 0.01
    u = 101_300.0 + np.column_stack(
        [2.1e5 + 0.5e5 * np.sin(2 * np.pi * 0.5 * t), 2.1e5 - 0.5e5 * np.sin(2 * np.pi * 0.5 * t)]
    )
    x0 = m.initial_state({"theta": 0.3, "p1_cmd": u[0, 0], "p2_cmd": u[0, 1]}, {}, c)
    assert x0.shape == (5, 1) and x0[4, 0] == 0.0
    ref = dop853_replay(m, c, x0, u, 0.01, atol=[1e-12, 1e-10, 1e-3, 1e-3, 1e-12])
    r = replay(m, c, valid, x0, u, 0.01, 4, record=True)
    assert r.status[0] == 0
    assert np.max(np.abs(r.traces[:, 0, 0] - ref[:, 0])) < 1e-4  # rad, at 2.5 ms
    assert np.ptp(ref[:, 0]) > 0.05


def test_joint_stop_by_hand():
    """Kstop max(theta_stop - theta, 0): a compliant lower stop, nothing above theta_stop."""
    m = ElbowModel()
    vals = ELBOW_PARAMS.from_dict({"Kstop": 5.0, "theta_stop": 2.0, "Fc": 0.0})
    plain = ELBOW_PARAMS.from_dict({"Fc": 0.0})
    c, _ = m.pack(ELBOW_PARAMS.to_si(np.stack([vals, plain, vals, plain])))
    x = np.array([[-0.1, -0.1, 0.1, 0.1], [0.0] * 4, [2e5] * 4, [2e5] * 4])
    dx = np.empty_like(x)
    elbow_rhs(x, np.full((2, 4), 2e5 + 101_300.0), c, dx)
    assert (dx[1, 0] - dx[1, 1]) * 0.0036 == pytest.approx(5.0 * (math.radians(2.0) + 0.1), rel=1e-9)
    assert dx[1, 2] == dx[1, 3]


def test_threshold_pressure_by_hand(packed):
    """pth: Tondu's force from the pressure above the threshold, none below it."""
    _, c0 = packed
    m = ElbowModel()
    c, valid = m.pack(ELBOW_PARAMS.to_si(ELBOW_PARAMS.from_dict({"pth": 0.4}))[None, :])  # bar
    assert valid.all()
    r0, a0, k = 8.5e-3, math.radians(20), 1.25
    a, b = 3 / math.tan(a0) ** 2, 1 / math.sin(a0) ** 2
    p, eps = 2e5, 0.15
    expected = math.pi * r0**2 * (p - 0.4e5) * (a * (1 - k * eps) ** 2 - b)
    assert tondu_force(p, eps, c[:, 0]) == pytest.approx(expected, rel=1e-12)
    # by hand: pi 8.5e-3^2 m^2 x 1.6e5 Pa x (22.646 x 0.66016 - 8.548) = 0.8 x the force at pth = 0
    assert tondu_force(p, eps, c[:, 0]) == pytest.approx(0.8 * tondu_force(p, eps, c0[:, 0]), rel=1e-12)
    assert tondu_force(0.3e5, eps, c[:, 0]) == 0.0  # below the threshold: no force, never a push
    # the pair's torque: at theta = 0.1 rad, p1 = 2 bar, p2 = 1 bar, at rest (no friction, no Stribeck)
    x = np.array([[0.1], [0.0], [2e5], [1e5]])
    dx = np.empty_like(x)
    elbow_rhs(x, np.array([2e5, 1e5]) + 101_300.0, c, dx)
    e1, e2 = 0.15 + 0.015 * 0.1 / 0.185, 0.15 - 0.015 * 0.1 / 0.185
    area = math.pi * r0**2
    torque = 0.015 * area * (1.6e5 * (a * (1 - k * e1) ** 2 - b) - 0.6e5 * (a * (1 - k * e2) ** 2 - b))
    assert dx[1, 0] == pytest.approx((torque - 3.5 * math.sin(0.1)) / 0.0036, rel=1e-9)
