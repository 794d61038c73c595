"""Unit conversion at the boundary: everything inside pamid is SI.

Logs and reports speak the user's units (degrees, kPa gauge, milliseconds, volts);
the models, the simulator and the optimiser only ever see SI values (rad, Pa
absolute, s, m). This module is the one place where the two meet.

A unit is a case-sensitive string (``"kPa"``, not ``"kpa"``). Each unit belongs to
one quantity and has a factor to SI: ``value_SI = value * factor``. Pressures also
have a *reference*: ``"absolute"`` values are used as they are, ``"gauge"`` values
get the atmospheric pressure ``p_atm`` (Pa) added after the conversion.

>>> to_si([90.0], "deg")
array([1.57079633])
>>> to_si([200.0], "kPa", reference="gauge", p_atm=101_300.0)
array([301300.])
>>> from_si(to_si([1.5], "bar"), "bar")
array([1.5])
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from pamid.errors import LogError, shown

__all__ = [
    "QUANTITIES",
    "ALIASES",
    "Reference",
    "accepted_units",
    "canonical_unit",
    "factor",
    "from_si",
    "is_unit",
    "quantity_of",
    "si_unit",
    "to_si",
]

Reference = Literal["absolute", "gauge"]

#: quantity -> {unit: factor to SI}. The first unit of each quantity is its SI unit.
QUANTITIES: dict[str, dict[str, float]] = {
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "pressure": {
        "Pa": 1.0,
        "kPa": 1.0e3,
        "bar": 1.0e5,
        "MPa": 1.0e6,
        "psi": 6894.757293168361,  # 1 lbf/in^2
    },
    "time": {"s": 1.0, "ms": 1.0e-3},
    "length": {"m": 1.0, "mm": 1.0e-3},
    "level": {"m": 1.0, "mm": 1.0e-3},  # liquid level (tanks); same units as length
    "voltage": {"V": 1.0},
    "dimensionless": {"1": 1.0},
}

#: spelled-out names accepted for a few units (exact, case-sensitive).
ALIASES: dict[str, str] = {
    "degree": "deg",
    "degrees": "deg",
    "radian": "rad",
    "radians": "rad",
}

# unit -> quantity it belongs to first (so "m" is a length; "level" shares it).
_QUANTITY_OF: dict[str, str] = {}
for _q, _units in QUANTITIES.items():
    for _u in _units:
        _QUANTITY_OF.setdefault(_u, _q)

_REFERENCES = ("absolute", "gauge")


def _all_units_text() -> str:
    parts = [f"{q}: {', '.join(repr(u) for u in units)}" for q, units in QUANTITIES.items() if q != "level"]
    return "; ".join(parts)


def canonical_unit(unit: str) -> str:
    """The registry name of ``unit`` (resolves aliases such as ``"degree"``).

    Raises
    ------
    LogError
        If the unit is unknown; the message lists every accepted unit.
    """
    if not isinstance(unit, str):
        raise LogError(
            f"unit must be a string, got {shown(unit)} ({type(unit).__name__})",
            hint=f"use one of {_all_units_text()}; write the dimensionless unit as the string '1'",
        )
    name = ALIASES.get(unit, unit)
    if name not in _QUANTITY_OF:
        raise LogError(
            f"unknown unit {shown(unit)}",
            hint=f"units are case-sensitive; use one of {_all_units_text()}",
        )
    return name


def is_unit(unit: object) -> bool:
    """True if ``unit`` is an accepted unit string (or alias)."""
    return isinstance(unit, str) and ALIASES.get(unit, unit) in _QUANTITY_OF


def quantity_of(unit: str) -> str:
    """The quantity of a unit: ``"angle"``, ``"pressure"``, ``"time"``, ``"length"``,
    ``"voltage"`` or ``"dimensionless"`` (``"m"`` reports ``"length"``)."""
    return _QUANTITY_OF[canonical_unit(unit)]


def accepted_units(quantity: str | None = None) -> list[str]:
    """The accepted unit names of one quantity, or of all quantities."""
    if quantity is None:
        return list(_QUANTITY_OF)
    if quantity not in QUANTITIES:
        raise LogError(
            f"unknown quantity {shown(quantity)}",
            hint=f"use one of {', '.join(repr(q) for q in QUANTITIES)}",
        )
    return list(QUANTITIES[quantity])


def si_unit(quantity: str) -> str:
    """The SI unit pamid uses inside for ``quantity`` (``"rad"``, ``"Pa"``, ...)."""
    return accepted_units(quantity)[0]


def _check_quantity(name: str, unit: str, quantity: str | None) -> str:
    if quantity is None:
        return _QUANTITY_OF[name]
    units = accepted_units(quantity)
    if name not in units:
        raise LogError(
            f"unit {shown(unit)} is not a unit of {quantity}",
            hint=f"accepted units of {quantity}: {', '.join(repr(u) for u in units)}",
        )
    return quantity


def factor(unit: str, quantity: str | None = None) -> float:
    """The factor from ``unit`` to SI (``to_si(x, unit) == x * factor(unit)`` for
    absolute values)."""
    name = canonical_unit(unit)
    q = _check_quantity(name, unit, quantity)
    return QUANTITIES[q][name]


def _offset(quantity: str, unit: str, reference: str | None, p_atm: float | None) -> float:
    if reference is None or reference == "absolute":
        if reference is not None and quantity != "pressure":
            raise LogError(
                f"reference {shown(reference)} given for unit {shown(unit)}, which is not a pressure",
                hint="'reference' applies to pressure units only; remove it",
            )
        return 0.0
    if reference != "gauge":
        raise LogError(
            f"unknown pressure reference {shown(reference)}",
            hint=f"use one of {', '.join(repr(r) for r in _REFERENCES)}",
        )
    if quantity != "pressure":
        raise LogError(
            f"reference 'gauge' given for unit {shown(unit)}, which is not a pressure",
            hint="'reference' applies to pressure units only; remove it",
        )
    if p_atm is None or not np.isfinite(p_atm) or p_atm <= 0:
        raise LogError(
            f"gauge pressure needs a positive atmospheric pressure p_atm in Pa, got {shown(p_atm)}",
            hint="pass p_atm, e.g. 101300.0",
        )
    return float(p_atm)


def to_si(
    values: ArrayLike,
    unit: str,
    quantity: str | None = None,
    *,
    reference: Reference | None = None,
    p_atm: float | None = None,
) -> np.ndarray:
    """Convert ``values`` given in ``unit`` to SI (a new float array).

    Parameters
    ----------
    values : array_like
        Values in ``unit``.
    unit : str
        One of :func:`accepted_units`.
    quantity : str, optional
        If given, ``unit`` must be a unit of this quantity (e.g. ``"angle"``).
    reference : {"absolute", "gauge"}, optional
        Pressures only: ``"gauge"`` adds ``p_atm`` after the conversion, so the
        result is an absolute pressure in Pa.
    p_atm : float, optional
        Atmospheric pressure in Pa, needed for ``reference="gauge"``.
    """
    name = canonical_unit(unit)
    q = _check_quantity(name, unit, quantity)
    offset = _offset(q, unit, reference, p_atm)
    out = np.array(values, dtype=float) * QUANTITIES[q][name]
    if offset:
        out = out + offset
    return out


def from_si(
    values: ArrayLike,
    unit: str,
    quantity: str | None = None,
    *,
    reference: Reference | None = None,
    p_atm: float | None = None,
) -> np.ndarray:
    """Convert SI ``values`` to ``unit`` (the inverse of :func:`to_si`).

    With ``reference="gauge"`` the SI values are absolute pressures; ``p_atm`` is
    subtracted before the conversion.
    """
    name = canonical_unit(unit)
    q = _check_quantity(name, unit, quantity)
    offset = _offset(q, unit, reference, p_atm)
    out = np.array(values, dtype=float)
    if offset:
        out = out - offset
    return out / QUANTITIES[q][name]
