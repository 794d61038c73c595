"""A pressure-regulated antagonistic PAM joint (the LAAS-CNRS elbow of shared/data).

Two McKibben muscles, each fed by a proportional pressure regulator, pull a pulley of
radius R against each other; the link moves against viscous and Coulomb friction and
gravity::

    p_i'  = (p_cmd_i - p_atm - p_i) / tau_i                first-order regulator lag (gauge Pa),
            tau_i = tau filling, rex tau exhausting; where dpmax > 0, -rexdp dpmax <= p_i' <= dpmax
    eps_1 = eps0 + R (theta - theta0) / l0,  eps_2 = eps0 + deps2 - R (theta - theta0) / l0   contraction ratios
    F_i   = pi r0^2 max(p_i - pth, 0) [a (1 - k eps_i)^2 - b],  a = 3 / tan^2(alpha0), b = 1 / sin^2(alpha0),
            clamped at >= 0 (Tondu's law; k = 1 is Chou-Hannaford's; pth a threshold pressure)
    J theta'' = R (F_1 - F_2) - B omega - (Fc + Fp (p_1 + p_2) + Fs exp(-(omega / ws)^2)) tanh(omega / omega_c)
                - mgl sin(theta + offset) + Kstop max(theta_stop - theta, 0)

The options Fs (Stribeck static friction), rex, dpmax, rexdp (regulator), deps2 (asymmetric pair),
Kstop (a compliant lower stop at theta_stop) and pth (the muscles' threshold pressure) are
neutral at their defaults (0, 1, 0, 1, 0, 0, 0): the model is then the plain one; their default
bounds have zero width, so a config holds them there unless it gives them a range.
:class:`ElbowDahlModel` (``constants.friction: dahl``) replaces the smooth Coulomb term
(Fc + Fp (p_1 + p_2)) tanh(omega / omega_c) by Dahl's friction (Fc + Fp (p_1 + p_2)) z / zh,
with a fifth state z' = omega - |omega| z / zh (see :func:`elbow_dahl_derivative`).

States ``(theta [rad], omega [rad/s], p1 [Pa], p2 [Pa])`` (gauge pressures), inputs
``(p1_cmd, p2_cmd)`` [Pa absolute, as every pressure inside pamid; the log loader adds
p_atm to gauge columns], output ``theta`` [rad]. The regulated pressures are not
measured: they start at the first commands. A regulator dead time is applied to the
logged commands by the identification problem (``constants.dead_time_ms``), not here.
``omega_c`` (the Coulomb smoothing rate) and ``p_atm`` are constants of the model.
Chou-Hannaford's law (docs/model.md section 3) written with r0 = D/2, l0 and
cos(alpha0) = l0 / b is exactly Tondu's with k = 1 (``force_law: chou-hannaford`` in a
config fixes k at 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from pamid.models.base import (
    NON_NEGATIVE,
    POSITIVE,
    Layout,
    Model,
    Param,
    ParamSpec,
    as_population,
    column_forms,
    kernel,
)
from pamid.models.ops import clip, col, inlined, maximum, where

__all__ = [
    "ElbowModel",
    "ElbowDahlModel",
    "ELBOW_PARAMS",
    "tondu_force",
    "differential_for_torque",
    "holding_command",
]

#: defaults from the authors' simulator (shared/data/laas-elbow/README.md) where given
ELBOW_PARAMS = ParamSpec(
    (
        Param("J", "kg m^2", 1.0, "kg m^2", 0.0036, 1e-4, 0.1, "link inertia about the joint", **POSITIVE),
        Param("B", "N m s/rad", 1.0, "N m s/rad", 0.05, 0.0, 5.0, "viscous friction", **NON_NEGATIVE),
        Param("Fc", "N m", 1.0, "N m", 0.05, 0.0, 2.0, "Coulomb friction", **NON_NEGATIVE),
        Param("mgl", "N m", 1.0, "N m", 3.5, 0.0, 10.0, "gravity torque m g l"),
        Param("offset", "deg", math.pi / 180, "rad", 0.0, -90.0, 90.0, "angle of the link's hanging rest"),
        Param("tau", "s", 1.0, "s", 0.1, 0.005, 1.0, "pressure regulator lag", **POSITIVE),
        Param("r0", "mm", 1e-3, "m", 8.5, 4.0, 15.0, "initial muscle radius", **POSITIVE),
        Param(
            "alpha0",
            "deg",
            math.pi / 180,
            "rad",
            20.0,
            10.0,
            40.0,
            "initial braid angle",
            minimum=0.0,
            minimum_open=True,
            maximum=90.0,
            maximum_open=True,
        ),
        Param("k", "-", 1.0, "-", 1.25, 1.0, 2.0, "Tondu's correction factor (1: Chou-Hannaford)"),
        Param("eps0", "-", 1.0, "-", 0.15, 0.0, 0.3, "initial contraction ratio at theta = 0"),
        Param("l0", "mm", 1e-3, "m", 185.0, 100.0, 300.0, "muscle length at rest", **POSITIVE),
        Param("R", "mm", 1e-3, "m", 15.0, 5.0, 40.0, "pulley radius"),
        Param("theta0", "deg", math.pi / 180, "rad", 0.0, -90.0, 90.0, "angle at which both muscles contract by eps0"),
        Param(
            "Fp",
            "N m/bar",
            1e-5,
            "N m/Pa",
            0.0,
            0.0,
            1.0,
            "Coulomb friction per bar of p1 + p2 (braid friction)",
            **NON_NEGATIVE,
        ),
        # options, neutral at their defaults (the model above) and held there unless a config gives
        # them a range (their default bounds have zero width)
        Param(
            "Fs",
            "N m",
            1.0,
            "N m",
            0.0,
            0.0,
            0.0,
            "static friction above the Coulomb friction (Stribeck)",
            **NON_NEGATIVE,
        ),
        Param("ws", "rad/s", 1.0, "rad/s", 0.1, 0.1, 0.1, "Stribeck velocity of the static friction Fs", **POSITIVE),
        Param(
            "rex", "-", 1.0, "-", 1.0, 1.0, 1.0, "exhaust lag / fill lag of the regulator (1: one lag tau)", **POSITIVE
        ),
        Param(
            "dpmax", "bar/s", 1e5, "Pa/s", 0.0, 0.0, 0.0, "regulator rate limit |p'| <= dpmax (0: none)", **NON_NEGATIVE
        ),
        Param("deps2", "-", 1.0, "-", 0.0, 0.0, 0.0, "extra contraction of muscle 2 (an asymmetric pair)"),
        Param(
            "zh",
            "deg",
            math.pi / 180,
            "rad",
            1.0,
            1.0,
            1.0,
            "pre-sliding angle of the Dahl friction (friction: dahl only)",
            **POSITIVE,
        ),
        Param(
            "Kstop",
            "N m/rad",
            1.0,
            "N m/rad",
            0.0,
            0.0,
            0.0,
            "stiffness of a lower joint stop (0: none)",
            **NON_NEGATIVE,
        ),
        Param("theta_stop", "deg", math.pi / 180, "rad", 0.0, 0.0, 0.0, "angle of the lower joint stop"),
        Param(
            "pth",
            "bar",
            1e5,
            "Pa",
            0.0,
            0.0,
            0.0,
            "threshold pressure of the muscles: force from p - pth (0: none)",
            **NON_NEGATIVE,
        ),
        Param(
            "rexdp",
            "-",
            1.0,
            "-",
            1.0,
            1.0,
            1.0,
            "exhaust rate limit / fill rate limit of the regulator (1: one limit dpmax)",
            **POSITIVE,
        ),
    )
)

#: rows of the packed constants: the 24 parameters (SI, in ELBOW_PARAMS' order), then
#: a = 3 / tan^2(alpha0), b = 1 / sin^2(alpha0), pi r0^2, omega_c and p_atm
ELBOW_CONSTANTS = Layout.of(
    "ElbowRows",
    (
        "J",
        "BV",
        "FC",
        "MGL",
        "OFF",
        "TAU",
        "R0",
        "A0",
        "KT",
        "EPS0",
        "L0",
        "RP",
        "TH0",
        "FP",
        "FS",
        "WS",
        "REX",
        "DPMAX",
        "DEPS2",
        "ZH",
        "KSTOP",
        "THSTOP",
        "PTH",
        "REXDP",
        "AA",
        "BB",
        "AREA",
        "WC",
        "PATM",
    ),
)
(
    J,
    BV,
    FC,
    MGL,
    OFF,
    TAU,
    R0,
    A0,
    KT,
    EPS0,
    L0,
    RP,
    TH0,
    FP,
    FS,
    WS,
    REX,
    DPMAX,
    DEPS2,
    ZH,
    KSTOP,
    THSTOP,
    PTH,
    REXDP,
    AA,
    BB,
    AREA,
    WC,
    PATM,
) = ELBOW_CONSTANTS
N_CONSTS = len(ELBOW_CONSTANTS)
N_PARAMS = len(ELBOW_PARAMS)


@inlined
def tondu_force(p, eps, c, w=None):
    """Tondu's muscle force (N) at gauge pressure ``p`` (Pa) and contraction ratio ``eps``; with
    a threshold pressure pth > 0 (Pa; the pressure the bladder itself takes before the braid
    pulls) the force grows from p - pth and vanishes below it. ``c`` a column of packed
    constants, or with lane ``w`` a block (see :func:`~pamid.models.ops.col`)."""
    g = 1.0 - col(c, KT, w) * eps
    pe = maximum(p - col(c, PTH, w), 0.0)
    return maximum(col(c, AREA, w) * pe * (col(c, AA, w) * g * g - col(c, BB, w)), 0.0)


@inlined
def regulator(p_cmd, p, c, w=None):
    """Rate of the regulated gauge pressure (Pa/s): a first-order lag tau towards the command,
    tau * rex while exhausting, limited where dpmax > 0 to p' <= dpmax while filling and
    p' >= -rexdp dpmax while exhausting."""
    e = p_cmd - p
    r = e / (col(c, TAU, w) * where(e >= 0.0, 1.0, col(c, REX, w)))
    lim = col(c, DPMAX, w)
    return where(lim > 0.0, clip(r, -lim * col(c, REXDP, w), lim), r)


@inlined
def muscle_torque(theta, p1, p2, c, w=None):
    """Joint torque (N m) of the two muscles at angle ``theta`` (rad) and absolute pressures
    ``p1``, ``p2`` (Pa), plus the optional compliant stop Kstop max(theta_stop - theta, 0);
    contractions eps_1,2 = eps0 (+ deps2) +- R (theta - theta0) / l0."""
    e1 = col(c, EPS0, w) + col(c, RP, w) * (theta - col(c, TH0, w)) / col(c, L0, w)
    e2 = col(c, EPS0, w) + col(c, DEPS2, w) - col(c, RP, w) * (theta - col(c, TH0, w)) / col(c, L0, w)
    return col(c, RP, w) * (tondu_force(p1, e1, c, w) - tondu_force(p2, e2, c, w)) + col(c, KSTOP, w) * maximum(
        col(c, THSTOP, w) - theta, 0.0
    )


@kernel
def elbow_derivative(x, u, c, dx, w):
    """Lane ``w`` of the joint's derivative (SI)."""
    theta = x[0, w]
    omega = x[1, w]
    torque = muscle_torque(theta, x[2, w], x[3, w], c, w)
    vs = omega / c[WS, w]
    coulomb = c[FC, w] + c[FP, w] * (x[2, w] + x[3, w]) + c[FS, w] * np.exp(-vs * vs)
    friction = c[BV, w] * omega + coulomb * np.tanh(omega / c[WC, w])
    dx[0, w] = omega
    dx[1, w] = (torque - friction - c[MGL, w] * np.sin(theta + c[OFF, w])) / c[J, w]
    dx[2, w] = regulator(u[0, w] - c[PATM, w], x[2, w], c, w)
    dx[3, w] = regulator(u[1, w] - c[PATM, w], x[3, w], c, w)


@kernel
def elbow_dahl_derivative(x, u, c, dx, w):
    """Lane ``w`` of the joint with Dahl friction (SI). The friction state z (rad) follows
    z' = omega - |omega| z / zh, and the Coulomb torques (Fc + Fp (p1 + p2)) act as
    (Fc + Fp (p1 + p2)) z / zh: a pre-sliding stiffness (Fc + Fp (p1 + p2)) / zh at a
    reversal, the Coulomb level once the joint has slid a few zh. The Stribeck term stays
    Fs exp(-(omega / ws)^2) tanh(omega / omega_c)."""
    theta = x[0, w]
    omega = x[1, w]
    z = x[4, w]
    torque = muscle_torque(theta, x[2, w], x[3, w], c, w)
    vs = omega / c[WS, w]
    friction = (
        c[BV, w] * omega
        + (c[FC, w] + c[FP, w] * (x[2, w] + x[3, w])) * z / c[ZH, w]
        + c[FS, w] * np.exp(-vs * vs) * np.tanh(omega / c[WC, w])
    )
    dx[0, w] = omega
    dx[1, w] = (torque - friction - c[MGL, w] * np.sin(theta + c[OFF, w])) / c[J, w]
    dx[2, w] = regulator(u[0, w] - c[PATM, w], x[2, w], c, w)
    dx[3, w] = regulator(u[1, w] - c[PATM, w], x[3, w], c, w)
    dx[4, w] = omega - np.abs(omega) * z / c[ZH, w]


@kernel
def elbow_dahl_check(x, c, w):
    """Finite state within a turn either way, the friction state finite."""
    return (
        np.isfinite(x[0, w])
        & np.isfinite(x[1, w])
        & np.isfinite(x[2, w])
        & np.isfinite(x[3, w])
        & np.isfinite(x[4, w])
        & (np.abs(x[0, w]) < 2 * math.pi)
    )


@kernel
def elbow_output(x, c, y, w):
    """y = theta (rad)."""
    y[0, w] = x[0, w]


@kernel
def elbow_check(x, c, w):
    """Finite state within a turn either way."""
    return (
        np.isfinite(x[0, w])
        & np.isfinite(x[1, w])
        & np.isfinite(x[2, w])
        & np.isfinite(x[3, w])
        & (np.abs(x[0, w]) < 2 * math.pi)
    )


@dataclass(frozen=True)
class ElbowModel(Model):
    """The pressure-regulated joint.

    Parameters
    ----------
    omega_c : float
        Velocity scale (rad/s) of the smooth Coulomb friction ``Fc tanh(omega / omega_c)``,
        default 0.01.
    p_atm : float
        Atmospheric pressure (Pa), subtracted from the absolute commands.
    """

    omega_c: float = 0.01
    p_atm: float = 101_300.0

    name = "pam-joint"
    states: ClassVar[tuple[str, ...]] = ("theta", "omega", "p1", "p2")
    inputs = ("p1_cmd", "p2_cmd")
    outputs = ("theta",)
    quantities = {"p1_cmd": "pressure", "p2_cmd": "pressure", "theta": "angle"}
    step_tolerance = {"theta": math.radians(0.01)}  #: 0.01 deg (SI), as the arm's angle
    derivative = staticmethod(elbow_derivative)
    output = staticmethod(elbow_output)
    check = staticmethod(elbow_check)

    @property
    def params(self) -> ParamSpec:
        return ELBOW_PARAMS

    def pack(self, theta_si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constants ``(29, N)``: the parameters plus a, b, pi r0^2, omega_c and p_atm; validity:
        finite, J > 0, tau > 0, l0 > 0, 0 < alpha0 < 90 deg, non-negative frictions, ws > 0,
        rex > 0, dpmax >= 0, zh > 0, Kstop >= 0, pth >= 0, rexdp > 0."""
        th = as_population(theta_si, len(ELBOW_PARAMS))
        valid = (
            np.all(np.isfinite(th), axis=1)
            & (th[:, J] > 0)
            & (th[:, TAU] > 0)
            & (th[:, L0] > 0)
            & (th[:, A0] > 0)
            & (th[:, A0] < math.pi / 2)
            & (th[:, BV] >= 0)
            & (th[:, FC] >= 0)
            & (th[:, FP] >= 0)
            & (th[:, R0] > 0)
            & (th[:, FS] >= 0)
            & (th[:, WS] > 0)
            & (th[:, REX] > 0)
            & (th[:, DPMAX] >= 0)
            & (th[:, ZH] > 0)
            & (th[:, KSTOP] >= 0)
            & (th[:, PTH] >= 0)
            & (th[:, REXDP] > 0)
        )
        safe = np.where(valid[:, None], th, ELBOW_PARAMS.to_si(ELBOW_PARAMS.defaults)[None, :])
        c = np.empty((N_CONSTS, th.shape[0]))
        c[PATM] = self.p_atm
        c[:N_PARAMS] = safe.T
        c[AA] = 3.0 / np.tan(safe[:, A0]) ** 2
        c[BB] = 1.0 / np.sin(safe[:, A0]) ** 2
        c[AREA] = math.pi * safe[:, R0] ** 2
        c[WC] = self.omega_c
        return np.ascontiguousarray(c), valid

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """Measured angle, its rate (or 0), and the regulated pressures at their first commands."""
        n = c.shape[1]
        x0 = np.empty((4, n))
        x0[0] = y0["theta"]
        x0[1] = dy0.get("theta", 0.0)
        x0[2] = y0.get("p1_cmd", self.p_atm) - self.p_atm
        x0[3] = y0.get("p2_cmd", self.p_atm) - self.p_atm
        return x0


@dataclass(frozen=True)
class ElbowDahlModel(ElbowModel):
    """The joint with Dahl friction instead of the smooth Coulomb friction
    (``constants.friction: dahl``): a fifth state z (rad), see :func:`elbow_dahl_derivative`."""

    states = ("theta", "omega", "p1", "p2", "z")
    derivative = staticmethod(elbow_dahl_derivative)
    check = staticmethod(elbow_dahl_check)

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """As :meth:`ElbowModel.initial_state`, the friction state at 0 (no pre-sliding)."""
        x4 = super().initial_state(y0, dy0, c)
        return np.vstack([x4, np.zeros((1, x4.shape[1]))])


#: column forms of the kernels (numpy; tests and references)
elbow_rhs, elbow_column_output, elbow_column_check = column_forms(ElbowModel)
elbow_dahl_rhs, elbow_dahl_column_output, elbow_dahl_column_check = column_forms(ElbowDahlModel)


# ---------------------------------------------------------------- what the config layer knows of the joint


class JointConstants(BaseModel):
    """Fixed constants of the pressure-regulated joint (``model: pam-joint``), user units."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    p_atm_kPa: float = Field(101.3, gt=0, description="atmospheric pressure (kPa), subtracted from absolute commands")
    force_law: Literal["tondu", "chou-hannaford"] = Field(
        "tondu", description="muscle force law: Tondu's, or Chou-Hannaford's (Tondu's with k = 1)"
    )
    dead_time_ms: float = Field(
        0.0, ge=0, description="regulator dead time (ms), applied to the commands, rounded to whole samples"
    )
    coulomb_velocity_rad_s: float = Field(
        0.1, gt=0, description="velocity scale of the smooth Coulomb friction Fc tanh(omega / this) (rad/s)"
    )
    friction: Literal["coulomb", "dahl"] = Field(
        "coulomb",
        description="Coulomb friction (Fc + Fp (p1 + p2)) as tanh(omega / omega_c), or as Dahl's "
        "friction with pre-sliding angle zh (a fifth state)",
    )

    def model(self) -> ElbowModel:
        """The joint model with these constants (SI)."""
        cls = ElbowDahlModel if self.friction == "dahl" else ElbowModel
        return cls(omega_c=self.coulomb_velocity_rad_s, p_atm=self.p_atm_kPa * 1e3)


def _joint_experiment(cfg, exp, log, model):
    """Inputs and outputs by name; the regulator dead time delays the commands by whole samples
    (the first command held before)."""
    from pamid.models.descriptor import by_name

    inputs, measured, used = by_name(cfg, exp, log, model)
    k = int(round(cfg.constants.dead_time_ms * 1e-3 / log.dt))
    if k > 0:
        inputs = np.concatenate([np.repeat(inputs[:1], min(k, len(inputs)), axis=0), inputs[:-k]])[: len(inputs)]
    return np.ascontiguousarray(inputs), measured, used


def _joint_check(cfg) -> None:
    if cfg.constants.force_law == "chou-hannaford":
        k = cfg.parameters.get("k")
        if k is not None and (k.fixed not in (None, 1.0) or k.lower is not None or k.upper is not None):
            raise ValueError(
                "parameters.k: force_law chou-hannaford fixes k at 1; remove the k settings or use force_law: tondu"
            )


def _joint_forced(cfg) -> dict[str, float]:
    return {"k": 1.0} if cfg.constants.force_law == "chou-hannaford" else {}


def _descriptor():
    from pamid.models.descriptor import ModelDescriptor

    return ModelDescriptor(
        name="pam-joint",
        model_class=ElbowModel,
        constants=JointConstants,
        summary="a pressure-regulated antagonistic PAM joint (the LAAS-CNRS elbow)",
        report_units={"theta": ("rad", "deg")},
        experiment=_joint_experiment,
        check_config=_joint_check,
        forced=_joint_forced,
    )


DESCRIPTOR = _descriptor()


# ---------------------------------------------------------------- the muscles' torque and the pressures that give it

#: Pa of each muscle's command per bar of the differential command u
DP_PER_BAR = 0.5e5


@inlined
def shape_factors(theta, c, w=None):
    """Tondu's shape factors a (1 - k eps_i)^2 - b of both muscles at ``theta`` (rad), floored at
    0 (a muscle beyond its largest contraction pulls nothing): F_i = pi r0^2 max(p_i - pth, 0) g_i."""
    e1 = col(c, EPS0, w) + col(c, RP, w) * (theta - col(c, TH0, w)) / col(c, L0, w)
    e2 = col(c, EPS0, w) + col(c, DEPS2, w) - col(c, RP, w) * (theta - col(c, TH0, w)) / col(c, L0, w)
    g1 = 1.0 - col(c, KT, w) * e1
    g2 = 1.0 - col(c, KT, w) * e2
    return (
        maximum(col(c, AA, w) * g1 * g1 - col(c, BB, w), 0.0),
        maximum(col(c, AA, w) * g2 * g2 - col(c, BB, w), 0.0),
    )


@inlined
def differential_for_torque(theta, torque, p0, c, w=None):
    """The differential pressure d = p1 - p2 (Pa) for which the muscles, at p1 = p0 + d / 2 and
    p2 = p0 - d / 2 (gauge Pa), give the joint ``torque`` (N m) at ``theta`` (rad), the stop's
    torque included. Tondu's law is linear in p - pth: with both pressures above pth,
    T = R pi r0^2 [(p0 - pth)(g1 - g2) + (d / 2)(g1 + g2)] + Kstop max(theta_stop - theta, 0), so
    d = 2 [(T - stop) / (R pi r0^2) - (p0 - pth)(g1 - g2)] / (g1 + g2)."""
    g1, g2 = shape_factors(theta, c, w)
    stop = col(c, KSTOP, w) * maximum(col(c, THSTOP, w) - theta, 0.0)
    ra = col(c, RP, w) * col(c, AREA, w)
    return 2.0 * ((torque - stop) / ra - (p0 - col(c, PTH, w)) * (g1 - g2)) / (g1 + g2)


def holding_command(theta: float, c: np.ndarray, p0: float, lo: float, hi: float) -> float | None:
    """The differential command u (bar) that holds the joint at rest at ``theta`` (rad) with the
    mean pressure ``p0`` (Pa gauge), the plant's constants ``c`` ``(K,)``: the root in
    ``[lo, hi]`` of muscle_torque(theta, p0 + u dp, p0 - u dp) = mgl sin(theta + offset) (the
    exact torque, clamps included); None when there is none."""
    from scipy.optimize import brentq

    def f(u):
        return float(
            muscle_torque(theta, p0 + u * DP_PER_BAR, p0 - u * DP_PER_BAR, c) - c[MGL] * math.sin(theta + c[OFF])
        )

    a, b = f(lo), f(hi)
    if not (np.isfinite(a) and np.isfinite(b)) or a * b > 0:
        return None
    if a == 0.0:
        return lo
    return float(brentq(f, lo, hi, xtol=1e-12))
