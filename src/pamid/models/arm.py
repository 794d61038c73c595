"""The paper's PAM arm (theta1 axis), exactly as docs/model.md sections 2-7.

States ``x = (theta1 [rad], omega [rad/s], p_a [Pa abs], p_b [Pa abs])``.
Inputs ``u = (u_cmd [-1..1], theta2 [rad], tau_load [N m])``.
Outputs ``y = (theta1 [rad], p_a [Pa], p_b [Pa])``.

Two McKibben muscles a and b pull a cable over a pulley of radius r:
``La = L0 + r theta1``, ``Lb = L0 - r theta1``. One 5/3 proportional valve gives muscle b
the opening ``+u`` and muscle a ``-u`` with ``u = clip(Gain * u_cmd, -1, 1)``.

Everything inside is SI. The identifiable parameters are declared in the paper's units
(kg mm^2, mm, ...) and converted by :class:`~pamid.models.base.ParamSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from pamid.models import kinematics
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
from pamid.models.ops import clip, col, inlined, maximum, minimum, where
from pamid.models.vmath import vcos, vexp, vlog, vlog2

__all__ = [
    "ArmModel",
    "ARM_PARAMS",
    "muscle_turns",
    "muscle_force",
    "muscle_volume",
    "valve_psi",
    "mass_flow",
    "valve_ends",
    "valve_psi_pair",
    "arm_inertia",
    "arm_dynamics",
    "arm_derivatives",
    "arm_state_ok",
    "arm_prepare",
    "arm_derivative",
    "arm_output",
    "arm_check",
    "arm_rhs",
]

#: Table 4 of the paper (docs/model.md section 7): name, unit, scale to SI, SI unit, optimum, range.
ARM_PARAMS = ParamSpec(
    (
        Param(
            "J_S", "kg mm^2", 1e-6, "kg m^2", 15960.7, 0.0, 30000.0, "theta1 inertia at theta2 = 0 (short)", **POSITIVE
        ),
        Param(
            "J_L",
            "kg mm^2",
            1e-6,
            "kg m^2",
            267077.0,
            200000.0,
            400000.0,
            "theta1 inertia at theta2 = 180 deg (long)",
            **POSITIVE,
        ),
        Param(
            "B",
            "kg mm^2/s",
            1e-6,
            "N m s/rad",
            7042.55,
            0.0,
            10000.0,
            "viscous friction of the theta1 joint",
            **NON_NEGATIVE,
        ),
        Param("L0", "mm", 1e-3, "m", 252.446, 250.0, 255.0, "initial muscle length", **POSITIVE),
        Param("D", "mm", 1e-3, "m", 35.406, 20.0, 40.0, "initial muscle diameter", **POSITIVE),
        # and b > L0 + r theta1_limit, a rule of two parameters that ArmModel.pack applies
        Param("b", "mm", 1e-3, "m", 385.02, 250.0, 441.673, "braid thread length", **POSITIVE),
        Param("Cf", "-", 1.0, "-", 0.0889213, 0.0, 1.0, "valve discharge coefficient", **NON_NEGATIVE),
        Param(
            "Cr",
            "-",
            1.0,
            "-",
            0.538054,
            0.14268,
            1.0,
            "critical pressure ratio of the flow model",
            **POSITIVE,
            maximum=1.0,
        ),
        Param("Gain", "-", 1.0, "-", 0.988137, 0.8, 1.2, "valve command gain", **POSITIVE),
    )
)

#: rows of the packed constants c (K, N): the parameters (SI), the fixed constants and derived
#: quantities (KN = 1/(4 pi n^2), CFA = Cf A_v, C_CHOKED / C_SUB the flow function's factors,
#: E1 = (gamma - 1)/gamma, RMIN2 / RSPAN2 of J(theta2), BSQ = b^2)
ARM_CONSTANTS = Layout.of(
    "ArmRows",
    (
        "J_S",
        "J_L",
        "B",
        "L0",
        "BB",
        "KN",
        "CFA",
        "CR",
        "GAIN",
        "PATM",
        "PS",
        "GAMMA",
        "RT",
        "R",
        "C_CHOKED",
        "C_SUB",
        "E1",
        "L2",
        "L3",
        "RMIN2",
        "RSPAN2",
        "PAYLOAD",
        "BSQ",
    ),
)
(
    J_S,
    J_L,
    B,
    L0,
    BB,
    KN,
    CFA,
    CR,
    GAIN,
    PATM,
    PS,
    GAMMA,
    RT,
    R,
    C_CHOKED,
    C_SUB,
    E1,
    L2,
    L3,
    RMIN2,
    RSPAN2,
    PAYLOAD,
    BSQ,
) = ARM_CONSTANTS
N_CONSTS = len(ARM_CONSTANTS)


def muscle_turns(L0, D, b):
    """Braid turns n = b sin(eps0) / (pi D) with cos(eps0) = L0 / b (lengths in m)."""
    cos0 = L0 / b
    return b * np.sqrt(np.maximum(1.0 - cos0 * cos0, 0.0)) / (math.pi * D)


@inlined
def muscle_force(p, L, b2, kn, p_atm):
    """Chou-Hannaford force (N): (p - p_atm)(3 L^2 - b^2) kn, clamped at >= 0.

    ``p`` absolute pressure (Pa), ``L`` length (m), ``b2`` = b^2 (m^2), ``kn`` = 1/(4 pi n^2).
    """
    return maximum((p - p_atm) * (3.0 * L * L - b2) * kn, 0.0)


@inlined
def muscle_volume(L, b2, kn):
    """Muscle volume (m^3): L (b^2 - L^2) kn."""
    return L * (b2 - L * L) * kn


@inlined
def valve_psi(p_up, p_down, c, w=None):
    """Flow function psi (kg/s at full opening) of docs/model.md section 5, with Cf*A_v folded in.

    Choked (p_down/p_up <= Cr): Cf A p_up C1; otherwise
    Cf A p_up C2 sqrt(1 - r^((g-1)/g)) r^(1/g), with q = r^((g-1)/g) = exp(((g-1)/g) ln r)
    in the vectorisable arithmetic of :mod:`pamid.models.vmath` and r^(1/g) = r / q (a
    division measured 15 % faster than a second exponential).
    ``p_up`` >= ``p_down`` > 0 (Pa). ``c`` a column of packed constants, or with lane
    ``w`` a block (see :func:`~pamid.models.ops.col`).
    """
    ratio = clip(p_down / p_up, 1e-9, 1.0)
    q = vexp(col(c, E1, w) * vlog(ratio))
    return _psi(p_up, ratio, q, ratio / q, c, w)


@inlined
def _psi(p_up, ratio, q, r_1g, c, w):
    """psi from the upstream pressure (Pa), the clipped ratio r, q = r^((g-1)/g) and
    r^(1/g): choked where r <= Cr, else subsonic (shared by the one- and two-port forms)."""
    sub = col(c, C_SUB, w) * np.sqrt(maximum(1.0 - q, 0.0)) * r_1g
    return col(c, CFA, w) * p_up * where(ratio <= col(c, CR, w), col(c, C_CHOKED, w), sub)


@inlined
def valve_ends(opening, p, c, w=None):
    """``(hi, lo, s)``: the higher and lower pressure (Pa) across the valve port of a chamber
    at ``p`` (Pa) with opening ``opening`` in [-1, 1], and the signed opening ``s`` such that
    the mass flow into the chamber is ``s * psi(hi, lo)`` (as :func:`mass_flow`)."""
    charging = opening > 0.0
    up = where(charging, col(c, PS, w), p)
    down = where(charging, p, col(c, PATM, w))
    return maximum(up, down), minimum(up, down), where(down > up, -opening, opening)


@inlined
def mass_flow(opening, p, c, w=None):
    """Mass flow into a chamber (kg/s) for valve opening ``opening`` in [-1, 1].

    opening > 0 charges from the supply (up = p_s, down = p); opening < 0 vents to the
    atmosphere (up = p, down = p_atm); reversed pressures flip the flow's sign.
    """
    hi, lo, s = valve_ends(opening, p, c, w)
    return s * valve_psi(hi, lo, c, w)


@inlined
def valve_psi_pair(hi_a, ratio_a, hi_b, ratio_b, c, w=None):
    """:func:`valve_psi` of two ports at once, from their upstream pressures ``hi`` (Pa) and
    pressure ratios ``lo / hi``, with one division for both logarithms and one for both
    ``r^(1/g) = r / q`` (divisions bound the SIMD kernel); within about 1e-15 relative of
    :func:`valve_psi`."""
    e1 = col(c, E1, w)
    ra = clip(ratio_a, 1e-9, 1.0)
    rb = clip(ratio_b, 1e-9, 1.0)
    ln_a, ln_b = vlog2(ra, rb)
    qa = vexp(e1 * ln_a)
    qb = vexp(e1 * ln_b)
    inv = 1.0 / (qa * qb)
    return _psi(hi_a, ra, qa, ra * (qb * inv), c, w), _psi(hi_b, rb, qb, rb * (qa * inv), c, w)


@inlined
def arm_inertia(theta2, c, w=None):
    """Inertia of the theta1 axis (kg m^2) at fold angle ``theta2`` (rad), payload included:
    J = J_S + (J_L - J_S) (rho^2 - rho_min^2) / (rho_max^2 - rho_min^2) + m rho^2."""
    l2 = col(c, L2, w)
    l3 = col(c, L3, w)
    rho2 = l2 * l2 + l3 * l3 - 2.0 * l2 * l3 * vcos(theta2)
    js = col(c, J_S, w)
    return js + (col(c, J_L, w) - js) * ((rho2 - col(c, RMIN2, w)) / col(c, RSPAN2, w)) + col(c, PAYLOAD, w) * rho2


@inlined
def arm_dynamics(theta, omega, pa, pb, u_cmd, inv_inertia, tau_load, c, w=None):
    """Time derivatives ``(dtheta, domega, dp_a, dp_b)`` of the arm (docs/model.md sections 2-5), SI units,
    given ``1 / J(theta2)`` (1/(kg m^2)) instead of theta2 (see :func:`arm_derivatives`).

    ``c`` is a column of packed constants (or population rows in numpy); with ``w``, lane
    ``w`` of a block ``(K, W)``, which is how the replay's lane kernel calls it (no views,
    so that its loop over lanes vectorises). The two valve ports share their divisions
    (:func:`valve_psi_pair`; one for both pressure ratios and both 1/V): divisions, not
    multiplies, bound the SIMD kernel (8 % faster, docs/performance.md).
    """
    r = col(c, R, w)
    b2 = col(c, BSQ, w)
    kn = col(c, KN, w)
    patm = col(c, PATM, w)
    la = col(c, L0, w) + r * theta
    lb = col(c, L0, w) - r * theta
    fa = muscle_force(pa, la, b2, kn, patm)
    fb = muscle_force(pb, lb, b2, kn, patm)
    domega = (r * (fb - fa) - col(c, B, w) * omega - tau_load) * inv_inertia
    va = muscle_volume(la, b2, kn)
    vb = muscle_volume(lb, b2, kn)
    dva = (b2 - 3.0 * la * la) * kn * (r * omega)
    dvb = -(b2 - 3.0 * lb * lb) * kn * (r * omega)
    opening = clip(col(c, GAIN, w) * u_cmd, -1.0, 1.0)
    hi_a, lo_a, s_a = valve_ends(-opening, pa, c, w)
    hi_b, lo_b, s_b = valve_ends(opening, pb, c, w)
    # one division for the two pressure ratios lo / hi and the two 1 / V
    hh = hi_a * hi_b
    vv = va * vb
    inv = 1.0 / (hh * vv)
    inv_hh = vv * inv
    inv_vv = hh * inv
    psi_a, psi_b = valve_psi_pair(hi_a, lo_a * (hi_b * inv_hh), hi_b, lo_b * (hi_a * inv_hh), c, w)
    g_rt = col(c, GAMMA, w)
    rt = col(c, RT, w)
    dpa = g_rt * (rt * s_a * psi_a - pa * dva) * (vb * inv_vv)
    dpb = g_rt * (rt * s_b * psi_b - pb * dvb) * (va * inv_vv)
    return omega, domega, dpa, dpb


@inlined
def arm_derivatives(theta, omega, pa, pb, u_cmd, theta2, tau_load, c, w=None):
    """Time derivatives ``(dtheta, domega, dp_a, dp_b)`` of the arm (docs/model.md sections 2-5), SI units.

    ``u_cmd`` is the normalised valve command, ``theta2`` the fold angle (rad) that sets the
    inertia, ``tau_load`` an external torque (N m) opposing positive theta1; ``c`` and ``w``
    as in :func:`arm_dynamics`.
    """
    return arm_dynamics(theta, omega, pa, pb, u_cmd, 1.0 / arm_inertia(theta2, c, w), tau_load, c, w)


@inlined
def arm_state_ok(theta, omega, pa, pb, c, w=None):
    """True where the state is physical: finite, both muscle volumes > 0, 0 < p < 100 p_s
    (``c``, ``w`` as in :func:`arm_dynamics`)."""
    r = col(c, R, w)
    l0 = col(c, L0, w)
    bsq = col(c, BSQ, w)
    pmax = 100.0 * col(c, PS, w)
    la = l0 + r * theta
    lb = l0 - r * theta
    finite = np.isfinite(theta) & np.isfinite(omega) & np.isfinite(pa) & np.isfinite(pb)
    vols = (la > 0.0) & (lb > 0.0) & (la * la < bsq) & (lb * lb < bsq)
    press = (pa > 0.0) & (pb > 0.0) & (pa < pmax) & (pb < pmax)
    return finite & vols & press


# ---------------------------------------------------------------- the lane-form kernels


@kernel
def arm_prepare(u, c, w):
    """Once per sample: the held theta2 (rad) becomes 1 / J(theta2) (1/(kg m^2))."""
    u[1, w] = 1.0 / arm_inertia(u[1, w], c, w)


@kernel
def arm_derivative(x, u, c, dx, w):
    """Lane ``w`` of the arm's derivative (docs/model.md sections 2-5, SI); ``u`` after :func:`arm_prepare`:
    (u_cmd, 1/J, tau_load)."""
    d0, d1, d2, d3 = arm_dynamics(x[0, w], x[1, w], x[2, w], x[3, w], u[0, w], u[1, w], u[2, w], c, w)
    dx[0, w] = d0
    dx[1, w] = d1
    dx[2, w] = d2
    dx[3, w] = d3


@kernel
def arm_output(x, c, y, w):
    """Output map: y = (theta1 [rad], p_a [Pa], p_b [Pa])."""
    y[0, w] = x[0, w]
    y[1, w] = x[2, w]
    y[2, w] = x[3, w]


@kernel
def arm_check(x, c, w):
    """True where lane ``w``'s state is physical (:func:`arm_state_ok`)."""
    return arm_state_ok(x[0, w], x[1, w], x[2, w], x[3, w], c, w)


#: why the arm's fitness is not smooth in Cr (:attr:`~pamid.models.base.Model.irregular`)
CR_IRREGULAR = (
    "the valve's flow function switches from subsonic to choked at Pd/Pu = Cr, and its two branches "
    "meet only where Cr is the physical critical ratio 0.528 (docs/model.md section 5), so the fit is "
    "not smooth in Cr: its intervals are approximate"
)


@dataclass(frozen=True)
class ArmModel(Model):
    """The theta1 axis of the paper's arm, with its fixed constants (SI).

    Parameters
    ----------
    p_atm : float
        Atmospheric pressure (Pa), default 101.3 kPa.
    p_supply : float
        Supply pressure, absolute (Pa), default 707 kPa.
    gamma : float
        Ratio of specific heats of air (-), default 1.4.
    gas_constant : float
        Specific gas constant R (J/(kg K)), default 287.
    temperature : float
        Air temperature T (K), default 293.
    pulley_radius : float
        Pulley radius r (m), default 0.1 (assumed).
    valve_area : float
        Full orifice area A_v of the valve (m^2), default 10 mm^2 (assumed).
    link2, link3 : float
        Lengths of links 2 and 3 (m), default 0.3 (assumed).
    theta1_limit : float
        Mechanical range of theta1 (rad), default 15 deg; used for the validity rule
        b > L0 + r * theta1_limit.
    payload : float
        Point mass at the end effector (kg), default 0.
    """

    p_atm: float = 101_300.0
    p_supply: float = 707_000.0
    gamma: float = 1.4
    gas_constant: float = 287.0
    temperature: float = 293.0
    pulley_radius: float = 0.1
    valve_area: float = 10e-6
    link2: float = 0.3
    link3: float = 0.3
    theta1_limit: float = math.radians(15.0)
    payload: float = 0.0

    name = "pam-arm"
    states = ("theta1", "omega", "p_a", "p_b")
    inputs = ("u_cmd", "theta2", "tau_load")
    outputs = ("theta1", "p_a", "p_b")
    #: theta1, p_a and p_b are measured, omega is theta1's derivative
    window_starts = True
    #: 0.01 deg and 0.5 kPa: the encoder's resolution and the pressure sensors' noise, in SI
    step_tolerance = {"theta1": math.radians(0.01), "p_a": 500.0, "p_b": 500.0}
    irregular = {"Cr": CR_IRREGULAR}
    prepare = staticmethod(arm_prepare)
    derivative = staticmethod(arm_derivative)
    output = staticmethod(arm_output)
    check = staticmethod(arm_check)

    @property
    def params(self) -> ParamSpec:
        """Table 4 parameters (paper units, paper optimum as default)."""
        return ARM_PARAMS

    def pack(self, theta_si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Packed constants ``(23, N)`` and validity ``(N,)`` from SI parameters ``(N, 9)``.

        Invalid (docs/model.md section 3): D <= 0, b <= L0 + r * theta1_limit (non-positive
        volume within the range), J_S <= 0 or J_L <= 0, Cf < 0, Cr outside (0, 1],
        Gain <= 0, or any non-finite value. Their constants are replaced by the paper's
        defaults so that nothing downstream sees NaN; the simulator skips them.
        """
        th = as_population(theta_si, len(ARM_PARAMS))
        js, jl, bv, l0, d, b, cf, cr, gain = th.T
        valid = (
            np.all(np.isfinite(th), axis=1)
            & (d > 0)
            & (l0 > 0)
            & (b > l0 + self.pulley_radius * self.theta1_limit)
            & (js > 0)
            & (jl > 0)
            & (bv >= 0)
            & (cf >= 0)
            & (cr > 0)
            & (cr <= 1)
            & (gain > 0)
        )
        safe = np.where(valid[:, None], th, ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
        js, jl, bv, l0, d, b, cf, cr, gain = safe.T
        n = muscle_turns(l0, d, b)
        g = self.gamma
        rt = self.gas_constant * self.temperature
        c = np.empty((N_CONSTS, th.shape[0]))
        c[J_S], c[J_L], c[B], c[L0], c[BB] = js, jl, bv, l0, b
        c[KN] = 1.0 / (4.0 * math.pi * n * n)
        c[CFA] = cf * self.valve_area
        c[CR], c[GAIN] = cr, gain
        c[PATM], c[PS], c[GAMMA], c[RT], c[R] = self.p_atm, self.p_supply, g, rt, self.pulley_radius
        c[C_CHOKED] = math.sqrt(g / rt * (2.0 / (g + 1.0)) ** ((g + 1.0) / (g - 1.0)))
        c[C_SUB] = math.sqrt(2.0 * g / (rt * (g - 1.0)))
        c[E1] = (g - 1.0) / g
        c[L2], c[L3] = self.link2, self.link3
        c[RMIN2] = (self.link2 - self.link3) ** 2
        c[RSPAN2] = (self.link2 + self.link3) ** 2 - c[RMIN2]
        c[PAYLOAD] = self.payload
        c[BSQ] = b * b
        return np.ascontiguousarray(c), valid

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """``(4, N)``: measured theta1, its derivative (or 0), measured p_a and p_b (SI)."""
        n = c.shape[1]
        x0 = np.empty((4, n))
        x0[0] = y0["theta1"]
        x0[1] = dy0.get("theta1", 0.0)
        x0[2] = y0["p_a"]
        x0[3] = y0["p_b"]
        return x0

    def inertia(self, theta2, theta_si: np.ndarray) -> np.ndarray:
        """J(theta2) (kg m^2) for SI parameter sets ``(N, 9)``, including the payload."""
        th = as_population(theta_si, len(ARM_PARAMS))
        return kinematics.inertia(theta2, th[:, 0], th[:, 1], self.payload, self.link2, self.link3)


#: column forms of the kernels (numpy; tests and references): arm_rhs(x, u, c, dx) with u = (u_cmd, theta2, tau_load)
arm_rhs, arm_column_output, arm_column_check = column_forms(ArmModel)


# ---------------------------------------------------------------- what the config layer knows of the arm


class ArmConstants(BaseModel):
    """Fixed constants of the arm (docs/model.md section 5 and the assumed geometry), user units."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    p_atm_kPa: float = Field(101.3, gt=0, description="atmospheric pressure (kPa)")
    p_supply_kPa: float = Field(707.0, gt=0, description="supply pressure, absolute (kPa)")
    gamma: float = Field(1.4, gt=1, description="ratio of specific heats (-)")
    R_J_per_kgK: float = Field(287.0, gt=0, description="specific gas constant (J/(kg K))")
    T_K: float = Field(293.0, gt=0, description="air temperature (K)")
    pulley_radius_mm: float = Field(100.0, gt=0, description="pulley radius r (mm), assumed")
    valve_area_mm2: float = Field(10.0, gt=0, description="valve full orifice area A_v (mm^2), assumed")
    link2_mm: float = Field(300.0, gt=0, description="link 2 length (mm), assumed")
    link3_mm: float = Field(300.0, gt=0, description="link 3 length (mm), assumed")
    theta1_limit_deg: float = Field(15.0, gt=0, description="mechanical theta1 range (deg)")
    payload_kg: float = Field(0.0, ge=0, description="point mass at the end effector (kg)")

    @model_validator(mode="after")
    def _supply_above_atm(self) -> ArmConstants:
        if self.p_supply_kPa <= self.p_atm_kPa:
            raise ValueError(
                f"p_supply_kPa ({self.p_supply_kPa}) must exceed p_atm_kPa ({self.p_atm_kPa}); "
                "the supply pressure is absolute"
            )
        return self

    def model(self) -> ArmModel:
        """The arm model with these constants (converted to SI)."""
        return ArmModel(
            p_atm=self.p_atm_kPa * 1e3,
            p_supply=self.p_supply_kPa * 1e3,
            gamma=self.gamma,
            gas_constant=self.R_J_per_kgK,
            temperature=self.T_K,
            pulley_radius=self.pulley_radius_mm * 1e-3,
            valve_area=self.valve_area_mm2 * 1e-6,
            link2=self.link2_mm * 1e-3,
            link3=self.link3_mm * 1e-3,
            theta1_limit=math.radians(self.theta1_limit_deg),
            payload=self.payload_kg,
        )


_PRESSURE_UNITS = ("kPa", "Pa", "bar", "MPa")

#: the arm's log signals: the valve command, the angle and the two muscle pressures
ARM_LOG_SIGNALS = ("command", "theta1", "p_left", "p_right")


def _arm_signals(cfg) -> tuple[str, ...]:
    """Report names of the outputs theta1, p_a, p_b under the config's muscle mapping."""
    return ("theta1", "p_left", "p_right") if cfg.muscles.left == "a" else ("theta1", "p_right", "p_left")


def _arm_log_signals(cfg, model, outputs_optional):
    return ARM_LOG_SIGNALS, ()


def _arm_experiment(cfg, exp, log, model):
    """Inputs (command, theta2 from the log or the experiment's configuration, no load) and
    measured (theta1, p_a, p_b) of one log; a pressure more than half an atmosphere above the
    supply is refused (most likely absolute values declared gauge, which read one atmosphere
    high; a muscle squeezed by its antagonist while its valve is nearly closed may rise a
    little above the supply, and pamid's own model does)."""
    from pamid.errors import LogError

    fmt = exp.format or cfg.log_format
    margin = 0.5 * model.p_atm
    for sig in ("p_left", "p_right"):
        p = log[sig]
        k = int(np.argmax(p))
        if p[k] > model.p_supply + margin:
            sc = fmt.signals[sig]
            raise LogError(
                f"pressure {p[k] / 1e3:.1f} kPa absolute is above the supply pressure {model.p_supply / 1e3:g} kPa",
                where=f"{log.path}, column {sc.column!r}, time {log.time[k]:g} s",
                hint=f"likely absolute values declared as gauge: check signals.{sig}.reference "
                "(or constants.p_supply_kPa)",
            )
    t_len = log.n_samples
    inputs = np.zeros((t_len, 3))
    inputs[:, 0] = log["command"]
    inputs[:, 1] = log["theta2"] if "theta2" in log.signals else exp.theta2_rad
    left, right = cfg.muscles.left, cfg.muscles.right
    press = {left: log["p_left"], right: log["p_right"]}
    measured = np.column_stack([log["theta1"], press["a"], press["b"]])
    return inputs, measured, np.ones(3, dtype=bool)


class MusclesConfig(BaseModel):
    """Which model muscle each logged pressure belongs to (right = the other one)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    left: Literal["a", "b"] = Field("a", description="muscle of p_left ('a' lengthens with theta1)")

    @property
    def right(self) -> str:
        return "b" if self.left == "a" else "a"


def _parse_configuration(v):
    """A log's configuration: 'short', 'long' or theta2 in deg in [0, 180]."""
    from pamid.errors import shown

    if isinstance(v, str) and v.strip().lower() in ("short", "long"):
        return v.strip().lower()
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        try:
            angle = float(v)
        except OverflowError:  # an integer beyond a float's range
            angle = math.inf
        if math.isfinite(angle) and 0 <= angle <= 180:
            return angle
    raise ValueError(
        f"configuration must be 'short' (theta2 = 0), 'long' (theta2 = 180 deg) or a theta2 "
        f"angle in deg between 0 and 180, got {shown(v)}"
    )


class ArmLogKeys(BaseModel):
    """What the arm adds to an experiment of an identify config and a log of a synth config:
    its configuration (theta2 held during the log)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    configuration: Literal["short", "long"] | float = Field(
        "short", description="'short' (theta2 = 0), 'long' (theta2 = 180 deg) or theta2 in deg"
    )

    _configuration = field_validator("configuration", mode="before")(
        classmethod(lambda cls, v: _parse_configuration(v))
    )

    @property
    def theta2_rad(self) -> float:
        """theta2 of the configuration (rad)."""
        if self.configuration == "short":
            return 0.0
        if self.configuration == "long":
            return math.pi
        return math.radians(float(self.configuration))


class ArmIdentifyKeys(BaseModel):
    """What the arm adds to an identify config: the muscle of each logged pressure."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    muscles: MusclesConfig = MusclesConfig()


class ArmSynthKeys(ArmIdentifyKeys):
    """What the arm adds to a synth config: the muscles, and their pressures at the start."""

    initial_pressure_kPa: tuple[float, float] = Field((300.0, 300.0), description="absolute, muscles a and b")


#: the arm's keys in the sections of the identify and synth configs
ARM_EXTENSIONS = {
    "identify": ArmIdentifyKeys,
    "identify.experiments": ArmLogKeys,
    "synth": ArmSynthKeys,
    "synth.logs": ArmLogKeys,
}


#: the arm's identification RK4 step (ms) when a config gives none: plants inside Table 4's
#: ranges with fast pressure dynamics (a large Cf, small muscles) are unstable at 5 ms
#: (docs/model.md section 11)
ARM_STEP_MS = 2.5


def _descriptor():
    from pamid.models.descriptor import ModelDescriptor

    return ModelDescriptor(
        name="pam-arm",
        model_class=ArmModel,
        constants=ArmConstants,
        summary="the paper's PAM arm: two antagonistic muscles on one proportional flow valve",
        report_units={"theta1": ("deg", "rad"), "p_left": _PRESSURE_UNITS, "p_right": _PRESSURE_UNITS},
        default_format={
            "time": {"column": "time_s", "unit": "s"},
            "signals": {
                "command": {"column": "command", "unit": "1", "hold": "zoh"},
                "theta1": {"column": "theta1_deg", "unit": "deg"},
                "p_left": {"column": "p_left_kPa", "unit": "kPa", "reference": "absolute"},
                "p_right": {"column": "p_right_kPa", "unit": "kPa", "reference": "absolute"},
            },
        },
        reference_label="paper (Table 4)",
        signals=_arm_signals,
        log_signals=_arm_log_signals,
        experiment=_arm_experiment,
        default_step_ms=ARM_STEP_MS,
        extensions=ARM_EXTENSIONS,
    )


DESCRIPTOR = _descriptor()
