"""The RK4 step of each log, chosen by step doubling on the parameter set that matters.

The simulator integrates with classical RK4 at a fixed number of steps per sample. A step
that is fine for one plant can be far too long for another: the short arm's lightly damped
mode (about 13 Hz, damping ratio near 0.003 with Table 4's B) rings after a start from
unequal muscle pressures, and 5 ms steps put 0.1 deg of phase error on it within three
seconds. So the step is checked, log by log, for the parameter set being reported (the
identified one, or the one given to ``simulate``):

1. replay the log with ``n`` and with ``2 n`` steps per sample;
2. the error of the ``n``-step trace is estimated as ``16/15 max_t |y_n(t) - y_2n(t)|``
   per output (RK4's error falls as ``h^4``: Richardson's estimate);
3. while an output's estimate exceeds its tolerance, double ``n`` (at most
   :data:`MAX_HALVINGS` times, and never below :data:`~pamid.config.MIN_STEP_MS`).

A replay that fails (unstable, non-finite) at ``n`` steps counts as an infinite error.
Tolerances are in SI: the model's :attr:`~pamid.models.base.Model.step_tolerance` (the arm:
0.01 deg and 0.5 kPa), or 1 % of the measured signal's standard deviation for outputs
the model does not name; the config's ``simulator.tolerance`` overrides them (in the
fitness units).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pamid.errors import ConfigError, shown as shown_name
from pamid.identification.problem import IdentificationProblem
from pamid.sim.replay import STATUS_OK

__all__ = ["StepChoice", "MAX_HALVINGS", "GENERIC_FRACTION", "RICHARDSON", "tolerances", "log_error", "choose_steps"]

#: how many times the step of one log may be halved below the configured largest step
MAX_HALVINGS = 6
#: an output the model gives no tolerance for: this fraction of its measured standard deviation
GENERIC_FRACTION = 1e-2
#: RK4's Richardson factor: the error of the n-step trace is about 16/15 of its difference from the 2n-step one
RICHARDSON = 16.0 / 15.0


@dataclass
class StepChoice:
    """Outcome of :func:`choose_steps`.

    Attributes
    ----------
    substeps : list of int
        RK4 steps per sample of each log.
    errors : list of ndarray, shape (Y,)
        Estimated error (SI) of each output at the chosen step; ``inf`` where the replay failed.
    tolerance : ndarray, shape (Y,)
        Tolerance (SI) of each output (``inf``: not checked).
    within : list of bool
        Whether each log's estimates are all within tolerance.
    changed : bool
        Whether any log's substeps differ from the problem's.
    """

    substeps: list[int]
    errors: list[np.ndarray]
    tolerance: np.ndarray
    within: list[bool]
    changed: bool

    def describe(self, problem: IdentificationProblem) -> dict:
        """The choice as plain numbers in the fitness units: ``{"units": {SIGNAL: unit},
        "tolerance": {SIGNAL: v},
        "logs": {NAME: {"step_ms", "substeps", "error": {SIGNAL: v}, "within"}}}``."""
        spec = problem.fitness_spec
        shown = [j for j in range(len(spec.signals)) if math.isfinite(self.tolerance[j])]
        logs = {}
        for e, sub, err, ok in zip(problem.experiments, self.substeps, self.errors, self.within, strict=True):
            logs[e.name] = {
                "step_ms": float(f"{e.dt / sub * 1e3:.12g}"),
                "substeps": int(sub),
                "error": {spec.signals[j]: float(err[j] * spec.scales[j]) for j in shown},
                "within": bool(ok),
            }
        return {
            "units": {spec.signals[j]: spec.units[j] for j in shown},
            "tolerance": {spec.signals[j]: float(self.tolerance[j] * spec.scales[j]) for j in shown},
            "logs": logs,
        }


def tolerances(
    problem: IdentificationProblem, given: Mapping[str, float] | None = None, values: np.ndarray | None = None
) -> np.ndarray:
    """Tolerance (SI) of each model output, ``(Y,)``.

    Parameters
    ----------
    problem : IdentificationProblem
        The logs and the fitness's signals and units.
    given : mapping of str to float, optional
        Tolerances keyed by the fitness's signal names, in the fitness units (deg, kPa, ...);
        they replace the defaults of those signals. An unknown name is a
        :class:`~pamid.errors.ConfigError`.
    values : ndarray, shape (d,), optional
        A parameter set (user units): an output that no log measures and the model names no
        tolerance for gets :data:`GENERIC_FRACTION` of the standard deviation of its simulated
        trace (pooled over the logs, at the problem's steps) instead of ``inf``.

    Returns
    -------
    ndarray
        The model's :attr:`~pamid.models.base.Model.step_tolerance` where it names the output,
        else :data:`GENERIC_FRACTION` of the pooled measured standard deviation (of the
        simulated one, see ``values``); ``inf`` where there is neither (not checked).
    """
    import difflib

    spec = problem.fitness_spec
    own = getattr(problem.model, "step_tolerance", {}) or {}
    out = np.full(len(spec.signals), np.inf)
    for j, name in enumerate(problem.model.outputs):
        if name in own:
            out[j] = float(own[name])
        elif np.isfinite(problem._std[j]) and problem._std[j] > 0:
            out[j] = GENERIC_FRACTION * problem._std[j] / spec.scales[j]
    for name, v in (given or {}).items():
        if name not in spec.signals:
            close = difflib.get_close_matches(str(name), list(spec.signals), n=1)
            raise ConfigError(
                f"unknown signal {shown_name(name)} in the step tolerance",
                where="simulator.tolerance",
                hint=(f"did you mean {close[0]!r}? " if close else "") + f"known: {', '.join(spec.signals)}",
            )
        out[spec.signals.index(name)] = float(v) / spec.scales[spec.signals.index(name)]
    missing = ~np.isfinite(out)
    if values is not None and np.any(missing):
        traces = [problem.trace(i, values, sub) for i, sub in enumerate(problem.substeps)]
        ok = [y for y, st in traces if st == STATUS_OK]
        if ok:
            sd = np.std(np.concatenate(ok, axis=0), axis=0)
            out = np.where(missing & (sd > 0), GENERIC_FRACTION * sd, out)
    return out


def _estimate(coarse: tuple[np.ndarray, int], fine: tuple[np.ndarray, int]) -> np.ndarray:
    """``16/15 max_t |y_n - y_2n|`` per output from two ``(trace, status)`` pairs; ``inf``
    where either replay failed."""
    (y_n, st_n), (y_2n, st_2n) = coarse, fine
    if st_n != STATUS_OK or st_2n != STATUS_OK:
        return np.full(y_n.shape[1], np.inf)
    with np.errstate(invalid="ignore"):
        err = RICHARDSON * np.max(np.abs(y_n - y_2n), axis=0)
    return np.where(np.isfinite(err), err, np.inf)


def log_error(problem: IdentificationProblem, i: int, values: np.ndarray, substeps: int) -> np.ndarray:
    """Step-doubling estimate of the RK4 error (SI) of each output ``(Y,)`` on log ``i`` with
    ``substeps`` steps per sample: ``16/15 max_t |y_n - y_2n|``, ``inf`` where a replay failed.

    ``values`` is one parameter set ``(d,)`` in user units.
    """
    return _estimate(problem.trace(i, values, substeps), problem.trace(i, values, 2 * substeps))


def choose_steps(
    problem: IdentificationProblem,
    values: np.ndarray,
    tolerance: np.ndarray,
    *,
    max_halvings: int = MAX_HALVINGS,
    min_step: float = 1e-5,
) -> StepChoice:
    """The fewest RK4 steps per sample, log by log, that keep ``values``' outputs within tolerance.

    Parameters
    ----------
    problem : IdentificationProblem
        Its substeps are the starting (largest) steps.
    values : ndarray, shape (d,)
        Parameter set (user units).
    tolerance : ndarray, shape (Y,)
        Tolerance of each output (SI), from :func:`tolerances`.
    max_halvings : int
        Most halvings of a log's step.
    min_step : float
        Smallest internal step (s).

    Returns
    -------
    StepChoice
    """
    subs, errors, within = [], [], []
    for i, (e, sub) in enumerate(zip(problem.experiments, problem.substeps, strict=True)):
        n = int(sub)
        coarse, fine = problem.trace(i, values, n), problem.trace(i, values, 2 * n)
        err = _estimate(coarse, fine)
        for _ in range(max_halvings):
            if bool(np.all(err <= tolerance)) or e.dt / (2 * n) < min_step:
                break
            n *= 2
            coarse, fine = fine, problem.trace(i, values, 2 * n)
            err = _estimate(coarse, fine)
        subs.append(n)
        errors.append(err)
        within.append(bool(np.all(err <= tolerance)))
    changed = subs != [int(s) for s in problem.substeps]
    return StepChoice(
        substeps=subs, errors=errors, tolerance=np.asarray(tolerance, float), within=within, changed=changed
    )
