"""The two-axis arm with the hardware imperfections the paper names (its section 3.1.2):
friction of the arm and of the muscles' braid, the valve's dynamics and the controller's
response time. The sensors' imperfections (encoder resolution, pressure noise, velocity by
difference of the encoder angle) are the closed loop's ``sensors`` (docs/controllers.md).

On top of :class:`~pamid.control.plants.arm.TwoAxisPlant` (its Lagrangian coupling included):

- **controller response time** d: the command computed at sample k reaches the valve d
  after the sample instant; until then the previous command acts (a dead time inside the
  sample, d < Ts). A clock state, reset to 0 by the loop at each sample, switches the two.
  The switch falls on the RK4 grid (d is rounded to the nearest step);
- **valve dynamics**: the MPYE spool follows the command through a first-order lag of time
  constant tau_v, v' = (u_in - v) / tau_v, and the arm's valve opening is Gain * v;
- **friction**: a Coulomb torque on theta1, T_f = (T_arm + mu_b r (F_a + F_b)) tanh(omega1 /
  omega_s): T_arm for the joint's bearings, mu_b the braid friction as a fraction of each
  muscle's Chou-Hannaford force F (the McKibben hysteresis is strand-on-strand friction of
  the braid, proportional to the force it carries), smoothed over omega_s.

States ``(theta1, omega1, p_a, p_b, theta2, omega2, p2, v, clock)``; inputs ``(u_cmd, p2_cmd,
tau_load, u_prev)``. SI inside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from pamid.control.plants.two_axis import (
    ACTIVE,
    J2,
    TWO_AXIS_CONSTANTS,
    TwoAxisPlant,
    arm_inertia_slope,
    raxis_derivatives,
    two_axis_check,
)
from pamid.models.arm import BSQ, KN, L0, PATM, R, arm_dynamics, arm_inertia, muscle_force
from pamid.models.base import column_forms, extend_layout, kernel
from pamid.models.ops import col, inlined, where

if TYPE_CHECKING:
    pass

__all__ = ["Hardware", "HardwarePlant", "hardware_rhs"]

#: rows of the hardware plant's constants: the two-axis plant's, then the imperfections'
HARDWARE_CONSTANTS = extend_layout(TWO_AXIS_CONSTANTS, "HardwareRows", ("TAU_V", "DELAY", "T_ARM", "MU_B", "W_S"))
TAU_V, DELAY, T_ARM, MU_B, W_S = HARDWARE_CONSTANTS[len(TWO_AXIS_CONSTANTS) :]
N_CONSTS = len(HARDWARE_CONSTANTS)


@dataclass(frozen=True)
class Hardware:
    """The imperfections' constants (SI); the defaults and their sources are in
    docs/controllers.md ("The realistic plant").

    Parameters
    ----------
    valve_tau : float
        Valve spool lag tau_v (s), default 1.6 ms (a 100 Hz corner).
    delay : float
        Controller response time d (s), default 8 ms (the paper's section 3.1).
    arm_friction : float
        Coulomb torque of the theta1 bearings T_arm (N m), default 0.002.
    braid_friction : float
        Braid friction mu_b as a fraction of each muscle's force (-), default 0.03.
    friction_velocity : float
        Smoothing velocity omega_s of the Coulomb friction (rad/s), default 0.5 deg/s.
    """

    valve_tau: float = 1.6e-3
    delay: float = 8e-3
    arm_friction: float = 0.002
    braid_friction: float = 0.03
    friction_velocity: float = math.radians(0.5)


@inlined
def friction_torque(theta, omega, pa, pb, c, w=None):
    """Coulomb friction on theta1 (N m, opposing omega): (T_arm + mu_b r (F_a + F_b)) tanh(omega / omega_s)."""
    r = col(c, R, w)
    b2 = col(c, BSQ, w)
    kn = col(c, KN, w)
    patm = col(c, PATM, w)
    fa = muscle_force(pa, col(c, L0, w) + r * theta, b2, kn, patm)
    fb = muscle_force(pb, col(c, L0, w) - r * theta, b2, kn, patm)
    return (col(c, T_ARM, w) + col(c, MU_B, w) * r * (fa + fb)) * np.tanh(omega / col(c, W_S, w))


@kernel
def hardware_derivative(x, u, c, dx, w):
    """Lane ``w`` of the hardware plant's derivative (SI; the module docstring)."""
    u_in = where(x[8, w] < col(c, DELAY, w), u[3, w], u[0, w])
    inv_j = 1.0 / arm_inertia(x[4, w], c, w)
    d0, d1, d2, d3 = arm_dynamics(x[0, w], x[1, w], x[2, w], x[3, w], x[7, w], inv_j, u[2, w], c, w)
    e0, e1, e2 = raxis_derivatives(x[4, w], x[5, w], x[6, w], u[1, w], c, w)
    dj = arm_inertia_slope(x[4, w], c, w)
    omega1 = x[1, w]
    tf = friction_torque(x[0, w], omega1, x[2, w], x[3, w], c, w)
    dx[0, w] = d0
    dx[1, w] = d1 - (dj * x[5, w] * omega1 + tf) * inv_j
    dx[2, w] = d2
    dx[3, w] = d3
    dx[4, w] = e0
    dx[5, w] = e1 + 0.5 * dj * omega1 * omega1 / col(c, J2, w) * col(c, ACTIVE, w)
    dx[6, w] = e2
    dx[7, w] = (u_in - x[7, w]) / col(c, TAU_V, w)
    dx[8, w] = 1.0


@dataclass(frozen=True)
class HardwarePlant(TwoAxisPlant):
    """The two-axis arm with the hardware imperfections (the module docstring)."""

    hardware: Hardware = Hardware()

    name = "pam-arm-two-axis-hardware"
    states = TwoAxisPlant.states + ("valve", "clock")
    inputs = TwoAxisPlant.inputs + ("u_prev",)
    derivative = staticmethod(hardware_derivative)
    check = staticmethod(two_axis_check)

    def pack(self, theta_si: np.ndarray, active: bool = True, step: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        """The two-axis constants plus the imperfections', ``(N_CONSTS, N)``; ``step`` (s) is
        the RK4 step, onto whose grid the response time is rounded."""
        c2, valid = TwoAxisPlant.pack(self, theta_si, active)
        hw = self.hardware
        c = np.empty((N_CONSTS, c2.shape[1]))
        c[: len(TWO_AXIS_CONSTANTS)] = c2
        c[TAU_V] = hw.valve_tau
        # the switch at the step nearest d, a quarter step early so that rounding of the clock
        # never moves it by a step
        c[DELAY] = max(round(hw.delay / step), 0) * step - 0.25 * step if hw.delay > 0 else -1.0
        c[T_ARM], c[MU_B], c[W_S] = hw.arm_friction, hw.braid_friction, hw.friction_velocity
        return np.ascontiguousarray(c), valid

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """The two-axis state with the valve at neutral and the clock at 0, ``(9, N)``."""
        x7 = TwoAxisPlant.initial_state(self, y0, dy0, c)
        return np.concatenate([x7, np.zeros((2, x7.shape[1]))])


#: column form of the derivative (numpy; tests)
hardware_rhs = column_forms(HardwarePlant)[0]
