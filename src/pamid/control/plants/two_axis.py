"""The theta2 (R) axis and the two-axis plant (an **assumed** model; the paper gives none).

The paper drives theta2 with one muscle through a proportional pressure regulator (Festo
VPPM, 0-10 bar). pamid models it as: commanded gauge pressure, clipped to [0, 10 bar] ->
first-order lag (tau) -> one McKibben muscle (the Chou-Hannaford law of docs/model.md, the
arm's muscle geometry by default) on a lever of radius r2, shortening as theta2 grows
(L = L0 - r2 theta2), against a return spring (stiffness k2, preload tau0), with inertia J2
and viscous damping B2::

    dp2/dt     = (clip(p_cmd) - p2) / tau
    J2 theta2'' = r2 F(p2, L) - k2 theta2 - tau0 - B2 omega2

The defaults make the paper's theta2 PID gains (P 3, I 0.12, D 0.04, read as bar per deg
of error) give a stable, well-damped response: on 30-40 deg steps between 60 and 120 deg,
at most 5 % overshoot, 90 % rise in 0.65-0.9 s upwards and about 3.5 s downwards (venting,
with the small integral gain unwinding), no oscillation (tests/control/test_raxis.py).
All values are configuration.

The two-axis plant stacks the arm (docs/model.md) and this axis: states
``(theta1, omega1, p_a, p_b, theta2, omega2, p2)``, inputs ``(u_cmd, p2_cmd, tau_load)``;
the arm's inertia follows the *state* theta2 (docs/model.md section 2), and the two axes are
one Lagrangian system (T = 1/2 J(theta2) omega1^2 + 1/2 J2 omega2^2): theta1 feels
-J'(theta2) omega2 omega1, theta2 the centrifugal 1/2 J'(theta2) omega1^2
(:func:`two_axis_derivative`). With ``active = 0`` in the constants the R axis is frozen at
its initial state (single-axis runs), and both coupling terms are zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from pamid.models.arm import (
    ARM_CONSTANTS,
    ARM_PARAMS,
    CR_IRREGULAR,
    J_L,
    J_S,
    L2,
    L3,
    N_CONSTS as ARM_K,
    PATM,
    PAYLOAD,
    RSPAN2,
    ArmModel,
    arm_dynamics,
    arm_inertia,
    arm_state_ok,
    muscle_turns,
)
from pamid.models.base import Model, ParamSpec, column_forms, extend_layout, kernel
from pamid.models.ops import clip, col, inlined, maximum
from pamid.models.vmath import vcos

if TYPE_CHECKING:
    pass

__all__ = [
    "RAxis",
    "TwoAxisPlant",
    "arm_inertia_slope",
]

#: rows of the two-axis plant's packed constants: the arm's, then the R axis's
TWO_AXIS_CONSTANTS = extend_layout(
    ARM_CONSTANTS, "TwoAxisRows", ("TAU2", "R2", "L02", "B2SQ", "KN2", "K2", "PRE2", "J2", "BV2", "PMAX2", "ACTIVE")
)
TAU2, R2, L02, B2SQ, KN2, K2, PRE2, J2, BV2, PMAX2, ACTIVE = TWO_AXIS_CONSTANTS[ARM_K:]
N_CONSTS = len(TWO_AXIS_CONSTANTS)


@dataclass(frozen=True)
class RAxis:
    """Constants of the theta2 axis (SI; all **assumed**, see the module docstring).

    Parameters
    ----------
    tau : float
        Pressure regulator lag (s), default 0.1.
    p_max_gauge : float
        Regulator range, gauge (Pa), default 10 bar.
    lever : float
        Lever radius r2 (m) turning muscle contraction into theta2, default 7.6 mm
        (180 deg uses 80 % of the muscle's contraction).
    L0, D, b : float
        Muscle geometry (m), default the arm muscles' Table 4 values.
    stiffness : float
        Return spring k2 (N m/rad), default 0.2.
    preload : float
        Return spring torque at theta2 = 0 (N m), default 0.05.
    inertia : float
        J2 (kg m^2), default 0.02.
    damping : float
        B2 (N m s/rad), default 2.5 (more damping slows theta2's spring-driven return: at 3.0 the
        100 mm circle's contour error grows from about 2 to 13 mm).
    """

    tau: float = 0.1
    p_max_gauge: float = 1.0e6
    lever: float = 0.0076
    L0: float = 0.252446
    D: float = 0.035406
    b: float = 0.38502
    stiffness: float = 0.2
    preload: float = 0.05
    inertia: float = 0.02
    damping: float = 2.5

    def pressure_for(self, theta2: float, p_atm: float = 101_300.0) -> float:
        """Absolute muscle pressure (Pa) that holds ``theta2`` (rad) at rest."""
        n = float(muscle_turns(self.L0, self.D, self.b))
        kn = 1.0 / (4 * math.pi * n * n)
        length = self.L0 - self.lever * theta2
        coef = (3 * length * length - self.b**2) * kn
        if coef <= 0:
            raise ValueError(f"theta2 = {math.degrees(theta2):.1f} deg is beyond the muscle's contraction")
        return p_atm + (self.stiffness * theta2 + self.preload) / (self.lever * coef)


@inlined
def raxis_derivatives(theta2, omega2, p2, p_cmd, c, w=None):
    """``(dtheta2, domega2, dp2)`` of the R axis; ``p_cmd`` gauge (Pa), ``p2`` absolute (Pa).

    ``c`` a column of packed constants, or with lane ``w`` a block (see
    :func:`~pamid.models.ops.col`).
    """
    patm = col(c, PATM, w)
    active = col(c, ACTIVE, w)
    r2 = col(c, R2, w)
    target = patm + clip(p_cmd, 0.0, col(c, PMAX2, w))
    length = col(c, L02, w) - r2 * theta2
    force = maximum((p2 - patm) * (3.0 * length * length - col(c, B2SQ, w)) * col(c, KN2, w), 0.0)
    domega = (r2 * force - col(c, K2, w) * theta2 - col(c, PRE2, w) - col(c, BV2, w) * omega2) / col(c, J2, w)
    return omega2 * active, domega * active, (target - p2) / col(c, TAU2, w) * active


@inlined
def arm_inertia_slope(theta2, c, w=None):
    """dJ/dtheta2 (kg m^2/rad) of :func:`~pamid.models.arm.arm_inertia`, payload included:
    ((J_L - J_S) / (rho_max^2 - rho_min^2) + m) * 2 L2 L3 sin(theta2)."""
    l2 = col(c, L2, w)
    l3 = col(c, L3, w)
    js = col(c, J_S, w)
    sin2 = vcos(theta2 - 0.5 * math.pi)
    return ((col(c, J_L, w) - js) / col(c, RSPAN2, w) + col(c, PAYLOAD, w)) * (2.0 * l2 * l3 * sin2)


@kernel
def two_axis_derivative(x, u, c, dx, w):
    """Lane ``w`` of the two-axis plant's derivative (SI): the arm (docs/model.md) with its inertia
    at the *state* theta2 = ``x[4]``, and the R axis; inputs (u_cmd, p2_cmd [Pa gauge],
    tau_load [N m]).

    The two axes are one Lagrangian system, T = 1/2 J(theta2) omega1^2 + 1/2 J2 omega2^2:
    d/dt(J omega1) = tau1 gives ``J omega1' = tau1 - J'(theta2) omega2 omega1``, and theta2
    feels the centrifugal reaction, ``J2 omega2' = tau2 + 1/2 J'(theta2) omega1^2``. With the
    R axis frozen (``active = 0``, omega2 = 0) both terms are exactly zero.
    """
    inv_j = 1.0 / arm_inertia(x[4, w], c, w)
    d0, d1, d2, d3 = arm_dynamics(x[0, w], x[1, w], x[2, w], x[3, w], u[0, w], inv_j, u[2, w], c, w)
    e0, e1, e2 = raxis_derivatives(x[4, w], x[5, w], x[6, w], u[1, w], c, w)
    dj = arm_inertia_slope(x[4, w], c, w)
    omega1 = x[1, w]
    dx[0, w] = d0
    dx[1, w] = d1 - dj * x[5, w] * omega1 * inv_j
    dx[2, w] = d2
    dx[3, w] = d3
    dx[4, w] = e0
    dx[5, w] = e1 + 0.5 * dj * omega1 * omega1 / col(c, J2, w) * col(c, ACTIVE, w)
    dx[6, w] = e2


@kernel
def two_axis_output(x, c, y, w):
    """Outputs ``(theta1, p_a, p_b, theta2, p2)``."""
    y[0, w] = x[0, w]
    y[1, w] = x[2, w]
    y[2, w] = x[3, w]
    y[3, w] = x[4, w]
    y[4, w] = x[6, w]


@kernel
def two_axis_check(x, c, w):
    """The arm's check plus a finite, positive R-axis state."""
    return (
        arm_state_ok(x[0, w], x[1, w], x[2, w], x[3, w], c, w)
        & np.isfinite(x[4, w])
        & np.isfinite(x[5, w])
        & (x[6, w] > 0.0)
    )


@dataclass(frozen=True)
class TwoAxisPlant(Model):
    """The arm (identified parameters, docs/model.md) with the assumed R axis."""

    arm: ArmModel = ArmModel()
    raxis: RAxis = RAxis()

    name = "pam-arm-two-axis"
    states: ClassVar[tuple[str, ...]] = ("theta1", "omega1", "p_a", "p_b", "theta2", "omega2", "p2")
    inputs: ClassVar[tuple[str, ...]] = ("u_cmd", "p2_cmd", "tau_load")
    outputs = ("theta1", "p_a", "p_b", "theta2", "p2")
    #: 0.01 deg and 0.5 kPa (SI), as the arm's
    step_tolerance = {
        "theta1": math.radians(0.01),
        "p_a": 500.0,
        "p_b": 500.0,
        "theta2": math.radians(0.01),
        "p2": 500.0,
    }
    irregular = {"Cr": CR_IRREGULAR}
    derivative = staticmethod(two_axis_derivative)
    output = staticmethod(two_axis_output)
    check = staticmethod(two_axis_check)

    @property
    def params(self) -> ParamSpec:
        """The arm's Table 4 parameters (the R axis is configuration, not identified)."""
        return ARM_PARAMS

    def pack(self, theta_si: np.ndarray, active: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Arm constants plus the R axis's, ``(N_CONSTS, N)``; ``active=False`` freezes theta2."""
        c_arm, valid = self.arm.pack(theta_si)
        n = c_arm.shape[1]
        ra = self.raxis
        turns = float(muscle_turns(ra.L0, ra.D, ra.b))
        c = np.empty((N_CONSTS, n))
        c[:ARM_K] = c_arm
        c[TAU2], c[R2], c[L02], c[B2SQ] = ra.tau, ra.lever, ra.L0, ra.b**2
        c[KN2] = 1.0 / (4.0 * math.pi * turns * turns)
        c[K2], c[PRE2], c[J2], c[BV2] = ra.stiffness, ra.preload, ra.inertia, ra.damping
        c[PMAX2] = ra.p_max_gauge
        c[ACTIVE] = 1.0 if active else 0.0
        return np.ascontiguousarray(c), valid

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """``(7, N)`` from theta1, p_a, p_b, theta2 (and p2, default: the holding pressure)."""
        n = c.shape[1]
        x0 = np.empty((7, n))
        x0[0] = y0["theta1"]
        x0[1] = dy0.get("theta1", 0.0)
        x0[2] = y0["p_a"]
        x0[3] = y0["p_b"]
        x0[4] = y0.get("theta2", 0.0)
        x0[5] = dy0.get("theta2", 0.0)
        x0[6] = y0.get(
            "p2",
            self.raxis.pressure_for(float(np.mean(x0[4])), self.arm.p_atm) if np.mean(x0[4]) > 0 else self.arm.p_atm,
        )
        return x0


#: column forms of the kernels (numpy; tests and references)
two_axis_rhs, two_axis_column_output, two_axis_column_check = column_forms(TwoAxisPlant)
