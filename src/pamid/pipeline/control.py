"""``pamid control`` and ``pamid tune-controller``: a controller simulated, or tuned, in closed loop."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pamid.errors import ConfigError
from pamid.ga.checkpoint import fingerprint, fingerprint_settings
from pamid.ga.search import Progress
from pamid.io.params import read_named_values
from pamid.pipeline.results import ControlResult, TuningResult
from pamid.pipeline.search import _negate, _search


def _as_control_config(config, overrides=None):
    from pamid.config.control import ControlConfig, load_control_config

    if isinstance(config, ControlConfig):
        return config
    return load_control_config(config, dict(overrides) if overrides else None)


def _tuning_problem(cfg):
    from pamid.control.gains import default_values, spec_for
    from pamid.control.problem import TuningProblem, build_scenarios

    spec = spec_for(cfg.controller.type, cfg.adapter.controllers)
    _, lower, upper = default_values(spec, cfg.controller.error_unit)
    for name, (lo, hi) in cfg.controller.bounds.items():
        i = spec.gains.index(name)
        lower[i], upper[i] = lo, hi
    for name, v in cfg.controller.fixed.items():
        i = spec.gains.index(name)
        if not lower[i] <= v <= upper[i]:
            raise ConfigError(
                f"fixed value {v} lies outside its bounds [{lower[i]:g}, {upper[i]:g}]",
                where=f"{cfg.source}: controller.fixed.{name}",
                hint=f"widen controller.bounds.{name} or change the value",
            )
    return TuningProblem(spec, build_scenarios(cfg), lower, upper, cfg.controller.fixed, cfg.controller.error_unit)


def _control_excursions(cfg, problem, traces: pd.DataFrame) -> list | None:
    """Where the scenarios of a control config leave the training envelope of its plant's
    ``params.yaml`` (the plant adapter's ``envelope_signals`` against the file's ``envelope``);
    None when the plant's parameters are not a file with an envelope."""
    from pamid.identification.diagnostics import read_envelope, signal_excursions

    params = getattr(cfg.plant, "parameters", None)
    hook = cfg.adapter.envelope_signals
    if not isinstance(params, Path) or hook is None:
        return None
    desc = cfg.descriptor
    env = read_envelope(params, {*desc.inputs, *desc.outputs, *desc.report_units})
    if env is None:
        return None
    out: list = []
    for s in problem.scenarios:
        out += signal_excursions(s.name, hook(s, traces[traces["scenario"] == s.name]), env, key="scenario")
    return out


def _metrics_with(scen: dict, cost: float, excursions: list | None) -> dict:
    """A control result's metrics: the cost, the scenarios and, with an envelope, its excursions."""
    metrics = {"fitness": cost, "scenarios": scen}
    if excursions is not None:
        metrics["envelope_excursions"] = excursions
    return metrics


def load_gains(path: str | Path) -> dict[str, float]:
    """Read a gains file: ``gains.yaml`` from tune-controller (``gains:`` key) or ``{name: value}``."""
    return read_named_values(path, "gains", None, "gain")


def control(
    config, gains: Mapping[str, float] | str | Path | None = None, *, overrides: Mapping | None = None
) -> ControlResult:
    """Run the config's controller on its scenarios (closed loop).

    ``gains`` (a mapping or a gains file) overrides the config's ``controller.gains``; names
    not given take the config's value, then the type's default (HOSMC: Table 5).
    """
    cfg = _as_control_config(config, overrides)
    from pamid.control.gains import default_values

    problem = _tuning_problem(cfg)
    spec = problem.spec
    values = dict(zip(spec.gains, map(float, default_values(spec, cfg.controller.error_unit)[0]), strict=True))
    values.update(cfg.controller.gains)
    if gains is not None:
        given = load_gains(gains) if isinstance(gains, (str, Path)) else dict(gains)
        for k in given:
            if k not in spec.gains:
                raise ConfigError(
                    f"unknown gain {k!r} for {spec.name}", where="gains", hint=f"its gains are {', '.join(spec.gains)}"
                )
        values.update(given)
    vec = np.array([values[g] for g in spec.gains])
    cost, scen, traces = problem.report(vec)
    excursions = _control_excursions(cfg, problem, traces)
    return ControlResult(
        controller=spec.name,
        gains=values,
        cost=cost,
        metrics=_metrics_with(scen, cost, excursions),
        traces=traces,
        tracked=cfg.adapter.tracked,
        adapter=cfg.adapter,
        excursions=excursions,
    )


def tune_controller(
    config,
    *,
    overrides: Mapping | None = None,
    progress: Callable[[Progress], Any] | None = None,
    checkpoint_dir: str | Path | None = None,
    resume: str | Path | None = None,
) -> TuningResult:
    """Tune the config's controller with the GA over its scenarios (cost: the weighted RMSE of the
    tracked angle, deg).

    ``progress``, ``checkpoint_dir`` and ``resume`` work as in :func:`identify`.
    """
    from pamid.compute import check_scheduler

    cfg = _as_control_config(config, overrides)
    check_scheduler(cfg.compute)  # a bad or silent scheduler is refused before the scenarios are built
    problem = _tuning_problem(cfg)
    from pamid.control.gains import default_values

    spec = problem.spec
    start = dict(zip(spec.gains, default_values(spec, cfg.controller.error_unit)[0], strict=True))
    start.update(cfg.controller.gains)
    seeds = problem.encode([start[n] for n in spec.gains]) if cfg.controller.gains else None
    t0 = time.perf_counter()
    files = [s.reference.file for s in cfg.scenarios if s.reference.file is not None]
    run = _search(
        problem,
        cfg,
        initial=seeds,
        progress=progress,
        display=_negate,
        fingerprint=fingerprint(cfg, files),
        checkpoint_dir=checkpoint_dir,
        resume=resume,
        settings=fingerprint_settings(cfg),
    )
    res, best_x, evaluations = run.ga, run.x, run.evaluations
    values = problem.decode(best_x[None, :])[0]
    cost, scen, traces = problem.report(values)
    excursions = _control_excursions(cfg, problem, traces)
    history = pd.DataFrame(res.history)
    history[["best", "mean"]] = -history[["best", "mean"]]  # in cost terms: weighted RMSE (deg), lower is better
    return TuningResult(
        controller=spec.name,
        gains=dict(zip(spec.gains, map(float, values), strict=True)),
        cost=cost,
        metrics=_metrics_with(scen, cost, excursions),
        traces=traces,
        tracked=cfg.adapter.tracked,
        adapter=cfg.adapter,
        excursions=excursions,
        history=history,
        success=bool(res.success) and math.isfinite(cost),
        message=res.message,
        generations=int(res.generations),
        evaluations=evaluations,
        elapsed_s=time.perf_counter() - t0,
        bounds={n: (float(problem.lower[i]), float(problem.upper[i])) for i, n in enumerate(spec.gains)},
        seed=cfg.seed,
    )
