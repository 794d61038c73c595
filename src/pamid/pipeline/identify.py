"""``pamid identify``: a config's logs, model and search made into a fitted parameter set."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pamid.config import IdentifyConfig
from pamid.ga.checkpoint import fingerprint, fingerprint_settings
from pamid.ga.search import Progress, inverse_loss
from pamid.pipeline.problem import _as_config, _replay_report, _signals, _units, build_problem
from pamid.pipeline.results import IdentificationResult
from pamid.pipeline.search import _search, _set_threads
from pamid.pipeline.steps import check_steps, half_step_check
from pamid.pipeline.trust import _trust

# ---------------------------------------------------------------- identify


def identify(
    config: IdentifyConfig | str | Path,
    *,
    overrides: Mapping | None = None,
    progress: Callable[[Progress], Any] | None = None,
    checkpoint_dir: str | Path | None = None,
    resume: str | Path | None = None,
) -> IdentificationResult:
    """Identify the arm's parameters from the logs of ``config`` with the GA.

    Parameters
    ----------
    config : IdentifyConfig or path
        A validated config or the path of a YAML file.
    overrides : mapping, optional
        Nested values merged over the config (e.g. ``{"ga": {"generations": 10}}``).
    progress : callable, optional
        Called with a :class:`Progress` after every generation; a truthy return stops the run.
    checkpoint_dir : path, optional
        Write a checkpoint there every ``ga.checkpoint_every`` generations and on Ctrl-C.
    resume : path, optional
        A checkpoint folder to continue from (same config; bit-identical continuation).

    Returns
    -------
    IdentificationResult
    """
    from pamid.compute import check_scheduler

    cfg = _as_config(config, overrides)
    check_scheduler(cfg.compute)  # a bad or silent scheduler is refused before the logs are read
    _set_threads(cfg)
    problem = build_problem(cfg)
    _, _, fixed, initial = cfg.bounds()
    seeds = None
    if initial:
        mid = ((problem.lower + problem.upper) / 2)[: problem.n_model]
        seeds = problem.encode(problem.full(problem.spec.from_dict(initial, base=mid)))

    def describe(best_x: np.ndarray) -> dict[str, float]:
        ev = problem.evaluate_params(problem.decode(best_x[None, :]))
        return dict(zip(problem.fitness_spec.signals, map(float, ev.rmse[0]), strict=True))

    run = _search(
        problem,
        cfg,
        initial=seeds,
        progress=progress,
        describe=describe,
        fingerprint=fingerprint(cfg, [e.log for e in cfg.experiments]),
        checkpoint_dir=checkpoint_dir,
        resume=resume,
        settings=fingerprint_settings(cfg),
        polish_loss=inverse_loss,
        polish_progress=True,
    )
    res, best_x, evaluations, polish_info = run.ga, run.x, run.evaluations, run.polish
    elapsed = run.elapsed_s
    values = problem.decode(best_x[None, :])[0]
    t_check = time.perf_counter()
    problem, values, steps = check_steps(cfg, problem, values, refine=True)
    elapsed += time.perf_counter() - t_check
    evaluations += steps.get("nfev", 0) if steps else 0
    fitness, pooled, metrics, traces = _replay_report(problem, values)
    step_check = half_step_check(problem, values, fitness)
    if steps is not None:
        step_check = {**steps, **(step_check or {})}
    trust = _trust(cfg, problem, values, elapsed, fitness)
    history = pd.DataFrame(res.history)
    return IdentificationResult(
        params=problem.spec.as_dict(problem.model_values(values)),
        initial_state=problem.initial_values(values),
        fitness=fitness,
        rmse=pooled,
        metrics=metrics,
        traces=traces,
        units=_units(problem),
        model=cfg.model_name,
        spec=problem.spec,
        reference_label=cfg.descriptor.reference_label,
        signals=_signals(problem),
        history=history,
        success=bool(res.success) and fitness > 0,
        message=res.message,
        generations=int(res.generations),
        evaluations=evaluations,
        elapsed_s=elapsed,
        bounds={p.name: (float(problem.lower[i]), float(problem.upper[i])) for i, p in enumerate(problem.spec)},
        fixed=dict(fixed),
        polish=polish_info,
        step_check=step_check,
        seed=cfg.seed,
        **trust,
    )
