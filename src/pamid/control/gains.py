"""Gain sets of each controller type: names, units, paper defaults, tuning bounds.

:data:`CONTROLLERS` are the arm's (the valve command in [-1, 1]); another plant's
controllers come with its closed-loop adapter (:mod:`pamid.control.adapter`), the same
:class:`ControllerSpec` with its own defaults and bounds.

The loop kernels take gains in internal units; :func:`to_internal` converts a population
of user gains ``(N, G)`` (e.g. standard-form PID) to the law's ``(G', N)`` array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pamid.control import laws
from pamid.errors import ConfigError

__all__ = ["ControllerSpec", "CONTROLLERS", "spec_for", "default_values", "to_internal"]


@dataclass(frozen=True)
class ControllerSpec:
    """A controller type: its gains (name, unit, default, tuning bounds) and its law."""

    name: str
    gains: tuple[str, ...]
    units: tuple[str, ...]
    defaults: tuple[float, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    law: object


CONTROLLERS = {
    # Table 5 of the paper: gains and GA ranges
    "hosmc": ControllerSpec(
        "hosmc",
        ("lambda", "G", "phi"),
        ("1/s", "rad/s^3", "rad/s^2"),
        (17.6953, 384.302, 776.93),
        (0.0, 0.0, 0.0),
        (100.0, 10000.0, 10000.0),
        laws.hosmc,
    ),
    "smc2": ControllerSpec(
        "smc2",
        ("C1", "C2", "G", "phi"),
        ("1/s", "1/s^2", "rad/s^3", "rad/s^2"),
        (50.0, 900.0, 400.0, 800.0),
        (0.0, 0.0, 0.0, 0.0),
        (200.0, 10000.0, 10000.0, 10000.0),
        laws.smc2,
    ),
    "tsmc": ControllerSpec(
        "tsmc",
        ("alpha1", "alpha2", "beta1", "beta2", "phi", "G"),
        ("-", "-", "rad^(1-1/alpha1)/s^2", "rad^(1-alpha2)/s^(2-alpha2)", "rad/s^2", "rad/s^3"),
        (1.5, 0.8, 900.0, 50.0, 800.0, 400.0),
        (1.0, 0.5, 0.0, 0.0, 0.0, 0.0),
        (3.0, 1.0, 10000.0, 200.0, 10000.0, 10000.0),
        laws.tsmc,
    ),
    # PID in parallel form, valve units per rad of error (scaled by pi/180 for an error in
    # deg); the standard form converts to it. The defaults are a stable loop on the paper
    # plant (the one that makes data/); the bounds keep the search among stable loops.
    "pid": ControllerSpec(
        "pid",
        ("kp", "ki", "kd", "tf"),
        ("1/rad", "1/(rad s)", "s/rad", "s"),
        (0.2, 0.4, 0.0, 0.01),
        (0.0, 0.0, 0.0, 0.001),
        (1.0, 5.0, 0.1, 0.1),
        laws.pid,
    ),
    "pid-standard": ControllerSpec(
        "pid-standard",
        ("Kc", "Ti", "Td", "N"),
        ("1/rad", "s", "s", "-"),
        (0.2, 0.5, 0.0, 10.0),
        (0.0, 0.01, 0.0, 2.0),
        (1.0, 100.0, 0.5, 100.0),
        laws.pid,
    ),
}


def spec_for(kind: str, controllers=None) -> ControllerSpec:
    """The :class:`ControllerSpec` of ``kind`` among ``controllers`` (a plant adapter's; default:
    the arm's :data:`CONTROLLERS`); ConfigError listing the known ones."""
    controllers = CONTROLLERS if controllers is None else controllers
    try:
        return controllers[kind]
    except KeyError:
        raise ConfigError(
            f"unknown controller type {kind!r}", where="controller.type", hint=f"use one of {', '.join(controllers)}"
        ) from None


def default_values(spec: ControllerSpec, error_unit: str = "rad"):
    """``(defaults, lower, upper)`` arrays in the user's units: PID gains per deg of error
    are the per-rad values times pi/180 (the standard form's Kc likewise)."""
    d, lo, hi = (np.array(v, dtype=float) for v in (spec.defaults, spec.lower, spec.upper))
    if spec.name in ("pid", "pid-standard") and error_unit == "deg":
        scale = np.array([math.pi / 180.0] * 3 + [1.0]) if spec.name == "pid" else np.array([math.pi / 180.0, 1, 1, 1])
        d, lo, hi = d * scale, lo * scale, hi * scale
    return d, lo, hi


def to_internal(spec: ControllerSpec, values: np.ndarray, error_unit: str = "rad") -> np.ndarray:
    """User gains ``(N, G)`` to the law's internal array ``(G', N)`` (C-contiguous).

    PID laws get a fifth row, the error scale (1 for rad, 180/pi for deg, 1 / factor to SI
    for another unit: 1000 for mm); the standard
    form Kc (e + 1/Ti int e + Td de/dt), derivative filter Td/N, becomes kp = Kc,
    ki = Kc/Ti, kd = Kc Td, tf = Td/N.
    """
    v = np.atleast_2d(np.asarray(values, dtype=float))
    if spec.name == "pid-standard":
        kc, ti, td, nf = v.T
        v = np.stack([kc, kc / ti, kc * td, np.where(td > 0, td / nf, 0.0)], axis=1)
    if spec.name in ("pid", "pid-standard"):
        if error_unit in ("rad", "deg"):
            scale = 180.0 / math.pi if error_unit == "deg" else 1.0
        else:
            from pamid.io.units import to_si

            scale = 1.0 / float(to_si([1.0], error_unit)[0])
        v = np.concatenate([v, np.full((v.shape[0], 1), scale)], axis=1)
    return np.ascontiguousarray(v.T)
