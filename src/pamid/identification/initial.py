"""Each log's initial state fitted as nuisance parameters (``simulator.initial_state: estimate``).

By default the replay of a log starts from its first sample: the measured outputs are the
initial state. A noisy first sample is then a wrong initial state, not noise, and the fit
bends the parameters to absorb the transient it causes (docs/uncertainty.md, the
calibration). With ``initial_state: estimate`` the first-sample value of each measured
output (or of ``initial_signals``) is a parameter of the fit, one per log, searched within
``initial_range`` of the measured sample (by default :data:`NOISE_MULTIPLE` times the log's
noise level, :func:`noise_std`), as MATLAB's ``nlgreyest`` estimates free initial states.
These values follow the model's parameters in the problem's parameter sets, in the report
units of the fitness (deg, kPa ...).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence

import numpy as np

from pamid.errors import ConfigError
from pamid.identification.data import Experiment, FitnessSpec, InitialEstimate

__all__ = ["noise_level", "NOISE_MULTIPLE", "noise_std", "initial_estimates", "initial_name"]

#: default half-width of an initial value's search range, in noise standard deviations
NOISE_MULTIPLE = 10.0


def noise_std(y: np.ndarray) -> float:
    """Standard deviation of white measurement noise on a sampled signal (its units).

    A robust estimate from the second differences, which remove a smooth signal and keep
    the noise: for white noise of std ``s`` they have std ``sqrt(6) s``, and their median
    absolute deviation times 1.4826 estimates it whatever a few outliers do. A signal
    quantised more coarsely than its changes from sample to sample (an encoder at rest)
    reads 0, and so does a deviation below 1e-9 of the signal's magnitude (the rounding of
    a unit conversion).

    Parameters
    ----------
    y : ndarray, shape (T,)
        Samples, uniform in time.

    Returns
    -------
    float
        The estimate (0 for fewer than 3 finite samples).
    """
    d2, scale = _second_differences(y)
    if d2.size == 0:
        return 0.0
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    if mad <= 1e-9 * scale:  # rounding of the unit conversion, not noise
        return 0.0
    return 1.4826 * mad / math.sqrt(6.0)


def _second_differences(y: np.ndarray) -> tuple[np.ndarray, float]:
    """The second differences of ``y``'s finite samples (empty below 3) and its largest magnitude."""
    y = np.asarray(y, dtype=float)
    y = y[np.isfinite(y)]
    if y.size < 3:
        return np.empty(0), 0.0
    return np.diff(y, 2), float(np.max(np.abs(y)))


def noise_level(y: np.ndarray) -> float:
    """The noise level that the ``noise`` fitness divides a signal's RMSE by (its units).

    :func:`noise_std` where it is positive; for a signal quantised more coarsely than its
    sample-to-sample changes (an encoder), whose second differences are mostly zero, the root
    mean square of the second differences over ``sqrt(6)`` (the quantisation's spread, in the
    same measure). 0 for a signal that never changes.
    """
    s = noise_std(y)
    if s > 0:
        return s
    d2, scale = _second_differences(y)
    if d2.size == 0:
        return 0.0
    rms = float(np.sqrt(np.mean(d2 * d2)))
    return rms / math.sqrt(6.0) if rms > 1e-9 * scale else 0.0


def initial_name(log: str, signal: str) -> str:
    """The parameter name of a log's estimated first-sample value: ``"<log>:<signal>(0)"``."""
    return f"{log}:{signal}(0)"


def initial_estimates(
    experiments: Sequence[Experiment],
    fitness: FitnessSpec,
    signals: Sequence[str] | None = None,
    ranges: Mapping[str, float] | None = None,
    where: str = "simulator",
) -> list[InitialEstimate]:
    """The first-sample values to estimate: one per log and measured signal.

    Parameters
    ----------
    experiments : sequence of Experiment
        The logs (SI).
    fitness : FitnessSpec
        Signal names, report units and the SI-to-report factors.
    signals : sequence of str, optional
        Signals (report names) whose first sample is estimated; default: every output a
        log measures. A log that does not measure a named signal has none for it.
    ranges : mapping of str to float, optional
        Half-width of the search around the measured first sample per signal (report
        units); default :data:`NOISE_MULTIPLE` times the log's :func:`noise_std`. A
        half-width of 0 (a noise-free signal) estimates nothing for that signal and log.
    where : str
        Config section named in errors.

    Returns
    -------
    list of InitialEstimate
        In log order, then the model's output order.

    Raises
    ------
    ConfigError
        For a signal name that is not an output of the model, or a negative half-width.
    """
    known = list(fitness.signals)
    for key, names in (("initial_signals", signals or ()), ("initial_range", tuple(ranges or {}))):
        for name in names:
            if name not in known:
                close = difflib.get_close_matches(str(name), known, n=1)
                raise ConfigError(
                    f"unknown signal {name!r}",
                    where=f"{where}.{key}",
                    hint=(f"did you mean {close[0]!r}? " if close else "") + f"known: {', '.join(known)}",
                )
    for name, h in (ranges or {}).items():
        if not (math.isfinite(h) and h >= 0):
            raise ConfigError(
                f"the half-width of {name} must be a number >= 0, got {h!r}",
                where=f"{where}.initial_range.{name}",
            )
    chosen = set(known if signals is None else signals)
    out: list[InitialEstimate] = []
    for i, e in enumerate(experiments):
        for j, s in enumerate(known):
            if s not in chosen or not e.used[j]:
                continue
            y = e.measured[:, j] * fitness.scales[j]
            h = float(ranges[s]) if ranges and s in ranges else NOISE_MULTIPLE * noise_std(y)
            if not h > 0:
                continue
            out.append(
                InitialEstimate(
                    log=i, output=j, name=initial_name(e.name, s), lower=float(y[0] - h), upper=float(y[0] + h)
                )
            )
    return out
