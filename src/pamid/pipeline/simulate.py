"""``pamid simulate``: one parameter set replayed on a config's logs."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pamid.config import IdentifyConfig
from pamid.errors import ModelError, PamidError
from pamid.identification.problem import IdentificationProblem
from pamid.io.params import _DIMENSIONLESS, check_physical, load_params
from pamid.pipeline.problem import _as_config, _complete, _replay_report, _signals, _units, build_problem
from pamid.pipeline.results import SimulationResult
from pamid.pipeline.search import _set_threads
from pamid.pipeline.steps import check_steps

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
