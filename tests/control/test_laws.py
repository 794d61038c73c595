"""Control laws against hand computations from docs/controllers.md section 1, and the HOSMC
equivalent control keeping dS/dt = -G sw(S) in a noise-free continuous check."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pamid.control import laws
from pamid.control.references import sine
from pamid.models.arm import ARM_PARAMS, ArmModel, arm_derivatives

P_ATM, P_S, G_, RT = 101_300.0, 707_000.0, 1.4, 287.0 * 293.0
L0, D, BT, R = 0.252446, 0.035406, 0.38502, 0.1
J, BV, CF, CR, GAIN = 0.0159607, 0.00704255, 0.0889213, 0.538054, 0.988137


@pytest.fixture(scope="module")
def ch():
    c, _ = ArmModel().pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    return c[:, 0]


def psi(pu, pd):
    """docs/model.md section 5, written out independently."""
    a = CF * 10e-6
    r = pd / pu
    if r <= CR:
        return a * pu * math.sqrt(G_ / RT * (2 / (G_ + 1)) ** ((G_ + 1) / (G_ - 1)))
    return a * pu * math.sqrt(2 * G_ / (RT * (G_ - 1))) * math.sqrt(1 - r ** ((G_ - 1) / G_)) * r ** (1 / G_)


def by_hand(theta, omega, pa, pb):
    n = BT * math.sin(math.acos(L0 / BT)) / (math.pi * D)
    kn = 1 / (4 * math.pi * n * n)
    la, lb = L0 + R * theta, L0 - R * theta
    ka, kb = (3 * la**2 - BT**2) * kn, (3 * lb**2 - BT**2) * kn
    va, vb = la * (BT**2 - la**2) * kn, lb * (BT**2 - lb**2) * kn
    dva, dvb = (BT**2 - 3 * la**2) * kn * R * omega, -(BT**2 - 3 * lb**2) * kn * R * omega
    acc = (R * ((pb - P_ATM) * kb - (pa - P_ATM) * ka) - BV * omega) / J
    f = (R / J) * (
        -6 * lb * R * kn * omega * (pb - P_ATM)
        - 6 * la * R * kn * omega * (pa - P_ATM)
        - kb * G_ * pb * dvb / vb
        + ka * G_ * pa * dva / va
    ) - BV / J * acc
    pp = (R * G_ * RT / J) * (kb * psi(P_S, pb) / vb + ka * psi(pa, P_ATM) / va)
    pm = (R * G_ * RT / J) * (kb * psi(pb, P_ATM) / vb + ka * psi(P_S, pa) / va)
    return acc, f, pp, pm


STATE = (0.05, 0.3, 350e3, 420e3)
REF = np.array([0.04, 0.2, -0.1, 0.5])


def test_jerk_model_by_hand(ch):
    got = laws.jerk_model(*STATE, 0.0, ch)
    assert got == pytest.approx(by_hand(*STATE), rel=1e-9)


def test_hosmc_by_hand(ch):
    lam, g, phi = 17.6953, 384.302, 776.93
    y = np.array([*STATE, 0.0])
    state = np.array([0.002, 0, 0, 0, 0, 0, 0, 0])
    u = laws.hosmc(y, REF, state, np.array([lam, g, phi]), ch, 0.01)
    acc, f, pp, pm = by_hand(*STATE)
    e, e1, e2 = STATE[0] - REF[0], STATE[1] - REF[1], acc - REF[2]
    integral = 0.002 + e * 0.01
    s = e2 + 3 * lam * e1 + 3 * lam**2 * e + lam**3 * integral
    sw = math.copysign(1, s) if abs(s) > phi else s / phi
    v = REF[3] - f - 3 * lam * e2 - 3 * lam**2 * e1 - lam**3 * e - g * sw
    expected = (v / pp if v >= 0 else v / pm) / GAIN
    assert u == pytest.approx(expected, rel=1e-9)
    assert state[0] == pytest.approx(integral)
    # phi = 0: pure switching
    u0 = laws.hosmc(y, REF, np.zeros(8), np.array([lam, g, 0.0]), ch, 0.01)
    s0 = e2 + 3 * lam * e1 + 3 * lam**2 * e + lam**3 * e * 0.01
    v0 = REF[3] - f - 3 * lam * e2 - 3 * lam**2 * e1 - lam**3 * e - g * math.copysign(1, s0)
    assert u0 == pytest.approx((v0 / pp if v0 >= 0 else v0 / pm) / GAIN, rel=1e-9)


def test_smc2_and_tsmc_by_hand(ch):
    y = np.array([*STATE, 0.0])
    acc, f, pp, pm = by_hand(*STATE)
    e, e1, e2 = STATE[0] - REF[0], STATE[1] - REF[1], acc - REF[2]
    c1, c2, g, phi = 40.0, 500.0, 300.0, 50.0
    s = e2 + c1 * e1 + c2 * e
    v = REF[3] - f - c1 * e2 - c2 * e1 - g * (math.copysign(1, s) if abs(s) > phi else s / phi)
    got = laws.smc2(y, REF, np.zeros(8), np.array([c1, c2, g, phi]), ch, 0.01)
    assert got == pytest.approx((v / pp if v >= 0 else v / pm) / GAIN, rel=1e-9)
    a1, a2, b1, b2 = 1.5, 0.8, 900.0, 50.0
    sig = lambda x, a: abs(x) ** a * math.copysign(1, x)  # noqa: E731
    s = e2 + b2 * sig(e1, a2) + b1 * sig(e, 1 / a1)
    v = (
        REF[3]
        - f
        - b2 * a2 * abs(e1) ** (a2 - 1) * e2
        - b1 / a1 * abs(e) ** (1 / a1 - 1) * e1
        - g * (math.copysign(1, s) if abs(s) > phi else s / phi)
    )
    got = laws.tsmc(y, REF, np.zeros(8), np.array([a1, a2, b1, b2, phi, g]), ch, 0.01)
    assert got == pytest.approx((v / pp if v >= 0 else v / pm) / GAIN, rel=1e-9)


def test_pid_by_hand(ch):
    ch = np.concatenate([ch, [-1.0, 1.0, 0.0]])  # the loop appends the command range and the hold
    kp, ki, kd, tf, ts = 0.2, 1.5, 0.01, 0.02, 0.01
    st = np.zeros(8)
    g = np.array([kp, ki, kd, tf, 180 / math.pi])  # error in deg
    y = np.array([0.01, 0.0, 3e5, 3e5, 0.0])
    u1 = laws.pid(y, np.array([0.03, 0, 0, 0]), st, g, ch, ts)
    e1 = math.degrees(0.02)
    assert u1 == pytest.approx(kp * e1 + ki * e1 * ts, rel=1e-12)  # no derivative kick on the first sample
    u2 = laws.pid(y, np.array([0.035, 0, 0, 0]), st, g, ch, ts)
    e2 = math.degrees(0.025)
    d = (ts / (tf + ts)) * (e2 - e1) / ts
    assert u2 == pytest.approx(kp * e2 + ki * (e1 + e2) * ts + kd * d, rel=1e-12)
    # anti-windup: a saturating output stops the integral
    st = np.zeros(8)
    big = np.array([1.0, 0, 0, 0])
    for _ in range(5):
        laws.pid(y, big, st, np.array([5.0, ki, 0.0, tf, 1.0]), ch, ts)
    assert st[0] == 0.0


def test_sat():
    assert laws.sat(5.0, 2.0) == 1.0
    assert laws.sat(-1.0, 2.0) == -0.5
    assert laws.sat(-1.0, 0.0) == -1.0


def test_hosmc_keeps_the_reaching_law_in_continuous_time(ch):
    """Noise-free and continuous: the plant is the controller's model, the integral is exact,
    and dS/dt (finite difference along the closed-loop flow) equals -G sw(S)."""
    lam, g, phi = 17.6953, 384.302, 776.93
    from scipy.optimize import brentq

    t0, dt = 1.3, 1e-6

    def ref(t):
        return sine(np.array([t]), 0.22, 0.1)[:, 0]

    # a state near the reference: angle and velocity slightly off, p_b chosen so that the
    # acceleration is 0.5 rad/s^2 off the reference's
    r0 = ref(t0)
    th, om, pa = r0[0] + 0.001, r0[1] - 0.002, 150e3
    pb = brentq(lambda p: laws.jerk_model(th, om, pa, p, 0.0, ch)[0] - (r0[2] + 0.5), 2e5, 7e5)
    x = np.array([th, om, pa, pb])
    integral = 1e-5

    def surface(x, integral, t):
        acc = laws.jerk_model(x[0], x[1], x[2], x[3], 0.0, ch)[0]
        r = ref(t)
        return acc - r[2] + 3 * lam * (x[1] - r[1]) + 3 * lam**2 * (x[0] - r[0]) + lam**3 * integral

    # the law with a zero-length integral step, so state[0] = integral at t0
    u = laws.hosmc(
        np.array([*x, 0.0]), ref(t0), np.array([integral, 0, 0, 0, 0, 0, 0, 0.0]), np.array([lam, g, phi]), ch, 0.0
    )
    assert abs(u * GAIN) < 1  # no valve saturation: the equivalent control acts fully

    def flow(x):
        return np.array(arm_derivatives(x[0], x[1], x[2], x[3], u, 0.0, 0.0, ch))

    # RK4 over dt with the command held, the integral of e by the trapezoid rule
    k1 = flow(x)
    k2 = flow(x + dt / 2 * k1)
    k3 = flow(x + dt / 2 * k2)
    k4 = flow(x + dt * k3)
    x1 = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    i1 = integral + dt / 2 * ((x[0] - ref(t0)[0]) + (x1[0] - ref(t0 + dt)[0]))
    s0 = surface(x, integral, t0)
    ds = (surface(x1, i1, t0 + dt) - s0) / dt
    expected = -g * (math.copysign(1, s0) if abs(s0) > phi else s0 / phi)
    assert ds == pytest.approx(expected, rel=1e-3, abs=1e-3 * g)


@pytest.mark.parametrize("name", ["hosmc", "smc2", "pid", "tsmc"])
def test_the_compiled_law_block_gives_the_python_law_bit_for_bit(ch, name):
    """The closed loop runs a law for a block of candidates (:func:`make_law_block`): a
    lane-form law (hosmc, smc2, pid) in one vectorised loop, any other (tsmc) lane by lane.
    Called from a function compiled with the loop's fast-math flags, as in the loop kernel,
    the block must still give the Python law's commands and states bit for bit (IEEE
    arithmetic, flags not inherited), on the alive lanes; lane-form laws are detected."""
    from numba import njit

    from pamid.control.loop import LANES, is_lane_law, make_law_block
    from pamid.sim.replay import FASTMATH

    law = getattr(laws, name)
    assert is_lane_law(law) == (name != "tsmc")
    block = make_law_block(law, 5)
    rng = np.random.default_rng(11)
    w_all = LANES
    m = w_all - 5  # a last block with spare lanes
    ys = np.vstack(
        [
            rng.normal(0.0, 0.1, w_all),
            rng.normal(0.0, 0.5, w_all),
            rng.uniform(2e5, 5e5, w_all),
            rng.uniform(2e5, 5e5, w_all),
            rng.uniform(0.0, 3.0, w_all),
        ]
    )
    n_gains = {"hosmc": 3, "smc2": 4, "pid": 5, "tsmc": 6}[name]
    gs = rng.uniform(0.5, 2.0, (n_gains, w_all)) * {"hosmc": 30.0, "smc2": 20.0, "pid": 1.0, "tsmc": 1.0}[name]
    if name == "pid":
        gs[3] = 0.02  # tf (s)
    st = np.zeros((8, w_all))
    st[:, ::3] = rng.normal(0.0, 0.01, (8, len(range(0, w_all, 3))))
    st[3, ::2] = 1.0  # some pid lanes started
    alive = np.ones(w_all, dtype=bool)
    alive[[2, 9]] = False
    chl = np.concatenate([ch, [-1.0, 1.0, 0.0]])

    @njit(fastmath=set(FASTMATH), error_model="numpy")
    def run(ys, ref, st, gs, ch, ts, m, alive, raws):
        block(ys, ref, st, gs, ch, ts, m, alive, raws)

    raws = np.full(w_all, np.nan)
    st_c = st.copy()
    run(ys, REF, st_c, gs, chl, 0.01, m, alive, raws)
    for w in range(m):
        if not alive[w]:
            continue
        s_py = st[:, w].copy()
        u_py = law(ys[:, w].copy(), REF, s_py, gs[:, w].copy(), chl, 0.01)
        assert np.isfinite(u_py)
        assert raws[w] == u_py, (name, w)
        assert np.array_equal(st_c[:, w], s_py), (name, w)
