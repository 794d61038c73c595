"""Reference trajectories with exact derivatives up to the third (jerk).

Every reference returns a jet ``(4, T)``: the value and its first three time derivatives
at the sample instants ``t`` (s), in radians. The circle returns jets for theta1 and
theta2 through the inverse kinematics of docs/model.md section 2.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pamid.control.jets import jacos, jatan2, jmul
from pamid.errors import ConfigError

__all__ = ["sine", "multisine", "step", "from_samples", "circle", "contour_error"]


def sine(t, amplitude: float, frequency: float, offset: float = 0.0, phase: float = 0.0) -> np.ndarray:
    """``offset + amplitude sin(2 pi f t + phase)`` (rad) and its derivatives."""
    t = np.asarray(t, dtype=float)
    w = 2.0 * math.pi * frequency
    arg = w * t + phase
    return np.stack(
        [
            offset + amplitude * np.sin(arg),
            amplitude * w * np.cos(arg),
            -amplitude * w**2 * np.sin(arg),
            -amplitude * w**3 * np.cos(arg),
        ]
    )


def multisine(
    t,
    amplitudes: Sequence[float],
    frequencies: Sequence[float],
    phases: Sequence[float] | None = None,
    offset: float = 0.0,
) -> np.ndarray:
    """Sum of sines (rad); phases default to 0."""
    if len(amplitudes) != len(frequencies):
        raise ConfigError("amplitudes and frequencies must have the same length", where="reference")
    if phases is not None and len(phases) != len(frequencies):
        raise ConfigError("phases and frequencies must have the same length", where="reference")
    phases = [0.0] * len(frequencies) if phases is None else phases
    jet = np.zeros((4, np.size(t)))
    jet[0] = offset
    for a, f, p in zip(amplitudes, frequencies, phases, strict=True):
        jet += sine(t, a, f, 0.0, p)
    return jet


def _smoothstep(s):
    """C3 7th-order step from 0 to 1 on s in [0, 1] with its first three derivatives (in s)."""
    s = np.clip(s, 0.0, 1.0)
    v = s**4 * (35 - 84 * s + 70 * s**2 - 20 * s**3)
    d1 = 140 * s**3 * (1 - s) ** 3
    d2 = 420 * s**2 * (1 - s) ** 2 * (1 - 2 * s)
    d3 = 840 * s * (1 - s) * (5 * s**2 - 5 * s + 1)
    return v, d1, d2, d3


def step(t, times: Sequence[float], levels: Sequence[float], initial: float = 0.0, rise: float = 0.0) -> np.ndarray:
    """Steps to ``levels`` (rad) at ``times`` (s); ``rise`` > 0 makes each a C3 ramp of that
    duration (exact derivatives), ``rise`` = 0 a jump (derivatives 0)."""
    t = np.asarray(t, dtype=float)
    jet = np.zeros((4, t.size))
    jet[0] = initial
    prev = initial
    for ts, lv in zip(times, levels, strict=True):
        if rise > 0:
            v, d1, d2, d3 = _smoothstep((t - ts) / rise)
            h = lv - prev
            jet[0] += h * v
            jet[1] += h * d1 / rise
            jet[2] += h * d2 / rise**2
            jet[3] += h * d3 / rise**3
        else:
            jet[0] += (lv - prev) * (t >= ts)
        prev = lv
    return jet


def from_samples(t, t_ref: np.ndarray, values: np.ndarray) -> np.ndarray:
    """A reference given as samples (e.g. from a CSV), interpolated by a quintic spline and
    differentiated exactly (the spline's own derivatives); before the first and after the
    last sample the end value is held with zero derivatives."""
    from scipy.interpolate import make_interp_spline

    t_ref = np.asarray(t_ref, dtype=float)
    if t_ref.size < 6 or np.any(np.diff(t_ref) <= 0):
        raise ConfigError("a sampled reference needs at least 6 samples with increasing time", where="reference")
    spl = make_interp_spline(t_ref, np.asarray(values, dtype=float), k=5)
    t = np.asarray(t, dtype=float)
    inside = (t >= t_ref[0]) & (t <= t_ref[-1])
    jet = np.stack([spl(np.clip(t, t_ref[0], t_ref[-1]), nu=k) for k in range(4)])
    jet[1:, ~inside] = 0.0  # outside the samples the end value is held
    return jet


def load_csv(path: str | Path, time_column: str, value_column: str, unit: str = "rad", scale: float | None = None):
    """Read a reference from a CSV: time (s) and angle (``unit``: rad or deg), or any value
    times ``scale`` (its unit's factor to SI) where ``scale`` is given."""
    import pandas as pd

    from pamid.io.files import special_kind

    p = Path(path)
    if not p.exists():
        raise ConfigError("reference file not found", where=str(p))
    kind = special_kind(p)
    if kind:
        raise ConfigError(
            f"reference file {p} is a {kind}, not a regular file",
            where=str(p),
            hint="give the path of a CSV file; save piped data to a file first",
        )
    try:
        df = pd.read_csv(p)
    except (OSError, ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
        raise ConfigError(
            f"reference file {p} cannot be read as CSV: {' '.join(str(exc).split())}",
            where=str(p),
            hint="give a CSV table with a header row",
        ) from None
    for col in (time_column, value_column):
        if col not in df.columns:
            raise ConfigError(f"column {col!r} not found; columns: {', '.join(map(str, df.columns))}", where=str(p))
    if scale is None:
        scale = math.pi / 180.0 if unit == "deg" else 1.0
    return df[time_column].to_numpy(float), df[value_column].to_numpy(float) * scale


def circle(
    t, centre: tuple[float, float], radius: float, period: float, phase: float = 0.0, l2: float = 0.3, l3: float = 0.3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A circle in the plane (m, s) traced at constant speed, as joint references.

    Returns
    -------
    theta1, theta2 : ndarray, shape (4, T)
        Jets (rad) from the inverse kinematics theta1 = atan2(y, x),
        theta2 = acos((l2^2 + l3^2 - rho^2) / (2 l2 l3)).
    xy : ndarray, shape (2, T)
        The desired points (m).
    """
    t = np.asarray(t, dtype=float)
    w = 2.0 * math.pi / period
    a = w * t + phase
    cx, cy = centre
    x = np.stack(
        [cx + radius * np.cos(a), -radius * w * np.sin(a), -radius * w**2 * np.cos(a), radius * w**3 * np.sin(a)]
    )
    y = np.stack(
        [cy + radius * np.sin(a), radius * w * np.cos(a), -radius * w**2 * np.sin(a), -radius * w**3 * np.cos(a)]
    )
    rho2 = jmul(x, x) + jmul(y, y)
    if np.any(np.sqrt(rho2[0]) > l2 + l3) or np.any(np.sqrt(rho2[0]) < abs(l2 - l3)):
        raise ConfigError(
            "the circle leaves the reachable annulus",
            where="reference",
            hint=f"keep |centre| +- radius within [{abs(l2 - l3) * 1e3:g}, {(l2 + l3) * 1e3:g}] mm",
        )
    z = -rho2 / (2.0 * l2 * l3)
    z[0] += (l2 * l2 + l3 * l3) / (2.0 * l2 * l3)
    return jatan2(y, x), jacos(z), np.stack([x[0], y[0]])


def contour_error(x, y, centre: tuple[float, float], radius: float):
    """Distance (m) of points (x, y) from the circle: | |p - centre| - radius |."""
    return np.abs(np.hypot(np.asarray(x) - centre[0], np.asarray(y) - centre[1]) - radius)
