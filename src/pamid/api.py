"""The library API behind the CLI: usable from a notebook.

>>> import pamid
>>> result = pamid.identify("configs/quickstart.yaml")      # doctest: +SKIP
>>> result.params["J_S"], result.fitness                     # doctest: +SKIP

Units: parameters in the paper's units (kg mm^2, mm, ...), errors in the fitness units of
the config (deg and kPa by default), time in seconds. Inside, everything is SI.
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pamid.config import IdentifyConfig, SynthConfig, load_identify_config, load_synth_config, read_yaml
from pamid.config.common import MIN_STEP_MS
from pamid.errors import ConfigError, ModelError, PamidError
from pamid.ga.checkpoint import fingerprint, fingerprint_settings
from pamid.ga.runner import Progress, inverse_loss, run_search
from pamid.identification.problem import FitnessSpec, IdentificationProblem
from pamid.io import units as U
from pamid.io.params import _DIMENSIONLESS, MISSING_HINT_CONFIG, check_physical, load_params, read_named_values
from pamid.models.arm import ARM_PARAMS
from pamid.models.base import ParamSpec
from pamid.sim.status import Status

__all__ = [
    "assess",
    "validate",
    "IdentificationResult",
    "SimulationResult",
    "ControlResult",
    "TuningResult",
    "build_problem",
    "identify",
    "simulate",
    "control",
    "tune_controller",
    "load_gains",
    "synth",
    "load_params",
    "check_physical",
    "Progress",
]

SIGNALS = ("theta1", "p_left", "p_right")

_log = logging.getLogger(__name__)


@dataclass
class SimulationResult:
    """Replay of the config's logs with one parameter set.

    Attributes
    ----------
    params : dict
        Parameters (paper units).
    fitness : float
        Eq. 20 fitness over all logs.
    rmse : dict
        Pooled RMSE per signal over all logs (fitness units).
    metrics : dict
        ``{"fitness": f, "logs": {NAME: {"rmse": {...}, "fit_percent": {...}}}}``.
    traces : DataFrame
        Columns ``log``, ``time_s``, ``<signal>_measured``, ``<signal>_simulated``.
    units : dict
        Unit of each signal.
    model : str
        The config's model (``pam-arm``, ``pam-joint``, ``cascaded-tanks``, a user's model).
    spec : ParamSpec
        The model's parameters (names, units, defaults, default bounds).
    signals : tuple of str
        The reported output signals, in report order.
    reference_label : str
        What the model's default parameter values are called in reports.
    step_check : dict or None
        The RK4 step of each log and its estimated error (:func:`check_steps`); identify adds
        the half-step comparison. None with ``simulator.step_check: off``, and for a physically
        invalid set or one of the worst fitness.
    initial_state : dict
        With ``simulator.initial_state: estimate``, the estimated first-sample values
        ``{LOG: {SIGNAL: value}}`` (fitness units); empty otherwise.
    """

    params: dict[str, float]
    fitness: float
    rmse: dict[str, float]
    metrics: dict
    traces: pd.DataFrame
    units: dict[str, str]
    model: str = "pam-arm"
    spec: ParamSpec = ARM_PARAMS
    signals: tuple[str, ...] = SIGNALS
    reference_label: str = "default"
    excursions: list | None = None
    step_check: dict | None = None
    initial_state: dict = field(default_factory=dict)


@dataclass(kw_only=True)
class GARecord:
    """What a GA run adds to a result.

    Attributes
    ----------
    history : DataFrame
        Per generation: ``generation``, ``best``, ``mean``, ``std``, ``evaluations``, ``elapsed_s``.
    success : bool
        False if the run was stopped early by a callback or found nothing finite.
    message : str
        Why the GA stopped.
    generations, evaluations : int
        GA counters (identify's evaluations include the polish's).
    elapsed_s : float
        Wall-clock time of the search (s).
    bounds : dict
        ``{name: (lower, upper)}`` searched (user units).
    seed : int
        The seed of the run.
    """

    history: pd.DataFrame = field(default_factory=pd.DataFrame)
    success: bool = True
    message: str = ""
    generations: int = 0
    evaluations: int = 0
    elapsed_s: float = 0.0
    bounds: dict = field(default_factory=dict)
    seed: int = 0


@dataclass
class IdentificationResult(SimulationResult, GARecord):
    """Outcome of :func:`identify`: a :class:`SimulationResult` and a :class:`GARecord`, plus

    Attributes
    ----------
    fixed : dict
        Parameters held fixed.
    polish : dict or None
        ``{"fitness_before", "fitness_after", "nfev"}`` when the polish ran (and
        ``"windows"``, their number, when the search ran on windows of the logs: its
        ``fitness_before`` is on them, ``fitness_after`` on the whole logs).
    step_check : dict or None
        The RK4 step of each log (:func:`check_steps`: ``"mode"``, ``"refined"``,
        ``"tolerance"``, ``"logs"``) and the identified set replayed with half of those steps:
        ``"step_ms"`` (the largest), ``"fitness"``, ``"fitness_half_step"``,
        ``"relative_change"``. A large change means the parameters make the model stiff for
        the step (the fit may exploit integration error).
    """

    fixed: dict = field(default_factory=dict)
    polish: dict | None = None
    uncertainty: Any = None
    uncertainty_note: str = ""
    residual_tests: dict | None = None
    validation: dict | None = None
    envelope: dict | None = None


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


def _set_threads(cfg: IdentifyConfig) -> None:
    if cfg.simulator.threads and cfg.simulator.backend == "numba":
        import numba

        numba.set_num_threads(min(cfg.simulator.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    if _log.isEnabledFor(logging.INFO):
        threads = 1
        if cfg.simulator.backend == "numba":
            import numba

            threads = numba.get_num_threads()
        _log.info(
            "simulator: %s backend, %d thread(s), RK4 step %g ms", cfg.simulator.backend, threads, cfg.simulator.step_ms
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


# ---------------------------------------------------------------- the search


def _negate(f: float) -> float:
    return -f


def _search(problem, cfg, *, polish_loss=None, **kw):
    """:func:`~pamid.ga.runner.run_search` on ``problem`` with the config's GA, islands and
    compute sections: in this process, or on the Dask cluster of ``cfg.compute`` (the
    problem sent to every worker once; same result). With ``ga.windows`` the global search
    runs on the logs cut into windows (:func:`_windows`) and the polish on the whole logs."""
    from pamid.compute import open_cluster

    g = cfg.ga
    islands = g.islands.options() if g.islands is not None else None
    method = g.polish.method if g.polish.enabled else None
    fixed = problem.ga_fixed()
    if g.method == "ga":  # the population's memory, before it is allocated
        from pamid.ga.budget import check_population

        signals = len(getattr(getattr(problem, "fitness_spec", None), "signals", ()) or (1,))
        check_population(g.population * (g.islands.count if g.islands is not None else 1), problem.dim, signals)
    polished = _objective(problem, g.objective)
    searched = _windows(polished, cfg) or polished
    if g.screen_generations and not hasattr(searched, "screening"):
        raise ConfigError(
            "ga.screen_generations screens identify's open-loop replays; the closed loop has no float32 form",
            where="ga.screen_generations",
            hint="remove ga.screen_generations from this config",
        )
    screening = searched.screening() if g.screen_generations else None
    with open_cluster(cfg.compute) as cluster:
        executor = polisher = batch = screen = None
        if screening is not None:
            screen = screening.evaluate
        if cluster is not None:
            if screening is not None:
                screen = cluster.chunk_evaluator(cluster.scatter(screening), takes_cutoff=g.cutoff_quantile is not None)
            objective = cluster.scatter(searched)
            if islands is not None and g.method == "ga":
                executor = cluster.island_executor(objective, g.options(), problem.dim, fixed)
                batch = cluster.chunk_evaluator(objective, takes_cutoff=g.cutoff_quantile is not None)
            else:
                executor = cluster.chunk_evaluator(objective, takes_cutoff=g.cutoff_quantile is not None)
            if method is not None:
                polisher = cluster.polisher(
                    objective if searched is polished else cluster.scatter(polished),
                    fixed,
                    method,
                    g.polish.maxiter,
                    polish_loss,
                    g.polish.cma_sigma0(),
                )
        run = run_search(
            searched.evaluate,
            problem.dim,
            g.options(),
            cfg.seed,
            fixed=fixed,
            checkpoint_every=g.checkpoint_every,
            polish_method=method,
            polish_maxiter=g.polish.maxiter,
            polish_sigma0=g.polish.cma_sigma0(),
            polish_loss=polish_loss,
            polish_evaluate=None if searched is polished else polished.evaluate,
            islands=islands,
            executor=executor,
            polisher=polisher,
            batch_evaluate=batch,
            method=g.method,
            cma=g.cma.options(),
            screen=screen,
            **kw,
        )
    if run.polish is not None and searched is not polished:
        run.polish["windows"] = len(searched.experiments)  # fitness_before is on them
    return run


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


def _trust(
    cfg: IdentifyConfig, problem: IdentificationProblem, values: np.ndarray, search_s: float, fitness: float
) -> dict:
    """What identify adds after the search: the uncertainty (covariance always when enabled, the
    profiles when ``uncertainty.profiles`` allows: ``auto`` runs them when the whole assessment is
    predicted to cost at most ``uncertainty.budget`` of the search's time), the residual tests,
    the validation logs' scores and the training envelope."""
    from pamid.identification.diagnostics import residual_tests, training_envelope
    from pamid.identification.uncertainty import assess, profile_candidates

    out: dict = {
        "envelope": training_envelope(problem),
        "validation": None,
        "uncertainty": None,
        "uncertainty_note": "",
    }
    ok = fitness > 0 and math.isfinite(fitness)
    out["residual_tests"] = residual_tests(problem, values) if ok else None
    uc = cfg.uncertainty
    if ok and uc.enabled:
        a = assess(problem, values, profiles=False)
        per = a.elapsed_s / max(a.evaluations, 1)
        predicted = a.elapsed_s + per * profile_candidates(problem, uc.grid)
        run_profiles = uc.profiles == "on" or (uc.profiles == "auto" and predicted <= uc.budget * search_s)
        if run_profiles:
            a = assess(problem, values, profiles=True, grid=uc.grid)
        else:
            out["uncertainty_note"] = (
                f"profiles not computed (predicted {predicted:.3g} s, over "
                f"{100 * uc.budget:g} % of the search's {search_s:.3g} s): run pamid assess"
            )
        a.search_s = search_s
        out["uncertainty"] = a
    if cfg.validation:
        out["validation"] = validate(cfg, values)
    return out


def validate(config: IdentifyConfig | str | Path, values) -> dict:
    """Score a parameter set (user units, ``(d,)`` or a mapping) on the config's ``validation:``
    logs: ``{"step_check", "fitness", "rmse", "logs": {NAME: {...}}, "residual_tests", "traces"}`` (fitness
    units; never fitted)."""
    from pamid.identification.diagnostics import residual_tests

    cfg = _as_config(config)
    if not cfg.validation:
        raise ConfigError(
            "the config has no validation logs",
            where="validation",
            hint="list held-out logs under validation: (same schema as experiments:)",
        )
    vcfg = cfg.model_copy(update={"experiments": list(cfg.validation)})
    problem = build_problem(vcfg)
    if isinstance(values, Mapping):
        values = problem.spec.from_dict(dict(values))
    values = _complete(vcfg, problem, np.asarray(values, dtype=float).reshape(-1)[: problem.n_model])
    problem, values, steps = check_steps(vcfg, problem, values)
    fitness, pooled, metrics, traces = _replay_report(problem, values)
    ok = fitness > 0 and math.isfinite(fitness)
    out = {
        "step_check": steps,
        "fitness": fitness,
        "rmse": pooled,
        "logs": metrics["logs"],
        "residual_tests": residual_tests(problem, values) if ok else None,
        "traces": traces,
    }
    if problem.initial:  # estimated on these logs with the model's parameters held
        out["initial_state"] = problem.initial_values(values)
    return out


def assess(
    config: IdentifyConfig | str | Path,
    params: Mapping[str, float] | str | Path,
    *,
    overrides: Mapping | None = None,
    profiles: bool = True,
    grid: int | None = None,
    defaults: bool = False,
):
    """The uncertainty of a parameter set on the config's training logs (see
    :func:`pamid.identification.uncertainty.assess`), with the residual tests and, when the
    config has them, the validation scores.

    ``params`` is read as :func:`simulate` reads it (``defaults``: a parameter file may leave
    parameters out, which take the model's defaults); every value must lie in the config's
    search range.

    Returns
    -------
    (Assessment, dict)
        The assessment (user units) and ``{"step_check", "residual_tests", "validation", "fitness"}``
        (the step check of :func:`check_steps`, without re-optimisation).
    """
    from pamid.identification.diagnostics import residual_tests
    from pamid.identification.uncertainty import assess as _assess

    cfg = _as_config(config, overrides)
    _set_threads(cfg)
    problem = build_problem(cfg)
    given, _ = _given_params(cfg, problem, params, defaults)
    values = problem.spec.from_dict(given)
    for name, v in cfg.forced().items():
        values[problem.spec.index(name)] = v
    _refuse_invalid(cfg, problem, values, str(params) if isinstance(params, (str, Path)) else "parameters")
    values = _complete(cfg, problem, values, params)
    lo, hi = problem.lower, problem.upper
    out = [n for i, n in enumerate(problem.names) if not lo[i] <= values[i] <= hi[i]]
    if out:
        raise ConfigError(
            f"parameter {out[0]} lies outside the config's search range",
            where=str(params),
            hint="assess a parameter set identified with this config",
        )
    problem, values, steps = check_steps(cfg, problem, values)
    a = _assess(problem, values, profiles=profiles, grid=grid or cfg.uncertainty.grid)
    fitness = float(problem.evaluate_params(values[None, :]).fitness[0])
    extra = {
        "step_check": steps,
        "fitness": fitness,
        "residual_tests": residual_tests(problem, values) if fitness > 0 else None,
        "validation": validate(cfg, values) if cfg.validation else None,
    }
    return a, extra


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


# ---------------------------------------------------------------- simulate


def _signal_names(cfg, problem: IdentificationProblem) -> set[str]:
    """The names an envelope may give ranges for: the model's inputs and outputs, and the
    report names of its outputs (the config's and the model's defaults)."""
    desc = cfg.descriptor
    return {*problem.model.inputs, *problem.model.outputs, *problem.fitness_spec.signals, *desc.report_units}


def _given_params(cfg, problem: IdentificationProblem, params, defaults: bool) -> tuple[dict, dict | None]:
    """The parameter values ``params`` gives (user units; a file read by :func:`load_params`, a
    mapping checked against the physical validity of its parameters) and the file's checked
    envelope (None for a mapping or a file without one)."""
    from pamid.identification.diagnostics import read_envelope

    if params is None:
        return {}, None
    if isinstance(params, (str, Path)):
        given = load_params(params, problem.spec, cfg.model_name, defaults=defaults)
        return given, read_envelope(params, _signal_names(cfg, problem))
    given = dict(params)
    for name in given:
        problem.spec.index(name)  # an unknown name: ModelError naming the known ones
    check_physical(problem.spec, {k: float(v) for k, v in given.items()})
    return given, None


def _refuse_invalid(cfg, problem: IdentificationProblem, values: np.ndarray, where: str) -> None:
    """A one-line ModelError when the model's :meth:`~pamid.models.base.Model.pack` refuses the
    parameter set ``values`` (user units): a rule between parameters, beyond the physical
    validity each declares (the arm's braid longer than its muscle)."""
    _, valid = problem.model.pack(problem.spec.to_si(np.asarray(values, dtype=float)[None, : problem.n_model]))
    if not bool(np.all(valid)):
        raise ModelError(
            f"the parameter set lies outside the physical validity of model {cfg.model_name}: "
            f"{type(problem.model).__name__}.pack refuses it",
            where=where,
            hint="every given value lies within its own limits, so a rule between parameters fails, or a value "
            f"the config forces; {type(problem.model).__name__}.pack documents the model's rules",
        )


def _warn_outside_range(problem: IdentificationProblem, values: np.ndarray, names, where: str) -> None:
    """One :class:`~pamid.errors.PamidWarning` naming the parameters of ``names`` whose values
    (user units) lie outside the config's search range."""
    import warnings

    from pamid.errors import PamidWarning

    out = []
    for i, p in enumerate(problem.spec):
        lo, hi, v = float(problem.lower[i]), float(problem.upper[i]), float(values[i])
        if p.name in names and not lo <= v <= hi:
            unit = f" {p.unit}" if p.unit not in _DIMENSIONLESS else ""
            out.append(f"{p.name} = {v:g}{unit} (range [{lo:g}, {hi:g}])")
    if out:
        warnings.warn(
            PamidWarning(f"{where}: outside the config's search range (simulated as given): {'; '.join(out)}"),
            stacklevel=3,
        )


def simulate(
    config: IdentifyConfig | str | Path,
    params: Mapping[str, float] | str | Path | None = None,
    *,
    overrides: Mapping | None = None,
    log: str | Path | list | tuple | None = None,
    defaults: bool = False,
) -> SimulationResult:
    """Replay the config's logs with one parameter set through the fitness's code path.

    Parameters
    ----------
    config : IdentifyConfig or path
        The experiment config (its model, constants and column mapping).
    params : mapping, path or None
        Parameter values in the model's user units, the path of a parameter file
        (:func:`load_params`: every parameter, unless ``defaults``), or None for the model's
        defaults (the arm: the paper's Table 4); names a mapping does not give take the default.
    overrides : mapping, optional
        Nested values merged over the config.
    log : path or list of paths, optional
        Replay these logs instead of the config's experiments, read with the config's column
        mapping (and the first experiment's ``format`` and ``resample``). For models other
        than the arm the measured outputs may be absent: the result then holds only the
        simulated outputs (NaN measured values, NaN fitness).
    defaults : bool
        A parameter file may leave parameters out: they take the model's defaults.

    Raises
    ------
    ModelError
        A value outside the physical validity of its parameter, or a set the model's
        :meth:`~pamid.models.base.Model.pack` refuses.

    Notes
    -----
    When ``params`` is a ``params.yaml`` with an ``envelope``, ``result.excursions`` lists where
    the logs leave it (:func:`pamid.identification.diagnostics.envelope_excursions`); empty inside.
    Given values outside the config's search range are replayed, with a
    :class:`~pamid.errors.PamidWarning` naming them.
    """
    cfg = _as_config(config, overrides)
    if log is not None:
        first = cfg.experiments[0]
        logs = [Path(x) for x in log] if isinstance(log, (list, tuple)) else [Path(log)]
        stems = [p.stem for p in logs]
        names = [st if stems.count(st) == 1 else f"{st}-{i + 1}" for i, st in enumerate(stems)]
        exps = [
            first.model_copy(update={"log": p, "name": n, "window": None}) for p, n in zip(logs, names, strict=True)
        ]
        cfg = cfg.model_copy(update={"experiments": exps})
    _set_threads(cfg)
    try:
        problem = build_problem(cfg, outputs_optional=log is not None)
    except PamidError as exc:
        if log is not None and "non-uniform sampling" in exc.what:
            raise type(exc)(
                exc.what,
                where=exc.where,
                hint="a --log file is read with the settings of the config's first experiment: set "
                "`resample: true` there to resample it onto a uniform grid, or fix the logger",
            ) from None
        raise
    given, env = _given_params(cfg, problem, params, defaults)
    values = problem.spec.from_dict(given)
    forced = cfg.forced()
    for name, v in forced.items():
        values[problem.spec.index(name)] = v
    where = f"{params}" if isinstance(params, (str, Path)) else "parameters"
    _refuse_invalid(cfg, problem, values, where)
    _warn_outside_range(problem, values, [n for n in given if n not in forced], where)
    values = _complete(cfg, problem, values, params)
    problem, values, steps = check_steps(cfg, problem, values)
    fitness, pooled, metrics, traces = _replay_report(problem, values)
    excursions = None
    if env is not None:
        from pamid.identification.diagnostics import envelope_excursions

        excursions = envelope_excursions(problem, env)
    return SimulationResult(
        params=problem.spec.as_dict(problem.model_values(values)),
        initial_state=problem.initial_values(values),
        fitness=fitness,
        rmse=pooled,
        metrics=metrics,
        traces=traces,
        units=_units(problem),
        model=cfg.model_name,
        reference_label=cfg.descriptor.reference_label,
        spec=problem.spec,
        signals=_signals(problem),
        excursions=excursions,
        step_check=steps,
    )


# ---------------------------------------------------------------- synth


def synth(
    config: SynthConfig | str | Path,
    *,
    overrides: Mapping | None = None,
    out_dir: str | Path | None = None,
    force: bool = False,
) -> list[Path]:
    """Write synthetic logs made from a parameter set and an excitation; returns their paths.

    The model's own generator (the arm: ``excitation:``) or, with ``inputs:``, open-loop
    waveforms on the model's inputs (:mod:`pamid.synthesis.openloop`). Every output file is
    checked before anything is simulated.
    """
    from pamid.errors import OutputError
    from pamid.io.logs import log_frame, write_log
    from pamid.sim.replay import substeps_for
    from pamid.synthesis import closed_loop_synth
    from pamid.synthesis.openloop import open_loop_logs

    cfg = (
        config if isinstance(config, SynthConfig) else load_synth_config(config, dict(overrides) if overrides else None)
    )
    desc = cfg.descriptor
    model = cfg.build_model()
    spec = model.params
    if isinstance(cfg.parameters, Path):
        given = load_params(cfg.parameters, spec, desc.name, missing_hint=MISSING_HINT_CONFIG)
    else:
        given = dict(cfg.parameters)
    theta_si = spec.to_si(spec.from_dict(given))
    rng = np.random.default_rng(cfg.seed)
    dt = cfg.sample_time_ms * 1e-3
    sub = substeps_for(dt, cfg.step_ms * 1e-3)
    out = Path(out_dir) if out_dir is not None else cfg.output_dir
    if out.exists() and not out.is_dir():
        raise OutputError(
            "output path exists and is not a directory", where=str(out), hint="give --out a folder for the logs"
        )
    targets = [lg.path if lg.path.is_absolute() else out / lg.path for lg in cfg.logs]
    from pamid.io.writers import owned_files, read_set

    for path in targets:
        if path.exists() and not force:
            raise OutputError("file exists", where=str(path), hint="pass --force to overwrite")
        entry = owned_files(read_set(path.parent)).get(path.name)
        if entry is not None and os.path.lexists(path):  # another command's result, not a log
            raise OutputError(
                f"is a result of pamid {entry.get('command') or 'a command'} in its run folder; synth does not "
                "overwrite results",
                where=str(path),
                hint="give the log another path or name",
            )
    make = open_loop_logs if cfg.open_loop else closed_loop_synth(desc)
    assert make is not None and cfg.format is not None  # the config's validation: a generator, a format
    p_atm = getattr(model, "p_atm", 101_300.0)
    paths = []
    for (_lg, time_s, signals), path in zip(make(cfg, model, theta_si, rng, dt, sub), targets, strict=True):
        paths.append(write_log(path, log_frame(cfg.format, time_s, signals, p_atm), force=force))
    return paths


# ---------------------------------------------------------------- control


@dataclass
class ControlResult:
    """A closed-loop run of one controller on the config's scenarios.

    Attributes
    ----------
    controller : str
        Controller type.
    gains : dict
        Gain values (user units).
    cost : float
        Weighted sum over scenarios of the tracked angle's RMSE (deg); lower is better.
    metrics : dict
        ``{"fitness": cost, "scenarios": {NAME: {TRACKED: {"rmse_deg", "max_deg"}, "saturation_fraction",
        "control_effort", "stable", ...}}}``; the arm adds ``theta2`` and ``contour``
        (``{"rmse_mm", "max_mm"}``) where they apply.
    traces : DataFrame
        Per scenario and sample: the plant adapter's columns (the arm: references, angles (deg),
        command, pressures (kPa), x, y (mm); the joint: angles, command and pressures (bar)).
    tracked : str
        Report name of the tracked angle (``theta1``, ``theta``).
    adapter : ClosedLoopAdapter
        The plant's closed-loop adapter (for reports and plots).
    excursions : list of dict or None
        Where the scenarios leave the training envelope of the plant's ``params.yaml``
        (:func:`pamid.identification.diagnostics.signal_excursions`; empty inside; also in
        ``metrics["envelope_excursions"]``); None when the plant's parameters do not come from a
        ``params.yaml`` with an envelope.
    """

    controller: str
    gains: dict[str, float]
    cost: float
    metrics: dict
    traces: pd.DataFrame
    tracked: str = "theta1"
    adapter: Any = field(default=None, repr=False)
    excursions: list | None = None


@dataclass
class TuningResult(ControlResult, GARecord):
    """Outcome of :func:`tune_controller`: a :class:`ControlResult` and a :class:`GARecord`."""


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
