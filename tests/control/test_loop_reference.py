"""The closed loop's plant integration against DOP853, with the theta1 command held fixed.

``run_loop`` samples the plant every ``ts``, calls the control law and the theta2 PID, and
integrates the two-axis plant with ``substeps`` RK4 steps per sample, the inputs held
(zero-order hold). Here the theta1 law ignores the measurement and returns a schedule
taken from its gains (+0.3 for the first second, then -0.2: inside (-1, 1), never
clipped), so that the theta1 command is known exactly without replaying a controller.

The theta2 axis is active and moving (a C3 ramp of its reference from 80 to 110 deg, the
paper's PID gains). Its pressure command is *not* read back from the loop (the loop does
not record it): the reference recomputes it each sample with its own re-statement of the
PID (``pid_update``'s documented algorithm: filtered derivative, rectangular integral
with clamping anti-windup, bumpless start) from its own theta2, so the comparison is of
two closed loops, and it also checks the loop's wiring of g2 and ref2 (error scale, bar
to Pa, the integral's start). The PID is Lipschitz in theta2 except at its anti-windup
decisions; the test checks that no decision lies close enough to its bound for the two
loops' tiny theta2 difference to flip it, and that the command saturates at both ends of
the regulator's range (the plant's clip).

The reference is scipy's DOP853 (rtol 1e-10) on a plain re-statement of the two-axis
model (docs/model.md sections 2-5 and pamid.control.plants.arm) whose constants come from the public
dataclasses and parameter table, not from the packed rows, so a packing or kernel error
cannot cancel out; a first test checks it against pamid's own column right-hand side.
Starting from p_a = 350, p_b = 250 kPa, both valve ports pass from choked to subsonic
flow (pressure ratio Cr): docs/model.md's psi jumps there (by 2e-4 relative at the Table 4
Cr), so the reference stops at each crossing (an event) and restarts, which keeps DOP853
at its tolerance (its error control assumes a smooth right-hand side). The fixed-step
RK4 of the loop cannot do that: a step across the jump makes an O(h) error, a floor of
about 1e-8 rad and 3e-3 Pa seen from 16 substeps on. The convergence check therefore
uses 2 and 4 substeps (5 and 2.5 ms), where the 4th-order error is 15x the floor or more.

The plant includes the Lagrangian coupling of the two axes (J' omega2 omega1 on theta1, the
centrifugal 1/2 J' omega1^2 on theta2), restated here from the inertia formula.
Measured (substeps: max |loop - DOP853| over the 201 samples):
2: theta1 4.9e-6 rad, p_a 0.54 Pa, p_b 0.55 Pa, theta2 1.2e-7 rad, p2 1.1 Pa;
4: theta1 3.1e-7 rad, p_a 0.053 Pa, p_b 0.034 Pa, theta2 5.4e-9 rad, p2 0.053 Pa;
10 (the 1 ms default): theta1 2.4e-8 rad, p_a 2.4e-3 Pa, p_b 1.3e-2 Pa, theta2 8.5e-10 rad,
p2 7.3e-3 Pa.
The tolerances are about 3-4x these at 2 and 4 substeps, 3-8x at 10, where the errors are
mostly the erratic O(h) jump error, which the coupling carries between the axes. Halving the
step from 5 ms divides the error by 16 for theta1 and p_b, 10 for p_a (its jump error is
already a part of it at 2.5 ms) and by 21-23 for theta2 and p2 (pre-asymptotic: the R axis
has a fast mode, B2/J2 = 125 /s, h lambda = 0.3 at 2.5 ms).
The DOP853 reference itself moves by under 3e-9 rad and 2e-3 Pa from rtol 1e-10 to 1e-12.

The law is defined at module level: ``kernel_for`` compiles one kernel per law object
and numba caches it on disk, keyed by loop.py and the sources of pamid's model and law
modules, with this law pickled *by reference* (module and name). An edit of this law's
body is therefore not seen by the cache (a stale kernel is loaded); everything it does is
taken from its gains so that it need not change, and test_loop_matches_dop853 checks the
recorded command against the schedule, which would catch a stale kernel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba.extending import register_jitable
from scipy.integrate import solve_ivp

from pamid.control.loop import run_loop
from pamid.control.plants.arm import TwoAxisInputs
from pamid.control.plants.two_axis import RAxis, TwoAxisPlant, two_axis_rhs
from pamid.control.references import step
from pamid.models.arm import ARM_PARAMS, ArmModel

TS = 0.01  # s
N_SAMPLES = 201  # 2 s
N_FIRST = 100  # samples of the first command
U_FIRST, U_AFTER = 0.3, -0.2
P_A0, P_B0 = 350e3, 250e3  # Pa absolute
TH2_FROM, TH2_TO = math.radians(80.0), math.radians(110.0)
G2_PID = (3.0, 0.12, 0.04, 0.01, 180.0 / math.pi)  # the paper's theta2 PID (bar per deg), tf 10 ms
RTOL = 1e-10
ATOL = (1e-12, 1e-10, 1e-4, 1e-4, 1e-12, 1e-10, 1e-4)  # rad, rad/s, Pa, Pa, rad, rad/s, Pa

#: trace rows of the loop (theta1, theta2, u_cmd, p_a, p_b, p2, x, y) and state rows compared
ROWS = {"theta1": (0, 0), "p_a": (3, 2), "p_b": (4, 3), "theta2": (1, 4), "p2": (5, 6)}

#: tolerances per substeps (SI), 3-9x the measured errors of the module docstring
TOL = {
    2: {"theta1": 2e-5, "p_a": 2.0, "p_b": 2.0, "theta2": 5e-7, "p2": 4.0},
    4: {"theta1": 1.2e-6, "p_a": 0.15, "p_b": 0.15, "theta2": 2.5e-8, "p2": 0.2},
    10: {"theta1": 1e-7, "p_a": 0.02, "p_b": 0.04, "theta2": 3e-9, "p2": 0.02},
}


@register_jitable
def held_command(y, ref, state, gains, ch, ts):
    """Ignores the measurement: ``gains[0]`` for the first ``gains[2]`` samples, then
    ``gains[1]`` (state[0] counts the samples)."""
    state[0] = state[0] + 1.0
    if state[0] <= gains[2]:
        return gains[0]
    return gains[1]


class RestatedPlant:
    """The two-axis plant in plain Python floats, from the public constants (SI)."""

    def __init__(self, arm: ArmModel, ra: RAxis, theta_si: np.ndarray):
        p = dict(zip(ARM_PARAMS.names, theta_si, strict=True))
        self.arm, self.ra, self.p = arm, ra, p
        self.gamma, self.rt = arm.gamma, arm.gas_constant * arm.temperature
        g = self.gamma
        self.c_choked = math.sqrt(g / self.rt * (2.0 / (g + 1.0)) ** ((g + 1.0) / (g - 1.0)))
        self.c_sub = math.sqrt(2.0 * g / (self.rt * (g - 1.0)))
        self.kn = self._kn(p["L0"], p["D"], p["b"])
        self.kn2 = self._kn(ra.L0, ra.D, ra.b)

    @staticmethod
    def _kn(l0, d, b):
        turns = b * math.sqrt(1.0 - (l0 / b) ** 2) / (math.pi * d)
        return 1.0 / (4.0 * math.pi * turns * turns)

    def psi(self, p_up, p_down):
        """docs/model.md section 5, as written (the branches differ at Cr)."""
        a, p = self.arm, self.p
        r = p_down / p_up
        if r <= p["Cr"]:
            return p["Cf"] * a.valve_area * p_up * self.c_choked
        g = self.gamma
        return p["Cf"] * a.valve_area * p_up * self.c_sub * math.sqrt(1.0 - r ** ((g - 1.0) / g)) * r ** (1.0 / g)

    def port(self, opening, p):
        """(upstream, downstream, sign) of a chamber at ``p`` with ``opening``."""
        up, down = (self.arm.p_supply, p) if opening > 0 else (p, self.arm.p_atm)
        return (down, up, -1.0) if down > up else (up, down, 1.0)

    def mdot(self, opening, p):
        up, down, sign = self.port(opening, p)
        return sign * opening * self.psi(up, down)

    def opening(self, u_cmd):
        return min(max(self.p["Gain"] * u_cmd, -1.0), 1.0)

    def rhs(self, x, u):
        th, om, pa, pb, th2, om2, p2 = x
        u_cmd, p2_cmd, tau = u
        a, p, ra, kn = self.arm, self.p, self.ra, self.kn
        patm, r, b2 = a.p_atm, a.pulley_radius, p["b"] ** 2
        rho2 = a.link2**2 + a.link3**2 - 2.0 * a.link2 * a.link3 * math.cos(th2)
        rmin2, rmax2 = (a.link2 - a.link3) ** 2, (a.link2 + a.link3) ** 2
        inertia = p["J_S"] + (p["J_L"] - p["J_S"]) * (rho2 - rmin2) / (rmax2 - rmin2) + a.payload * rho2
        la, lb = p["L0"] + r * th, p["L0"] - r * th
        fa = max((pa - patm) * (3.0 * la * la - b2) * kn, 0.0)
        fb = max((pb - patm) * (3.0 * lb * lb - b2) * kn, 0.0)
        va, vb = la * (b2 - la * la) * kn, lb * (b2 - lb * lb) * kn
        dva, dvb = (b2 - 3.0 * la * la) * kn * r * om, -(b2 - 3.0 * lb * lb) * kn * r * om
        o = self.opening(u_cmd)
        g = self.gamma
        dpa = g * self.rt * self.mdot(-o, pa) / va - g * pa * dva / va
        dpb = g * self.rt * self.mdot(o, pb) / vb - g * pb * dvb / vb
        # the R axis: regulator lag to the clipped command, one muscle on a lever, spring
        target = patm + min(max(p2_cmd, 0.0), ra.p_max_gauge)
        length = ra.L0 - ra.lever * th2
        force = max((p2 - patm) * (3.0 * length * length - ra.b**2) * self.kn2, 0.0)
        # the Lagrangian coupling of T = 1/2 J(theta2) om^2 + 1/2 J2 om2^2: d/dt(J om) = tau1 and
        # J2 om2' = tau2 + 1/2 J'(theta2) om^2, with J' the derivative of the inertia above
        dj = ((p["J_L"] - p["J_S"]) / (rmax2 - rmin2) + a.payload) * 2.0 * a.link2 * a.link3 * math.sin(th2)
        dom2 = (ra.lever * force - ra.stiffness * th2 - ra.preload - ra.damping * om2 + 0.5 * dj * om * om) / ra.inertia
        return np.array(
            [
                om,
                (r * (fb - fa) - p["B"] * om - tau - dj * om2 * om) / inertia,
                dpa,
                dpb,
                om2,
                dom2,
                (target - p2) / ra.tau,
            ]
        )

    def choke_events(self, u_cmd):
        """Event functions (terminal) where a flowing port's pressure ratio crosses Cr."""
        out = []
        o = self.opening(u_cmd)
        for row, opening in ((2, -o), (3, o)):
            if opening == 0.0:
                continue

            def event(_t, x, row=row, opening=opening):
                up, down, _ = self.port(opening, x[row])
                return down / up - self.p["Cr"]

            event.terminal = True
            event.port = "ab"[row - 2]
            out.append(event)
        return out


def pid2(error, s, ts, hi):
    """pid_update's algorithm (bar), state s = (I, D, e_prev, started); also returns the
    distance of the anti-windup's trial output from the nearer bound of [0, hi]."""
    kp, ki, kd, tf, _ = G2_PID
    de = (error - s[2]) / ts if s[3] > 0 else 0.0
    s[1] += ts / (tf + ts) * (de - s[1])
    s[2] = error
    s[3] = 1.0
    trial = s[0] + error * ts
    u_try = kp * error + ki * trial + kd * s[1]
    if 0.0 <= u_try <= hi:
        s[0] = trial
    return kp * error + ki * s[0] + kd * s[1], min(abs(u_try), abs(u_try - hi))


def scenario(substeps):
    """The plant, its constants, TwoAxisInputs and the theta1 schedule's gains."""
    theta = ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :]
    plant = TwoAxisPlant()
    c_plant, ok = plant.pack(theta, active=True)
    c_ctrl, _ = ArmModel().pack(theta)
    assert ok[0]
    t = np.arange(N_SAMPLES) * TS
    ref2 = step(t, [0.3], [TH2_TO], initial=TH2_FROM, rise=0.8).T
    p2_0 = plant.raxis.pressure_for(TH2_FROM, plant.arm.p_atm)  # at rest on its holding pressure
    x0 = np.array([0.0, 0.0, P_A0, P_B0, TH2_FROM, 0.0, p2_0])
    g2 = np.array([*G2_PID, (p2_0 - plant.arm.p_atm) / 1e5])
    inp = TwoAxisInputs(
        ref1=np.zeros((N_SAMPLES, 4)),
        ref2=np.ascontiguousarray(ref2),
        x0=x0,
        c_plant=c_plant[:, 0],
        c_ctrl=c_ctrl[:, 0],
        g2=g2,
        ts=TS,
        substeps=substeps,
    )
    gains = np.array([[U_FIRST], [U_AFTER], [N_FIRST]])
    return plant, theta[0], c_plant, inp, gains


def schedule():
    return np.where(np.arange(N_SAMPLES) < N_FIRST, U_FIRST, U_AFTER)


def dop853_closed_loop():
    """DOP853 closed loop: states (T, 7) at the samples, p2 commands (T,) (Pa gauge), choke
    crossings [(sample, port)] and the PID's smallest anti-windup margin (bar)."""
    plant, theta, _, inp, _ = scenario(1)
    model = RestatedPlant(plant.arm, plant.raxis, theta)
    hi = plant.raxis.p_max_gauge / 1e5
    s2 = np.array([inp.g2[5] / inp.g2[1], 0.0, 0.0, 0.0])  # bumpless start
    x = inp.x0.copy()
    states = np.empty((N_SAMPLES, 7))
    p2_cmd = np.empty(N_SAMPLES)
    margin = math.inf
    crossings = []
    for k, u_cmd in enumerate(schedule()):
        states[k] = x
        bar, m = pid2((inp.ref2[k, 0] - x[4]) * G2_PID[4], s2, TS, hi)
        p2_cmd[k], margin = bar * 1e5, min(margin, m)
        if k + 1 == N_SAMPLES:
            break
        u = (u_cmd, p2_cmd[k], 0.0)
        events = model.choke_events(u_cmd)
        t0 = 0.0
        while True:
            sol = solve_ivp(
                lambda _t, xx, u=u: model.rhs(xx, u),
                (t0, TS),
                x,
                method="DOP853",
                rtol=RTOL,
                atol=ATOL,
                events=events or None,
            )
            assert sol.success, sol.message
            x = sol.y[:, -1]
            if sol.status != 1:
                break
            hit = [i for i, te in enumerate(sol.t_events) if te.size]
            t0 = float(sol.t_events[hit[0]][0])
            crossings += [(k, events[i].port) for i in hit]
            events = [e for i, e in enumerate(events) if i not in hit]  # crossed: not again this interval
    return states, p2_cmd, crossings, margin


def loop_run(substeps):
    """The loop's traces (T, 8) at ``substeps``."""
    *_, inp, gains = scenario(substeps)
    r = run_loop(held_command, gains, inp, record=True)
    assert r.status[0] == 0
    return r.traces[:, :, 0]


@pytest.fixture(scope="module")
def reference():
    return dop853_closed_loop()


@pytest.fixture(scope="module")
def loop_traces():
    return {sub: loop_run(sub) for sub in TOL}


def errors(traces, states):
    return {name: float(np.max(np.abs(traces[:, i] - states[:, j]))) for name, (i, j) in ROWS.items()}


def test_restated_rhs_equals_pamids():
    """The plain re-statement is the model pamid integrates: both valve directions, choked and
    subsonic ports, a reversed flow, the R axis's command clipped at either end."""
    plant, theta, c_plant, _, _ = scenario(1)
    model = RestatedPlant(plant.arm, plant.raxis, theta)
    cases = [
        ((0.0, 0.0, P_A0, P_B0, TH2_FROM, 0.0, 2.0e5), (U_FIRST, 3e5, 0.0)),  # both choked
        ((0.05, 0.4, 180e3, 450e3, 1.9, -0.7, 6e5), (U_FIRST, -1e5, 0.1)),  # both subsonic, p2 cmd below 0
        ((-0.1, -0.3, 600e3, 150e3, 0.4, 1.2, 1.1e6), (-0.7, 4e6, -0.05)),  # a charges, b vents; p2 cmd above 10 bar
        ((0.02, 0.0, 95e3, 300e3, 2.5, 0.0, 3e5), (0.5, 2e5, 0.0)),  # a below atmosphere: its venting port reverses
        ((0.0, 0.1, 300e3, 300e3, 1.0, 0.0, 3e5), (0.0, 2e5, 0.0)),  # valve closed
    ]
    dx = np.empty((7, 1))
    for x, u in cases:
        two_axis_rhs(np.array(x).reshape(7, 1), np.array(u), c_plant, dx)
        mine = model.rhs(x, u)
        np.testing.assert_allclose(dx[:, 0], mine, rtol=1e-12, atol=1e-9, err_msg=str((x, u)))  # SI


@pytest.mark.slow
def test_the_scenario_exercises_what_it_claims(reference):
    states, p2_cmd, crossings, margin = reference
    assert {port for _, port in crossings} == {"a", "b"}  # both ports go subsonic (each while it charges)
    assert math.degrees(np.ptp(states[:, 4])) > 25.0  # theta2 moves
    assert states[:, 0].min() < -math.radians(3.0) and states[:, 0].max() > math.radians(3.0)  # theta1: -6 to 9 deg
    assert p2_cmd.max() > TwoAxisPlant().raxis.p_max_gauge and p2_cmd.min() < 0.0  # the regulator clips
    # bar (0.05 measured): the loops' theta2 differ by < 2e-7 rad, < 1e-4 bar through the PID,
    # so no anti-windup decision can come out differently in the two
    assert margin > 1e-3
    assert np.all(np.abs(schedule()) < 1.0)


@pytest.mark.slow
@pytest.mark.parametrize("substeps", sorted(TOL))
def test_loop_matches_dop853(reference, loop_traces, substeps):
    states = reference[0]
    tr = loop_traces[substeps]
    assert np.array_equal(tr[:, 2], schedule())  # the law's command, unclipped (and not a stale kernel)
    err = errors(tr, states)
    over = {k: v for k, v in err.items() if v > TOL[substeps][k]}
    assert not over, f"substeps {substeps}: errors {err} over {TOL[substeps]}"


@pytest.mark.slow
def test_error_falls_as_h4(reference, loop_traces):
    """RK4 is 4th order: from 5 to 2.5 ms the error falls about 16x (8x would be 3rd order,
    32x 5th); theta2 and p2 measure 21-23x, not yet asymptotic, p_a 10x with its choke jump's
    O(h) error already a part (module docstring)."""
    coarse = errors(loop_traces[2], reference[0])
    fine = errors(loop_traces[4], reference[0])
    ratios = {k: coarse[k] / fine[k] for k in coarse}
    assert all(9.0 < r < 26.0 for r in ratios.values()), ratios
    assert 14.0 < ratios["theta1"] < 18.0, ratios  # the tracked state: clean 4th order
