"""What a fit is worth: residual tests, parameter uncertainty, held-out logs and the training envelope."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from pamid.config import IdentifyConfig
from pamid.errors import ConfigError
from pamid.identification.problem import IdentificationProblem
from pamid.pipeline.problem import _as_config, _complete, _replay_report, build_problem
from pamid.pipeline.search import _set_threads
from pamid.pipeline.simulate import _given_params, _refuse_invalid
from pamid.pipeline.steps import check_steps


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
