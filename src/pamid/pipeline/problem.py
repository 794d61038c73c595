"""An identify config made into an identification problem
(:class:`~pamid.identification.problem.IdentificationProblem`), and the pieces of its report."""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from pamid.config import IdentifyConfig, load_identify_config, read_yaml
from pamid.errors import ConfigError
from pamid.ga.search import inverse_loss
from pamid.identification.problem import FitnessSpec, IdentificationProblem
from pamid.io import units as U
from pamid.pipeline.results import SIGNALS
from pamid.sim.status import Status

_log = logging.getLogger("pamid.pipeline")


# ---------------------------------------------------------------- building blocks


def _as_config(config: IdentifyConfig | str | Path, overrides: Mapping | None = None) -> IdentifyConfig:
    if isinstance(config, IdentifyConfig):
        if overrides:
            data = config.model_dump(exclude={"source"}, exclude_unset=True)
            from pamid.config.loading import _merge
            from pamid.config.search import default_search

            default = "ga" not in config.model_fields_set or config._default_ga
            if default:  # the default search, which the overrides change (as from a file)
                data["ga"] = default_search(overrides.get("ga"), data.get("ga"))

            cfg = IdentifyConfig.model_validate(_merge(data, dict(overrides)))
            cfg.source = config.source
            cfg._default_ga = default
            return cfg
        return config
    return load_identify_config(config, dict(overrides) if overrides else None)


def report_signals(cfg: IdentifyConfig) -> tuple[str, ...]:
    """Report names of the model outputs, in the model's output order (the arm's theta1, p_a,
    p_b under the muscle mapping; other models: their output names)."""
    return cfg.descriptor.report_names(cfg)


def build_problem(
    config: IdentifyConfig | str | Path, *, overrides: Mapping | None = None, outputs_optional: bool = False
) -> IdentificationProblem:
    """Load the logs of a config and build its :class:`IdentificationProblem`.

    ``overrides`` is merged into the config as in :func:`identify` (e.g.
    ``{"simulator": {"step_ms": 2}}``). ``outputs_optional`` accepts logs without the
    measured outputs (to simulate them; the arm always needs its pressures for the initial
    state).
    """
    from pamid.identification.experiments import build_experiments
    from pamid.models.registry import check_model

    cfg = _as_config(config, overrides)
    desc = cfg.descriptor
    model = cfg.build_model()
    experiments = build_experiments(cfg, model, desc, outputs_optional)
    if desc.source != "built-in":  # a user's model: its kernels at the first sample, in numpy form
        e = experiments[0]
        first = {name: float(e.inputs[0, j]) for j, name in enumerate(model.inputs)}
        first.update({name: float(e.measured[0, j]) for j, name in enumerate(model.outputs) if e.used[j]})
        check_model(desc, first)
    names = report_signals(cfg)
    fit = cfg.fitness_resolved()
    units = tuple(fit.units[s] for s in names)
    scales = np.array([1.0 / U.factor(u) for u in units])
    weights = np.array([fit.weights[s] for s in names])
    spec = FitnessSpec(signals=names, units=units, scales=scales, weights=weights, variant=fit.variant)
    lower, upper, fixed, _ = cfg.bounds()
    sim = cfg.simulator
    initial = []
    if sim.initial_state == "estimate":
        from pamid.identification.initial import initial_estimates

        initial = initial_estimates(experiments, spec, sim.initial_signals, sim.initial_range)
    problem = IdentificationProblem(
        model,
        experiments,
        spec,
        lower,
        upper,
        fixed,
        step=sim.step_ms * 1e-3,
        backend=sim.backend,
        initial=initial,
    )
    if initial:
        _check_initial_state(problem)
    if cfg.simulator.tolerance:  # its signal names, checked before any search
        from pamid.identification.steps import tolerances

        tolerances(problem, cfg.simulator.tolerance)
    _warn_implausible_sampling(problem, cfg)
    return problem


def _check_initial_state(problem: IdentificationProblem) -> None:
    """Refuse a model whose ``initial_state`` cannot take one estimated first-sample value per
    candidate (an array ``(N,)`` in ``y0``), before any search."""
    vals = np.tile(problem.full((problem.lower + problem.upper)[: problem.n_model] / 2), (2, 1))
    vals[1, problem.n_model :] = problem.upper[problem.n_model :]
    c, _ = problem._pack(vals)
    for i in sorted({x.log for x in problem.initial}):
        try:
            x0 = np.asarray(problem._initial_states(i, c, vals), dtype=float)
            ok = x0.shape == (problem.model.n_states, 2)
        except Exception:  # a user's model: any failure is the same answer
            ok = False
        if not ok:
            raise ConfigError(
                f"the model's initial_state() does not take one first-sample value per candidate "
                f"(log {problem.experiments[i].name})",
                where="simulator.initial_state",
                hint="let initial_state() accept arrays (N,) in y0, or set initial_state: measured",
            )


def _complete(
    cfg: IdentifyConfig, problem: IdentificationProblem, values: np.ndarray, given: Mapping | str | Path | None = None
) -> np.ndarray:
    """A whole parameter set of ``problem`` from the model's values ``(d,)`` (user units): the
    estimated initial values named in ``given`` (report units; a ``params.yaml`` path: its
    ``initial_state``, :func:`read_initial_state`; any other mapping holds model parameters
    only), the others fitted to the logs with the model's parameters held (a local search from
    the measured first samples, the polish's method or Powell)."""
    from pamid.ga.polish import polish

    if isinstance(given, (str, Path)):
        given = read_initial_state(given)
    elif given is not None and not any(x.name in given for x in problem.initial):
        given = None

    # a given value outside this problem's range (another log of the same name) is fitted again
    ok = {
        x.name: float(given[x.name])
        for k, x in enumerate(problem.initial)
        if given is not None and x.name in given and x.lower <= given[x.name] <= x.upper
    }
    full = problem.full(values, ok)
    free = np.array([problem.n_model + k for k, x in enumerate(problem.initial) if x.name not in ok], dtype=int)
    if free.size == 0 or not np.all(np.isfinite(full)):
        return full

    def evaluate(genomes: np.ndarray) -> np.ndarray:  # the model's values kept exactly as given
        vals = np.repeat(full[None, :], genomes.shape[0], axis=0)
        vals[:, free] = problem.decode(genomes)[:, free]
        return problem.evaluate_params(vals).fitness

    start = problem.encode(full)[0]
    held = {i: float(start[i]) for i in range(problem.dim) if i not in set(free.tolist())}
    method = cfg.ga.polish.method if cfg.ga.polish.enabled else "Powell"
    res = polish(evaluate, start, fixed=held, method=method, loss=inverse_loss, seed=cfg.seed)
    if res.fitness > float(evaluate(start[None, :])[0]):
        out = full.copy()
        out[free] = problem.decode(res.x[None, :])[0, free]
        return out
    return full


def read_initial_state(path: str | Path) -> dict[str, float]:
    """The estimated first-sample values of a ``params.yaml`` (``initial_state: {LOG: {SIGNAL:
    value}}``) by parameter name (``"<log>:<signal>(0)"``, report units); empty when it has none."""
    from pamid.identification.initial import initial_name

    data = read_yaml(path).get("initial_state") or {}
    out: dict[str, float] = {}
    if isinstance(data, Mapping):
        for log, vals in data.items():
            if isinstance(vals, Mapping):
                for sig, v in vals.items():
                    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
                        out[initial_name(str(log), str(sig))] = float(v)
    return out


#: a sample interval of at least this many seconds and this many RK4 steps looks like milliseconds read as seconds
SLOW_SAMPLE_S, SLOW_SAMPLE_STEPS = 1.0, 100


def _warn_implausible_sampling(problem: IdentificationProblem, cfg: IdentifyConfig) -> None:
    """A :class:`~pamid.errors.PamidWarning` for each log whose median sample interval is at least
    :data:`SLOW_SAMPLE_S` seconds and :data:`SLOW_SAMPLE_STEPS` RK4 steps: most likely a time
    column in milliseconds declared as seconds (the run is then that many times slower and the
    model is driven far too slowly)."""
    import warnings

    from pamid.errors import PamidWarning

    for e, sub, exp in zip(problem.experiments, problem.substeps, cfg.experiments, strict=True):
        if e.dt >= SLOW_SAMPLE_S and sub >= SLOW_SAMPLE_STEPS:
            warnings.warn(
                PamidWarning(
                    f"{exp.log}: the log's median sample interval is {e.dt:g} s ({sub:,} RK4 steps of "
                    f"simulator.step_ms {cfg.simulator.step_ms:g}), implausibly slow for the model: "
                    "is the time column in milliseconds declared as seconds? (then set its format.time.unit to ms)"
                ),
                stacklevel=2,
            )


def _report_order(problem: IdentificationProblem) -> list[int]:
    """Output indices in report order (the arm: theta1, p_left, p_right whatever the mapping)."""
    signals = problem.fitness_spec.signals
    if set(signals) == set(SIGNALS):
        return [signals.index(s) for s in SIGNALS]
    return list(range(len(signals)))


def _replay_report(problem: IdentificationProblem, values: np.ndarray) -> tuple[float, dict, dict, pd.DataFrame]:
    """Fitness, pooled RMSEs, metrics dict and traces table of one parameter set.

    Signals a log does not measure have NaN measured values and NaN RMSE; with nothing
    measured at all the fitness is NaN.
    """
    ev = problem.evaluate_params(values[None, :])
    sims = problem.simulate(values)
    signals = problem.fitness_spec.signals
    order = _report_order(problem)
    frames = []
    logs = {}
    nan = float("nan")
    for s in sims:
        cols = {"log": s["name"], "time_s": s["time"]}
        for j in order:
            cols[f"{signals[j]}_measured"] = s["measured"][:, j] if s["used"][j] else np.full(len(s["time"]), nan)
            cols[f"{signals[j]}_simulated"] = s["simulated"][:, j]
        frames.append(pd.DataFrame(cols))
        logs[s["name"]] = {
            "rmse": {signals[j]: s["rmse"].get(signals[j], nan) for j in order},
            "fit_percent": {signals[j]: s["fit_percent"].get(signals[j], nan) for j in order},
            "status": Status(s["status"]).label,
        }
    measured_any = any(bool(np.any(s["used"])) for s in sims)
    fitness = float(ev.fitness[0]) if measured_any else nan
    pooled = {signals[j]: (float(ev.rmse[0, j]) if measured_any else nan) for j in order}
    metrics = {"fitness": fitness, "rmse": pooled, "logs": logs}
    return fitness, pooled, metrics, pd.concat(frames, ignore_index=True)


def _units(problem: IdentificationProblem) -> dict[str, str]:
    return dict(zip(problem.fitness_spec.signals, problem.fitness_spec.units, strict=True))


def _signals(problem: IdentificationProblem) -> tuple[str, ...]:
    return tuple(problem.fitness_spec.signals[j] for j in _report_order(problem))


def _windows(problem: IdentificationProblem, cfg: IdentifyConfig) -> IdentificationProblem | None:
    """The problem on its logs cut into ``ga.windows`` (what the global search maximises,
    each signal weighed as on the whole logs), or None for the whole logs. The default search
    leaves its windows out where they do not apply (a model whose state does not follow from
    its measured outputs, first samples estimated per log); a ``ga.windows`` the config wrote
    is then refused."""
    w = cfg.ga.windows
    if w is None:
        return None
    why = cfg.windows_refusal()
    if why is not None:
        if cfg.uses_default_search:
            _log.info("the default search runs on the whole logs: %s", why[0])
            return None
        raise ConfigError(why[0], where="ga.windows", hint=why[1])
    if not cfg.ga.polish.enabled:
        _log.warning(
            "ga.windows without a polish: the result is the windows' best, never refined on the whole logs "
            "(set ga.polish.enabled: true)"
        )
    win = problem.windowed(w.length_s, w.slope_s)
    _log.info(
        "the search runs on %d windows of about %g s (the polish on the %d whole logs)",
        len(win.experiments),
        w.length_s,
        len(problem.experiments),
    )
    return win


def _residuals(target, method: str):
    """The residual function of ``target`` that the ``least-squares`` polish needs
    (:meth:`~pamid.identification.problem.IdentificationProblem.residual_function`); None for
    the other methods, and where ``target`` has none (the polish then says so)."""
    return getattr(target, "residual_function", None) if method == "least-squares" else None


def _objective(problem, objective: str, warn: bool = True):
    """The problem the search, its polish and the step check's re-optimisation maximise
    (``ga.objective``): ``problem`` itself, or its copy scored by each signal's RMSE over its
    noise level (``problem`` when a signal's noise cannot be estimated, with a warning)."""
    if objective != "noise":
        return problem
    noise = problem.noise_weighted()
    if noise is None:
        if warn:
            _log.warning("ga.objective: noise: a signal never changes, so its noise is unknown; using the fitness")
        return problem
    return noise
