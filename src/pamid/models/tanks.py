"""The cascaded tanks benchmark (Schoukens, Mattsson, Wigren, Noel 2016) as a pamid model.

A pump (input ``u``, V) fills an upper tank that drains through an opening into a lower
tank, which drains to a reservoir (Torricelli outflows). Levels are in the sensor's volt
scale. The grey-box extensions of shared/data/cascaded-tanks/README.md are included: the
upper tank overflows at level ``h1`` (a share ``k5`` of the overflow reaches the lower
tank), the lower tank saturates at ``h2``, the sensor has a gain and an offset, and the
unknown initial levels are parameters::

    q_in  = k4 u,  q_1 = k1 sqrt(x1),  overflow = max(q_in - q_1, 0) if x1 >= h1 else 0
    x1'   = q_in - q_1 - overflow
    x2'   = k2 sqrt(x1) + k5 overflow - k3 sqrt(x2)   (not above h2: inflow beyond it is lost)
    y     = gain x2 + offset

States ``(x1, x2)`` [V], input ``u`` [V], output ``y`` [V], time in s. It plugs into the
same simulator, fitness and GA as the arm (the model interface of :mod:`pamid.models.base`).

Two options (``constants:`` of a config) relax the textbook physics, each with parameters of
its own (:class:`TanksOptionsModel`):

- ``outflow: power``: the outflows follow a power of the level instead of Torricelli's
  square root, ``q_1 = k1 x1^a1``, ``k2 x1^a1`` and ``k3 x2^a3`` (exponents ``a1``, ``a3``;
  0.5 is Torricelli's law, 1 a laminar outlet);
- ``pump: threshold``: the pump delivers nothing below a voltage ``u0``,
  ``q_in = k4 max(u - u0, 0)``.

Both are grey-box freedoms, not a claim about the rig's hydraulics. On the benchmark's
estimation record the power outflows lower the error of a fit from scratch from 0.26 V to
0.17-0.18 V (five seeds) and, fitted on the record's first half, the error on its second
half from 0.45 to 0.245 V; the pump threshold adds nothing measurable to them
(docs/validation.md section 2).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from pamid.errors import ModelError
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
from pamid.models.ops import maximum, where
from pamid.models.vmath import vexp, vlog

__all__ = ["TanksModel", "TanksOptionsModel", "TANKS_PARAMS", "tanks_option_params"]

TANKS_PARAMS = ParamSpec(
    (
        Param("k1", "V^0.5/s", 1.0, "V^0.5/s", 0.05, 0.001, 0.5, "upper tank outflow coefficient", **NON_NEGATIVE),
        Param(
            "k2",
            "V^0.5/s",
            1.0,
            "V^0.5/s",
            0.05,
            0.001,
            0.5,
            "inflow of the lower tank from the upper one",
            **NON_NEGATIVE,
        ),
        Param("k3", "V^0.5/s", 1.0, "V^0.5/s", 0.05, 0.001, 0.5, "lower tank outflow coefficient", **NON_NEGATIVE),
        Param("k4", "1/s", 1.0, "1/s", 0.05, 0.001, 0.5, "pump gain", **NON_NEGATIVE),
        Param(
            "k5",
            "-",
            1.0,
            "-",
            0.5,
            0.0,
            1.0,
            "share of the upper tank's overflow reaching the lower tank",
            **NON_NEGATIVE,
            maximum=1.0,
        ),
        Param("h1", "V", 1.0, "V", 10.0, 2.0, 20.0, "upper tank level at which it overflows", **POSITIVE),
        Param("h2", "V", 1.0, "V", 10.0, 2.0, 20.0, "lower tank level at which it saturates", **POSITIVE),
        Param("gain", "-", 1.0, "-", 1.0, 0.5, 2.0, "sensor gain"),
        Param("offset", "V", 1.0, "V", 0.0, -3.0, 3.0, "sensor offset"),
        Param("x1_0", "V", 1.0, "V", 5.0, 0.0, 15.0, "initial upper level"),
        Param("x2_0", "V", 1.0, "V", 5.0, 0.0, 15.0, "initial lower level"),
    )
)

#: rows of the packed constants: the parameters themselves, in TANKS_PARAMS' order
TANKS_CONSTANTS = Layout.of("TanksRows", ("K1", "K2", "K3", "K4", "K5", "H1", "H2", "GAIN", "OFFSET", "X10", "X20"))
K1, K2, K3, K4, K5, H1, H2, GAIN, OFFSET, X10, X20 = TANKS_CONSTANTS


@kernel
def _balance(x, c, dx, w, q_in, s1, s2):
    """The levels' rates (V/s) of lane ``w`` from the pump's inflow ``q_in`` and the outflow
    laws ``s1``, ``s2`` of the two levels: the upper tank's overflow at h1 (a share k5 of it
    reaching the lower tank), the lower tank's saturation at h2."""
    net1 = q_in - c[K1, w] * s1
    overflow = where((x[0, w] >= c[H1, w]) & (net1 > 0.0), net1, 0.0)
    dx[0, w] = net1 - overflow
    net2 = c[K2, w] * s1 + c[K5, w] * overflow - c[K3, w] * s2
    dx[1, w] = where((x[1, w] >= c[H2, w]) & (net2 > 0.0), 0.0, net2)


@kernel
def tanks_derivative(x, u, c, dx, w):
    """Lane ``w`` of the levels' rates (V/s)."""
    s1 = np.sqrt(maximum(x[0, w], 0.0))
    s2 = np.sqrt(maximum(x[1, w], 0.0))
    _balance(x, c, dx, w, c[K4, w] * u[0, w], s1, s2)


@kernel
def tanks_output(x, c, y, w):
    """Sensor output y = gain x2 + offset (V)."""
    y[0, w] = c[GAIN, w] * x[1, w] + c[OFFSET, w]


@kernel
def tanks_check(x, c, w):
    """Finite levels, not far below empty."""
    return np.isfinite(x[0, w]) & np.isfinite(x[1, w]) & (x[0, w] > -1.0) & (x[1, w] > -1.0)


@dataclass(frozen=True)
class TanksModel(Model):
    """The cascaded tanks with overflow, saturation and sensor gain/offset (no constants)."""

    name = "cascaded-tanks"
    states = ("x1", "x2")
    inputs = ("u",)
    outputs = ("y",)
    quantities = {"u": "voltage", "y": "voltage"}
    derivative = staticmethod(tanks_derivative)
    output = staticmethod(tanks_output)
    check = staticmethod(tanks_check)

    @property
    def params(self) -> ParamSpec:
        return TANKS_PARAMS

    def pack(self, theta_si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constants ``(11, N)`` (the parameters themselves) and validity: finite, rates >= 0,
        positive tank heights, 0 <= k5 <= 1, non-zero gain."""
        th = as_population(theta_si, len(TANKS_PARAMS))
        valid = (
            np.all(np.isfinite(th), axis=1)
            & np.all(th[:, [K1, K2, K3, K4]] >= 0, axis=1)
            & (th[:, K5] >= 0)
            & (th[:, K5] <= 1)
            & (th[:, H1] > 0)
            & (th[:, H2] > 0)
            & (th[:, GAIN] != 0)
        )
        safe = np.where(valid[:, None], th, TANKS_PARAMS.defaults[None, :])
        return np.ascontiguousarray(safe.T), valid

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """The initial levels are parameters (x1_0, x2_0): the measurement does not set them."""
        return np.ascontiguousarray(c[[X10, X20]])


#: the options' parameters, in this order after TANKS_PARAMS' (user units = SI)
_EXPONENTS = (
    Param(
        "a1",
        "-",
        1.0,
        "-",
        0.5,
        0.05,
        1.0,
        "exponent of the upper tank's outflow (0.5: Torricelli)",
        **POSITIVE,
        maximum=2.0,
    ),
    Param(
        "a3",
        "-",
        1.0,
        "-",
        0.5,
        0.05,
        1.0,
        "exponent of the lower tank's outflow (0.5: Torricelli)",
        **POSITIVE,
        maximum=2.0,
    ),
)
_THRESHOLD = (Param("u0", "V", 1.0, "V", 0.0, -1.0, 3.0, "pump voltage below which it delivers nothing"),)

#: rows of the options model's constants: TANKS_CONSTANTS, then the exponents and the threshold
A1, A3, U0 = 11, 12, 13


def tanks_option_params(outflow: str = "torricelli", pump: str = "linear") -> ParamSpec:
    """The parameters of the tanks with options: TANKS_PARAMS, then ``a1, a3`` with
    ``outflow="power"`` and ``u0`` with ``pump="threshold"``."""
    base = TANKS_PARAMS.params
    if outflow == "power":  # the outflow coefficients' units follow the exponents
        units = {"k1": "V^(1-a1)/s", "k2": "V^(1-a1)/s", "k3": "V^(1-a3)/s"}
        base = tuple(replace(p, unit=units[p.name], si_unit=units[p.name]) if p.name in units else p for p in base)
    extra = (_EXPONENTS if outflow == "power" else ()) + (_THRESHOLD if pump == "threshold" else ())
    return ParamSpec(base + extra)


@kernel
def _level_power(x, a):
    """``x^a`` for a level ``x`` (V) and exponent ``a > 0``: 0 at and below empty, the square
    root itself for ``a = 0.5``; ``a ln x`` is kept within :func:`vexp`'s range (a level of
    1e-300 V with ``a > 1``)."""
    pos = maximum(x, 1e-300)
    return where(x > 0.0, where(a == 0.5, np.sqrt(pos), vexp(maximum(a * vlog(pos), -700.0))), 0.0)


@kernel
def tanks_options_derivative(x, u, c, dx, w):
    """Lane ``w`` of the levels' rates (V/s) with power-law outflows and a pump threshold."""
    s1 = _level_power(x[0, w], c[A1, w])
    s2 = _level_power(x[1, w], c[A3, w])
    _balance(x, c, dx, w, c[K4, w] * maximum(u[0, w] - c[U0, w], 0.0), s1, s2)


@dataclass(frozen=True)
class TanksOptionsModel(TanksModel):
    """The cascaded tanks with the options of ``constants:`` (see the module's docstring).

    Parameters
    ----------
    outflow : {"torricelli", "power"}
        Square-root outflows, or powers ``a1`` (upper tank) and ``a3`` (lower tank) of the
        levels, fitted as parameters.
    pump : {"linear", "threshold"}
        ``q_in = k4 u``, or ``k4 max(u - u0, 0)`` with the threshold ``u0`` (V) a parameter.
    """

    outflow: str = "torricelli"
    pump: str = "linear"
    derivative = staticmethod(tanks_options_derivative)

    def __post_init__(self) -> None:
        if self.outflow not in ("torricelli", "power") or self.pump not in ("linear", "threshold"):
            raise ModelError(
                f"unknown tanks options outflow={self.outflow!r}, pump={self.pump!r}",
                hint="outflow: torricelli or power; pump: linear or threshold",
            )

    @property
    def params(self) -> ParamSpec:
        return tanks_option_params(self.outflow, self.pump)

    def pack(self, theta_si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constants ``(14, N)``: TANKS_PARAMS' rows, then ``a1, a3, u0`` (0.5, 0.5 and 0 when
        the options are off); validity as :meth:`TanksModel.pack`, with exponents in (0, 2]."""
        spec = self.params
        th = as_population(theta_si, len(spec))
        c, valid = TanksModel.pack(self, th[:, : len(TANKS_PARAMS)])
        rows = np.empty((3, th.shape[0]))
        rows[0] = rows[1] = 0.5
        rows[2] = 0.0
        if self.outflow == "power":
            a = th[:, [spec.index("a1"), spec.index("a3")]]
            ok = np.all(np.isfinite(a) & (a > 0) & (a <= 2), axis=1)
            valid = valid & ok
            rows[:2] = np.where(ok[None, :], a.T, 0.5)
        if self.pump == "threshold":
            u0 = th[:, spec.index("u0")]
            ok = np.isfinite(u0)
            valid = valid & ok
            rows[2] = np.where(ok, u0, 0.0)
        return np.ascontiguousarray(np.vstack([c, rows])), valid


#: column forms of the kernels (numpy; tests and references)
tanks_rhs, tanks_column_output, tanks_column_check = column_forms(TanksModel)
tanks_options_rhs = column_forms(TanksOptionsModel)[0]


class TanksConstants(BaseModel):
    """The options of the cascaded tanks (``model: cascaded-tanks``); every number is a
    parameter."""

    model_config = ConfigDict(extra="forbid")

    outflow: Literal["torricelli", "power"] = Field(
        "torricelli",
        description="outflows k sqrt(level) (Torricelli), or k level^a with exponents a1 (upper tank) "
        "and a3 (lower tank) as parameters",
    )
    pump: Literal["linear", "threshold"] = Field(
        "linear", description="pump inflow k4 u, or k4 max(u - u0, 0) with the threshold u0 (V) as a parameter"
    )

    def model(self) -> TanksModel:
        """The tanks model with these options (the textbook one without any)."""
        if self.outflow == "torricelli" and self.pump == "linear":
            return TanksModel()
        return TanksOptionsModel(outflow=self.outflow, pump=self.pump)


def _descriptor():
    from pamid.models.descriptor import ModelDescriptor

    return ModelDescriptor(
        name="cascaded-tanks",
        model_class=TanksModel,
        constants=TanksConstants,
        summary="the cascaded tanks benchmark (Schoukens et al. 2016)",
        report_units={"y": ("V",)},
    )


DESCRIPTOR = _descriptor()
