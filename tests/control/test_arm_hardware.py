"""The realistic plant's imperfections against independent references (analytic lag and
dead time, the friction by hand)."""

from __future__ import annotations

import math

import numpy as np

from pamid.control.plants.arm_hardware import Hardware, HardwarePlant, hardware_rhs
from pamid.control.plants.two_axis import TwoAxisPlant, two_axis_rhs
from pamid.models.arm import ARM_PARAMS, muscle_turns

THETA = ARM_PARAMS.to_si(ARM_PARAMS.defaults)


def _c(hw: Hardware, step=1e-3, active=False):
    return HardwarePlant(hardware=hw).pack(THETA[None, :], active=active, step=step)[0][:, 0]


def _rk4(x, u, c, h, n):
    dx = np.empty_like(x)

    def f(y):
        hardware_rhs(y, u, c, dx)
        return dx.copy()

    out = [x.copy()]
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.array(out)


def test_the_command_reaches_the_valve_after_the_response_time_through_the_spool_lag():
    hw = Hardware(valve_tau=2e-3, delay=8e-3)
    h = 1e-4
    c = _c(hw, step=h)
    x0 = np.array([0.0, 0.0, 300e3, 300e3, 0.0, 0.0, 101_300.0, 0.0, 0.0])
    u = np.array([0.5, 0.0, 0.0, -0.2])  # the new command 0.5, the previous one -0.2
    tr = _rk4(x0, u, c, h, 100)  # one 10 ms sample
    t = np.arange(101) * h
    before = t <= 8e-3
    want = np.where(
        before, -0.2 * (1 - np.exp(-t / 2e-3)), 0.5 + (-0.2 * (1 - math.exp(-4.0)) - 0.5) * np.exp(-(t - 8e-3) / 2e-3)
    )
    early = t < 8e-3 - h / 2  # before the RK4 step that ends at the switch
    assert np.max(np.abs(tr[early, 7] - want[early])) < 1e-6
    # the one step that ends at the switch sees the new command in its last stage: the switch
    # is resolved to a fraction of the step (0.7 h / (6 tau) here)
    assert np.max(np.abs(tr[~early, 7] - want[~early])) < 0.7 * h / (4 * 2e-3)
    assert abs(tr[-1, 8] - 0.01) < 1e-12  # the clock


def test_coulomb_friction_of_the_joint_and_the_braid_by_hand():
    hw = Hardware(arm_friction=0.01, braid_friction=0.05, friction_velocity=1e-3)
    c = _c(hw)
    pa, pb, th, w = 350e3, 250e3, math.radians(3.0), 0.2
    x = np.array([th, w, pa, pb, 0.0, 0.0, 101_300.0, 0.1, 1.0])  # clock past the delay: the valve sees u_cmd
    u = np.array([0.1, 0.0, 0.0, 0.1])
    dx = np.empty(9)
    hardware_rhs(x, u, c, dx)
    dx_nominal = np.empty(7)
    c_nom = TwoAxisPlant().pack(THETA[None, :], active=False)[0][:, 0]
    two_axis_rhs(x[:7], np.array([0.1, 0.0, 0.0]), c_nom, dx_nominal)
    L0, D, b = 0.252446, 0.035406, 0.38502
    n = muscle_turns(L0, D, b)
    kn = 1 / (4 * math.pi * n * n)

    def force(p, L):
        return max((p - 101_300.0) * (3 * L * L - b * b) * kn, 0.0)

    r = 0.1
    torque = (0.01 + 0.05 * r * (force(pa, L0 + r * th) + force(pb, L0 - r * th))) * math.tanh(w / 1e-3)
    j = THETA[0]  # theta2 = 0: J_S
    assert abs((dx_nominal[1] - dx[1]) - torque / j) < 1e-9 * abs(torque / j)
    assert np.allclose(dx[[0, 2, 3]], dx_nominal[[0, 2, 3]], rtol=1e-12)
