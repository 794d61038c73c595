"""The integration-step check of a fit: the same parameters at half the RK4 step, refined where they move."""

from __future__ import annotations

import logging
import math

import numpy as np

from pamid.config import IdentifyConfig
from pamid.config.common import MIN_STEP_MS
from pamid.ga.search import inverse_loss
from pamid.identification.problem import IdentificationProblem
from pamid.pipeline.problem import _objective, _residuals
from pamid.sim.status import Status

_log = logging.getLogger("pamid.pipeline")


def check_steps(
    cfg: IdentifyConfig, problem: IdentificationProblem, values: np.ndarray, *, refine: bool = False
) -> tuple[IdentificationProblem, np.ndarray, dict | None]:
    """Choose each log's RK4 step for one parameter set by step doubling
    (:mod:`pamid.identification.steps`), as ``cfg.simulator.step_check`` says.

    Parameters
    ----------
    cfg : IdentifyConfig
        Its ``simulator.step_check`` and ``simulator.tolerance`` (fitness units).
    problem : IdentificationProblem
        Its substeps are the largest steps (``simulator.step_ms``).
    values : ndarray, shape (d,)
        The parameter set (user units).
    refine : bool
        With ``step_check: refine``: when a log's step had to be shortened, re-optimise
        ``values`` locally at the new steps (the config's polish method, Powell when the polish
        is off) and choose the steps again for the new values, from ``simulator.step_ms`` as
        :func:`simulate` does; re-optimise again only while a log needs a still shorter step,
        at most :data:`REFINE_ROUNDS` times. The set is scored at the steps chosen for it last,
        so ``simulate`` with the same parameters chooses the same steps.

    Returns
    -------
    problem : IdentificationProblem
        The problem at the chosen steps (the same object when nothing changed).
    values : ndarray, shape (d,)
        The parameter set (re-optimised when refined).
    info : dict or None
        ``{"mode", "refined", "nfev", "units", "tolerance": {SIGNAL: v}, "logs": {NAME: {"step_ms",
        "substeps", "error": {SIGNAL: v}, "within"}}}`` (fitness units); None with ``off``.
    """
    from pamid.ga.polish import polish
    from pamid.identification.steps import choose_steps, tolerances

    sim = cfg.simulator
    if sim.step_check == "off" or not np.all(np.isfinite(values)):
        return problem, values, None
    ev = problem.evaluate_params(values[None, :])
    status = int(ev.status[0])
    if status == Status.INVALID or (status == Status.OK and float(ev.fitness[0]) <= 0):
        return problem, values, None  # physically invalid, or the worst fitness though it simulates
    tol = tolerances(problem, sim.tolerance, values)
    min_step = MIN_STEP_MS * 1e-3
    base = problem  # every choice starts from simulator.step_ms, as simulate's does
    choice = choose_steps(base, values, tol, min_step=min_step)
    info: dict = {"mode": sim.step_check, "refined": False, "nfev": 0}
    current = base
    for rounds in range(REFINE_ROUNDS + 1):
        if choice.substeps == current.substeps:
            break
        finer = any(n > m for n, m in zip(choice.substeps, current.substeps, strict=True))
        current = base.with_substeps(choice.substeps) if choice.changed else base
        if not (refine and sim.step_check == "refine") or not finer or rounds == REFINE_ROUNDS:
            break
        method = cfg.ga.polish.method if cfg.ga.polish.enabled else "Powell"
        _log.info("step check: steps %s; re-optimising locally (%s)", choice.describe(current)["logs"], method)
        start = current.encode(values)[0]
        target = _objective(current, cfg.ga.objective, warn=False)
        res = polish(
            target.evaluate,
            start,
            fixed=current.ga_fixed(),
            method=method,
            maxiter=cfg.ga.polish.maxiter,
            loss=inverse_loss,
            seed=cfg.seed,
            sigma0=cfg.ga.polish.cma_sigma0(),
            residuals=_residuals(target, method),
        )
        if res.fitness > float(target.evaluate(start[None, :])[0]):
            values = current.decode(res.x[None, :])[0]
        info["refined"] = True
        info["nfev"] += int(res.nfev)
        choice = choose_steps(base, values, tol, min_step=min_step)
    info.update(choice.describe(current))
    return current, values, info


#: most local re-optimisations of :func:`check_steps` (each after a shortened step)
REFINE_ROUNDS = 3


def half_step_check(problem: IdentificationProblem, values: np.ndarray, fitness: float) -> dict | None:
    """Replay one parameter set (user units) with twice the RK4 substeps of every log (half
    the internal step); see :attr:`IdentificationResult.step_check`. None when there is
    nothing to compare (a worst-fitness, i.e. invalid or unstable, set)."""
    if not (fitness > 0 and math.isfinite(fitness)):
        return None
    half = problem.with_substeps([2 * s for s in problem.substeps])
    f2 = float(half.evaluate_params(values[None, :]).fitness[0])
    steps = sorted({e.dt / s * 1e3 for e, s in zip(problem.experiments, problem.substeps, strict=True)})
    return {
        "step_ms": steps[-1],
        "fitness": float(fitness),
        "fitness_half_step": f2,
        "relative_change": float(abs(f2 - fitness) / fitness),
    }
