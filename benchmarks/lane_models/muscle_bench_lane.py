"""The muscle bench of examples/muscle-bench written by hand in lane form: the reference
that benchmarks/equations.py times the generated kernels of examples/muscle-bench/model.py
against (the same equations, the protocol of ``pamid.models.base``).

One McKibben muscle lifting a mass, fed by a proportional pressure regulator.

The classic test bench of Chou & Hannaford (1996), "Measurement and modeling of McKibben
pneumatic artificial muscles", IEEE Trans. Robotics and Automation 12(1): the muscle hangs
from a frame, a mass ``m`` hangs from the muscle, and a proportional pressure regulator
fills it. Written as a pamid model (the protocol of ``pamid.models.base``), for
``model: {python: model.py:MuscleBench}`` in a config. SI inside::

    x       contraction of the muscle from its rest length L0 = height of the mass
            above its rest position (m, > 0 when the muscle shortens and lifts the mass)
    L       = L0 - x, the muscle's length (m)
    p'      = (p_cmd - p) / tau                       regulator: a first-order lag (Pa/s)
    F       = max(p - p_atm, 0) max(3 L^2 - b^2, 0) / (4 pi n^2)
              Chou-Hannaford's static force (N) of a braid of threads of length b (m)
              wound n turns round the muscle (the same law as pi D0^2 / 4 dp (3 cos^2 a - 1)
              with cos a = L / b, D0 = b / (n pi)); no force at L <= b / sqrt(3)
    F_stop  = k_stop max(-x, 0)                       a stiff support under the mass at x = 0
    m v'    = F + F_stop - m g - c v - Fc tanh(v / v_c)
              gravity lengthens the muscle; viscous (c) and Coulomb (Fc) friction of the
              braid, the Coulomb term smoothed over v_c

States ``x`` (m), ``v`` (m/s), ``p`` (Pa, absolute); input ``p_cmd`` (Pa, absolute: pamid
converts gauge columns of a log to absolute pressure); outputs ``x`` and ``p``, both
measured.

Only n^2 m, c / m, Fc / m, b and tau change the motion (divide the force balance by m: the
muscle's force scales as 1 / n^2, gravity as m), so m and n cannot both be identified from
a log: weigh the mass and fix ``m`` in the identify config (or fix ``n`` and fit ``m``).

Identifiable parameters (user units): ``m`` (kg), ``c`` (N s/m), ``Fc`` (N), ``tau`` (s),
``b`` (mm), ``n`` (turns). Fixed constants are the dataclass fields, given in a config's
``constants:`` under their own names, in the units their names carry: ``L0_mm`` (rest
length), ``p_atm_kPa``, ``g_m_s2``, ``k_stop_N_mm`` (stiffness of the support) and
``v_coulomb_mm_s`` (smoothing of the Coulomb friction). A candidate whose braid could not
reach the rest length (b <= L0) or would hold no force there (b >= sqrt(3) L0) is invalid;
a state with the muscle longer than its threads (L > b) or of no length (L <= 0) fails
the check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pamid.models.base import Model, Param, ParamSpec, as_population, kernel
from pamid.models.ops import maximum

# rows of the packed constants c (K, N): the parameters (SI) first, then derived numbers
M, CV, FC, TAU, B, NT = range(6)
INV_M, INV_TAU, AREA_K, B2, L0, PATM, G, KSTOP, VC = range(6, 15)
N_CONSTS = 15


@kernel
def bench_derivative(x, u, c, dx, w):
    """Lane ``w`` of (x', v', p') in m/s, m/s^2, Pa/s."""
    pos = x[0, w]
    vel = x[1, w]
    p = x[2, w]
    length = c[L0, w] - pos
    force = maximum(p - c[PATM, w], 0.0) * maximum(3.0 * length * length - c[B2, w], 0.0) * c[AREA_K, w]
    stop = c[KSTOP, w] * maximum(-pos, 0.0)
    friction = c[CV, w] * vel + c[FC, w] * np.tanh(vel / c[VC, w])
    dx[0, w] = vel
    dx[1, w] = (force + stop - friction) * c[INV_M, w] - c[G, w]
    dx[2, w] = (u[0, w] - p) * c[INV_TAU, w]


@kernel
def bench_output(x, c, y, w):
    """Measured: the contraction x (m) and the muscle's pressure p (Pa, absolute)."""
    y[0, w] = x[0, w]
    y[1, w] = x[2, w]


@kernel
def bench_check(x, c, w):
    """Finite state, the muscle's length between 0 and its threads' length b, p > 0."""
    length = c[L0, w] - x[0, w]
    return (
        np.isfinite(x[0, w])
        & np.isfinite(x[1, w])
        & np.isfinite(x[2, w])
        & (length > 0.0)
        & (length * length < c[B2, w])
        & (x[2, w] > 0.0)
    )


@dataclass(frozen=True)
class MuscleBench(Model):
    """A McKibben muscle lifting a mass through a pressure regulator (Chou & Hannaford 1996).

    Parameters
    ----------
    L0_mm : float
        Rest length of the muscle (mm): its length with the mass on the support (x = 0).
    p_atm_kPa : float
        Atmospheric pressure (kPa).
    g_m_s2 : float
        Gravity (m/s^2).
    k_stop_N_mm : float
        Stiffness of the support under the mass at x = 0 (N/mm).
    v_coulomb_mm_s : float
        Velocity (mm/s) over which the Coulomb friction Fc tanh(v / v_c) reaches its level.
    """

    L0_mm: float = 200.0
    p_atm_kPa: float = 101.3
    g_m_s2: float = 9.81
    k_stop_N_mm: float = 100.0
    v_coulomb_mm_s: float = 5.0

    name = "muscle-bench"
    states = ("x", "v", "p")
    inputs = ("p_cmd",)
    outputs = ("x", "p")
    quantities = {"p_cmd": "pressure", "x": "length", "p": "pressure"}
    report_units = {"x": "mm", "p": "kPa"}
    derivative = staticmethod(bench_derivative)
    output = staticmethod(bench_output)
    check = staticmethod(bench_check)

    @property
    def p_atm(self) -> float:
        """Atmospheric pressure (Pa); pamid's log loader adds it to gauge columns."""
        return self.p_atm_kPa * 1e3

    @property
    def L0(self) -> float:
        """Rest length (m)."""
        return self.L0_mm * 1e-3

    @property
    def params(self) -> ParamSpec:
        """The parameters; b's range follows the rest length: L0 < b < sqrt(3) L0 is needed for
        the muscle to pull at x = 0, and [1.01, 1.4] L0 is a braid angle of 8 to 44 deg there."""
        l0 = self.L0_mm
        return ParamSpec(
            (
                Param("m", "kg", 1.0, "kg", 5.0, 0.1, 50.0, "moving mass (weigh it: m and n are confounded)"),
                Param("c", "N s/m", 1.0, "N s/m", 20.0, 0.0, 300.0, "viscous friction"),
                Param("Fc", "N", 1.0, "N", 2.0, 0.0, 30.0, "Coulomb friction of the braid"),
                Param("tau", "s", 1.0, "s", 0.05, 0.005, 0.5, "time constant of the pressure regulator"),
                Param(
                    "b",
                    "mm",
                    1e-3,
                    "m",
                    round(l0 / math.cos(math.radians(20.0)), 1),
                    round(1.01 * l0, 1),
                    round(1.4 * l0, 1),
                    "length of a braid thread",
                ),
                Param("n", "turns", 1.0, "-", 2.0, 0.5, 6.0, "turns of a braid thread round the muscle"),
            )
        )

    def pack(self, theta_si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constants ``(15, N)``: the parameters (SI), 1 / m, 1 / tau, 1 / (4 pi n^2), b^2 and
        the fixed constants; valid: finite, m > 0, c >= 0, Fc >= 0, tau > 0, n > 0 and
        L0 < b < sqrt(3) L0."""
        th = as_population(theta_si, 6)
        l0 = self.L0
        valid = (
            np.all(np.isfinite(th), axis=1)
            & (th[:, M] > 0)
            & (th[:, CV] >= 0)
            & (th[:, FC] >= 0)
            & (th[:, TAU] > 0)
            & (th[:, NT] > 0)
            & (th[:, B] > l0)
            & (th[:, B] < math.sqrt(3.0) * l0)
        )
        spec = self.params
        safe = np.where(valid[:, None], th, spec.to_si(spec.defaults)[None, :])
        c = np.empty((N_CONSTS, th.shape[0]))
        c[:6] = safe.T
        c[INV_M] = 1.0 / safe[:, M]
        c[INV_TAU] = 1.0 / safe[:, TAU]
        c[AREA_K] = 1.0 / (4.0 * math.pi * safe[:, NT] ** 2)
        c[B2] = safe[:, B] ** 2
        c[L0] = l0
        c[PATM] = self.p_atm
        c[G] = self.g_m_s2
        c[KSTOP] = self.k_stop_N_mm * 1e3
        c[VC] = self.v_coulomb_mm_s * 1e-3
        return np.ascontiguousarray(c), valid

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """x from the measured x, v from its slope (0 unless the config asks), p from the
        measured p. Where no x is given (a synth run without ``initial: {x: ...}``) the mass
        starts at rest in its static equilibrium at that pressure, on the support if the
        muscle cannot lift it; where no p is given, p starts at the first command."""
        n = c.shape[1]
        x0 = np.empty((3, n))
        p0 = float(y0.get("p", y0.get("p_cmd", self.p_atm)))
        x0[2] = p0
        x0[1] = dy0.get("x", 0.0)
        if "x" in y0:
            x0[0] = y0["x"]
            return x0
        dp = max(p0 - self.p_atm, 0.0)
        weight = c[M] * c[G]
        with np.errstate(divide="ignore", invalid="ignore"):
            length = np.sqrt((weight / (c[AREA_K] * dp) + c[B2]) / 3.0) if dp > 0 else np.full(n, np.inf)
        lifted = c[L0] - length
        at_l0 = dp * (3.0 * c[L0] ** 2 - c[B2]) * c[AREA_K]
        x0[0] = np.where(lifted > 0, lifted, -np.maximum(weight - at_l0, 0.0) / c[KSTOP])
        return x0
