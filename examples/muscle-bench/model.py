"""One McKibben muscle lifting a mass through a pressure regulator (Chou & Hannaford 1996,
IEEE Trans. Robotics and Automation 12(1)), for ``model: {python: model.py:MuscleBench}``.

States: x, the muscle's contraction from its rest length L0 (m, = the mass's height above
the support), v = x' (m/s), p (Pa absolute); input p_cmd (Pa absolute); outputs x and p. SI::

    p'    = (p_cmd - p) / tau                                    regulator lag
    F     = max(p - p_atm, 0) max(3 (L0 - x)^2 - b^2, 0) / (4 pi n^2)   braid of b, n turns
    m v'  = F + k_stop max(-x, 0) - m g - c v - Fc tanh(v / v_c)  support, friction

Only n^2 m, c/m, Fc/m, b and tau shape the motion: weigh m and fix it in the identify config.
Valid: L0 < b < sqrt(3) L0; a state with L0 - x outside (0, b) or p <= 0 is unstable."""

from dataclasses import dataclass

import numpy as np

from pamid.models.base import NON_NEGATIVE, POSITIVE, Param
from pamid.models.equations import Equations
from pamid.models.ops import maximum


@dataclass(frozen=True)
class MuscleBench(Equations):
    """A McKibben muscle lifting a mass through a pressure regulator (Chou & Hannaford 1996)."""

    L0_mm: float = 200.0  #: rest length (mm)
    p_atm_kPa: float = 101.3  #: atmospheric pressure (kPa)
    g_m_s2: float = 9.81  #: gravity (m/s^2)
    k_stop_N_mm: float = 100.0  #: stiffness of the support under the mass (N/mm)
    v_coulomb_mm_s: float = 5.0  #: velocity over which the Coulomb friction sets in (mm/s)

    name = "muscle-bench"
    states, inputs, outputs = ("x", "v", "p"), ("p_cmd",), ("x", "p")
    rates = {"v": "x"}  # v starts at the measured rate of x
    quantities = {"p_cmd": "pressure", "x": "length", "p": "pressure"}
    report_units = {"x": "mm", "p": "kPa"}
    parameters = (
        Param("m", "kg", 1.0, "kg", 5.0, 0.1, 50.0, "moving mass (weigh it)", **POSITIVE),
        Param("c", "N s/m", 1.0, "N s/m", 20.0, 0.0, 300.0, "viscous friction", **NON_NEGATIVE),
        Param("Fc", "N", 1.0, "N", 2.0, 0.0, 30.0, "Coulomb friction of the braid", **NON_NEGATIVE),
        Param("tau", "s", 1.0, "s", 0.05, 0.005, 0.5, "regulator time constant", **POSITIVE),
        Param("b", "mm", 1e-3, "m", 212.8, 202.0, 280.0, "length of a braid thread", **POSITIVE),
        Param("n", "turns", 1.0, "-", 2.0, 0.5, 6.0, "turns of a thread round the muscle", **POSITIVE),
    )

    def derived(self, p):
        return {"L0": p.L0_mm * 1e-3, "p_atm": p.p_atm_kPa * 1e3, "k_stop": p.k_stop_N_mm * 1e3,
                "v_c": p.v_coulomb_mm_s * 1e-3, "area_k": 1.0 / (4.0 * np.pi * p.n**2), "b2": p.b**2}

    def valid(self, p):
        return (p.b > p.L0) & (p.b < np.sqrt(3.0) * p.L0)

    @staticmethod
    def rhs(x, u, p):
        length = p.L0 - x.x
        force = maximum(x.p - p.p_atm, 0.0) * maximum(3.0 * length * length - p.b2, 0.0) * p.area_k
        friction = p.c * x.v + p.Fc * np.tanh(x.v / p.v_c)
        return (x.v, (force + p.k_stop * maximum(-x.x, 0.0) - friction) / p.m - p.g_m_s2, (u.p_cmd - x.p) / p.tau)

    @staticmethod
    def output(x, u, p):
        return (x.x, x.p)

    @staticmethod
    def check(x, u, p):
        length = p.L0 - x.x
        return np.isfinite(x.x) & np.isfinite(x.v) & (length > 0.0) & (length * length < p.b2) & (x.p > 0.0)

    def start(self, y0, dy0, p):
        """Without a measured x (a synth run): at rest in the static equilibrium, on the support
        if the muscle cannot lift the mass; p from the first command where it is not measured."""
        pr = y0.get("p", y0["p_cmd"])
        if "x" in y0:
            return {"p": pr}
        with np.errstate(divide="ignore", invalid="ignore"):
            dp, weight = np.maximum(pr - p.p_atm, 0.0), p.m * p.g_m_s2
            lifted = p.L0 - np.sqrt((weight / (p.area_k * dp) + p.b2) / 3.0)
        at_rest = dp * (3.0 * p.L0**2 - p.b2) * p.area_k
        return {"p": pr, "x": np.where(lifted > 0, lifted, -np.maximum(weight - at_rest, 0.0) / p.k_stop)}
