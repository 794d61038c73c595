"""The two-axis plant's Lagrangian coupling against an independent DOP853 solution.

The reference is written in momentum form, p1 = J(theta2) omega1 and p2 = J2 omega2, from
T = 1/2 J(theta2) omega1^2 + 1/2 J2 omega2^2: dp1/dt = tau1, dp2/dt = tau2 + dT/dtheta2,
with J' by a central difference of the public :meth:`ArmModel.inertia` (not the plant's
own slope). The torques tau1 and tau2 come from the uncoupled axes.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from scipy.integrate import solve_ivp

from pamid.control.plants.two_axis import TwoAxisPlant, raxis_derivatives, two_axis_rhs
from pamid.models.arm import ARM_PARAMS, ArmModel, arm_derivatives

THETA = ARM_PARAMS.to_si(ARM_PARAMS.defaults)
ARM = replace(ArmModel(), payload=0.91)
PLANT = TwoAxisPlant(arm=ARM)
C = PLANT.pack(THETA[None, :], active=True)[0][:, 0]
J2 = PLANT.raxis.inertia
U = np.array([0.15, 2.5e5, 0.0])  # valve command, p2 command (Pa gauge), no load torque
X0 = np.array([math.radians(-5.0), 0.4, 300e3, 320e3, math.radians(80.0), 0.6, 2.0e5])


def inertia(theta2):
    return float(ARM.inertia(np.array([theta2]), THETA[None, :])[0])


def momentum_rhs(t, z):
    th1, p1, pa, pb, th2, p2m, p2 = z
    j = inertia(th2)
    w1, w2 = p1 / j, p2m / J2
    h = 1e-6
    dj = (inertia(th2 + h) - inertia(th2 - h)) / (2 * h)
    # the uncoupled torques: tau1 = J * (omega1' of the arm alone), tau2 = J2 * (omega2' of the R axis alone)
    _, dw1, dpa, dpb = arm_derivatives(th1, w1, pa, pb, U[0], th2, U[2], C)
    _, dw2, dp2 = raxis_derivatives(th2, w2, p2, U[1], C)
    return [w1, j * dw1, dpa, dpb, w2, J2 * dw2 + 0.5 * dj * w1 * w1, dp2]


def rk4_plant(x0, t_end, h):
    x = x0.copy()
    dx = np.empty(7)

    def f(y):
        two_axis_rhs(y, U, C, dx)
        return dx.copy()

    for _ in range(int(round(t_end / h))):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_two_axis_plant_matches_the_lagrangian_dop853_solution_with_theta2_moving():
    t_end = 0.3
    z0 = X0.copy()
    z0[1] = inertia(X0[4]) * X0[1]
    z0[5] = J2 * X0[5]
    ref = solve_ivp(momentum_rhs, (0, t_end), z0, method="DOP853", rtol=1e-11, atol=1e-12)
    assert ref.success
    z = ref.y[:, -1]
    want = np.array([z[0], z[1] / inertia(z[4]), z[2], z[3], z[4], z[5] / J2, z[6]])
    got = rk4_plant(X0, t_end, 2.5e-4)
    assert abs(np.degrees(want[4] - X0[4])) > 2.0  # theta2 really moves
    scale = np.array([1e-3, 1e-3, 1.0, 1.0, 1e-3, 1e-3, 1.0])  # rad, rad/s, Pa
    assert np.all(np.abs(got - want) < 1e-6 * scale * 10), got - want
    # without the coupling the same plant is far off: the test discriminates
    j = inertia(X0[4])
    dj = (inertia(X0[4] + 1e-6) - inertia(X0[4] - 1e-6)) / 2e-6
    assert dj * X0[5] * X0[1] / j > 0.2  # rad/s^2: the term matters here
    ref_nc = solve_ivp(lambda t, z: _uncoupled(z), (0, t_end), X0, method="DOP853", rtol=1e-11, atol=1e-12)
    assert abs(ref_nc.y[1, -1] - want[1]) > 1e3 * abs(got[1] - want[1])


def _uncoupled(x):
    th1, w1, pa, pb, th2, w2, p2 = x
    _, dw1, dpa, dpb = arm_derivatives(th1, w1, pa, pb, U[0], th2, U[2], C)
    _, dw2, dp2 = raxis_derivatives(th2, w2, p2, U[1], C)
    return [w1, dw1, dpa, dpb, w2, dw2, dp2]


def test_the_coupling_vanishes_with_theta2_frozen():
    c_frozen = PLANT.pack(THETA[None, :], active=False)[0][:, 0]
    x = X0.copy()
    x[5] = 0.0
    dx = np.empty(7)
    two_axis_rhs(x, U, c_frozen, dx)
    _, dw1, _, _ = arm_derivatives(x[0], x[1], x[2], x[3], U[0], x[4], U[2], c_frozen)
    assert dx[1] == dw1 and dx[5] == 0.0 and dx[4] == 0.0
