"""Excitation signals for synthetic logs: multisine, chirp, random steps.

Every function returns values at the sample instants ``t`` (s); amplitudes are in the
caller's unit (a valve command in [-1, 1], or a reference angle in rad). Randomness only
from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import numpy as np

__all__ = ["multisine", "chirp", "random_steps"]


def multisine(t, amplitude: float, frequencies, rng: np.random.Generator, offset: float = 0.0):
    """Sum of sines at ``frequencies`` (Hz) with random phases, scaled so max |x| = amplitude."""
    t = np.asarray(t, dtype=float)
    ph = rng.uniform(0.0, 2.0 * np.pi, len(frequencies))
    x = np.zeros_like(t)
    for f, p in zip(frequencies, ph, strict=True):
        x += np.sin(2.0 * np.pi * f * t + p)
    peak = np.max(np.abs(x))
    return offset + (amplitude * x / peak if peak > 0 else x)


def chirp(t, amplitude: float, f0: float, f1: float, offset: float = 0.0):
    """Linear chirp from ``f0`` to ``f1`` (Hz) over the span of ``t``."""
    t = np.asarray(t, dtype=float)
    tau = t - t[0]
    span = max(tau[-1], 1e-12)
    phase = 2.0 * np.pi * (f0 * tau + 0.5 * (f1 - f0) * tau**2 / span)
    return offset + amplitude * np.sin(phase)


def random_steps(t, amplitude: float, hold_s: tuple[float, float], rng: np.random.Generator, offset: float = 0.0):
    """Piecewise-constant levels uniform in [-amplitude, amplitude], each held for a
    duration uniform in ``hold_s`` (s)."""
    t = np.asarray(t, dtype=float)
    x = np.empty_like(t)
    start = t[0]
    i = 0
    while i < len(t):
        level = rng.uniform(-amplitude, amplitude)
        end = start + rng.uniform(*hold_s)
        j = int(np.searchsorted(t, end, side="left"))
        j = max(j, i + 1)
        x[i:j] = level
        i, start = j, end
    return offset + x
