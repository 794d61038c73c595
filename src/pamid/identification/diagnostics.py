"""After a fit: residual tests per log and the validity envelope of the training data.

Residual tests (the standard output-error checks): the autocorrelation of each signal's
residuals at lags 1..``lags`` (whiteness) and their cross-correlation with each input at
lags 0..``lags`` (input leading; independence), each against the 99 % band ``2.576 /
sqrt(T)`` of a white sequence. A test passes at the 99 % level of its portmanteau statistic
(Ljung-Box ``T (T + 2) sum_k rho_k^2 / (T - k)`` against chi-square with ``lags`` degrees
of freedom for whiteness; ``T sum_k r_k^2`` against chi-square with ``lags + 1`` for each
input), so that single lags touching the band by chance do not fail a white sequence.

The envelope: the range of every model input and measured output over the training logs,
in report units (angles in deg, pressures in kPa, other inputs as the model takes them).
A log or scenario outside it is extrapolation: :func:`envelope_excursions` names the signal
and by how much for the logs of an identification problem (``pamid simulate``),
:func:`signal_excursions` for any signals (SI) by name (the closed-loop scenarios of
``pamid control`` and ``pamid tune-controller``).
"""

from __future__ import annotations

import math
from collections.abc import Collection
from typing import Any

import numpy as np

from pamid.errors import ConfigError, shown
from pamid.identification.problem import IdentificationProblem
from pamid.identification.uncertainty import autocorrelation
from pamid.io import units as U

__all__ = [
    "residual_tests",
    "training_envelope",
    "envelope_excursions",
    "signal_excursions",
    "read_envelope",
    "excursion_text",
    "BAND_99",
]

#: the 99 % two-sided quantile of the standard normal (the correlation band is BAND_99 / sqrt(T))
BAND_99 = 2.5758293035489


def _crosscorrelation(r: np.ndarray, u: np.ndarray, lags: int) -> np.ndarray:
    """``corr(r_t, u_{t-k})`` for ``k = 0..lags`` (biased estimator); zeros for a constant input."""
    r = r - r.mean()
    u = u - u.mean()
    n = r.size
    den = math.sqrt(float(np.dot(r, r)) * float(np.dot(u, u)))
    if den == 0:
        return np.zeros(lags + 1)
    return np.array([float(np.dot(r[k:], u[: n - k])) for k in range(lags + 1)]) / den


def residual_tests(problem: IdentificationProblem, values, lags: int = 25) -> dict:
    """Whiteness and independence tests of the residuals of one parameter set (user units).

    Returns
    -------
    dict
        ``{LOG: {"pass": bool, "band": b, "signals": {SIGNAL: {"autocorrelation": [rho_1..],
        "whiteness_pass": bool, "cross_correlation": {INPUT: [...]}, "independence_pass": bool}}}}``.
    """
    # chi2.ppf(q, k) is 2 gammaincinv(k / 2, q), the same number, without importing scipy.stats (1.2 s)
    from scipy.special import gammaincinv

    res, _ = problem.residuals(np.asarray(values, dtype=float)[None, :])
    out = {}
    for e, r in zip(problem.experiments, res, strict=True):
        T = r.shape[0]
        L = max(1, min(lags, T // 4))
        band = BAND_99 / math.sqrt(T)
        sig: dict[str, Any] = {}
        for j, s in enumerate(problem.fitness_spec.signals):
            if not e.used[j]:
                continue
            rj = r[:, j, 0]
            if not np.all(np.isfinite(rj)):
                sig[s] = {
                    "autocorrelation": None,
                    "whiteness_pass": False,
                    "cross_correlation": {},
                    "independence_pass": False,
                }
                continue
            rho = autocorrelation(rj, L)[1:]
            q_white = float(T * (T + 2) * np.sum(rho**2 / (T - np.arange(1, L + 1))))
            cross, q_cross = {}, {}
            for k, name in enumerate(problem.model.inputs):
                u = e.inputs[:, k]
                if np.ptp(u) > 0:
                    c = _crosscorrelation(rj, u, L)
                    cross[name] = c.tolist()
                    q_cross[name] = float(T * np.sum(c**2))
            sig[s] = {
                "autocorrelation": rho.tolist(),
                "whiteness_pass": bool(q_white <= 2.0 * gammaincinv(L / 2, 0.99)),
                "cross_correlation": cross,
                "independence_pass": bool(all(v <= 2.0 * gammaincinv((L + 1) / 2, 0.99) for v in q_cross.values())),
            }
        ok = all(v["whiteness_pass"] and v["independence_pass"] for v in sig.values())
        out[e.name] = {"pass": bool(ok), "band": band, "signals": sig}
    return out


def _input_units(problem: IdentificationProblem) -> dict[str, tuple[str, float]]:
    """Report unit and factor from SI of each model input (angles in deg, pressures in kPa)."""
    out = {}
    for name in problem.model.inputs:
        q = problem.model.quantities.get(name)
        unit = {"angle": "deg", "pressure": "kPa"}.get(q or "", "")
        out[name] = (unit or "SI", 1.0 / U.factor(unit) if unit else 1.0)
    return out


def training_envelope(problem: IdentificationProblem) -> dict:
    """Ranges of the inputs and measured outputs over the problem's logs, in report units:
    ``{"inputs": {NAME: [lo, hi]}, "outputs": {SIGNAL: [lo, hi]}, "units": {NAME: unit},
    "model_names": {SIGNAL: OUTPUT}}`` (``SI``: the model's own unit; ``model_names``: the
    model's name of each reported output, e.g. the arm's ``p_left`` is ``p_a`` or ``p_b`` by
    the config's muscle mapping)."""
    units = _input_units(problem)
    env: dict = {"inputs": {}, "outputs": {}, "units": {}, "model_names": {}}
    for k, name in enumerate(problem.model.inputs):
        unit, f = units[name]
        u = np.concatenate([e.inputs[:, k] for e in problem.experiments]) * f
        env["inputs"][name] = [float(u.min()), float(u.max())]
        env["units"][name] = unit
    for j, s in enumerate(problem.fitness_spec.signals):
        ys = [e.measured[:, j] for e in problem.experiments if e.used[j]]
        if ys:
            y = np.concatenate(ys) * problem.fitness_spec.scales[j]
            env["outputs"][s] = [float(y.min()), float(y.max())]
            env["units"][s] = problem.fitness_spec.units[j]
            env["model_names"][s] = problem.model.outputs[j]
    return env


def _leaves(name, lo, hi, rng, unit, where, key="log", rel_tol=1e-9):
    a, b = rng
    tol = rel_tol * max(abs(a), abs(b), 1.0)
    out = []
    if lo < a - tol:
        out.append(
            {
                key: where,
                "signal": name,
                "side": "below",
                "by": float(a - lo),
                "value": float(lo),
                "range": [a, b],
                "unit": unit,
            }
        )
    if hi > b + tol:
        out.append(
            {
                key: where,
                "signal": name,
                "side": "above",
                "by": float(hi - b),
                "value": float(hi),
                "range": [a, b],
                "unit": unit,
            }
        )
    return out


def _from_si(unit: str) -> float:
    """The factor from SI to an envelope's unit (``SI``, none or a unit pamid does not convert: 1)."""
    from pamid.errors import PamidError

    if unit in ("", "SI"):
        return 1.0
    try:
        return 1.0 / U.factor(unit)
    except PamidError:
        return 1.0


def signal_excursions(where: str, signals, envelope: dict, key: str = "log") -> list[dict]:
    """Where ``signals`` leave ``envelope`` (a :func:`training_envelope`).

    Parameters
    ----------
    where : str
        The log's or scenario's name, recorded under ``key``.
    signals : mapping of str to array_like
        Values in SI by name: the model's input names, and its outputs by their report name or
        their model name (``envelope["model_names"]`` maps one to the other). Non-finite values
        (an unstable run) are left out; a signal the envelope has no range for is not checked.
    envelope : dict
        ``{"inputs", "outputs", "units"[, "model_names"]}``, ranges in the units of ``units``.
    key : str
        ``"log"`` or ``"scenario"``.

    Returns
    -------
    list of dict
        Per signal and side, ``{key, "signal", "side", "by", "value", "range", "unit"}`` (the
        envelope's units); empty inside.
    """
    units = envelope.get("units", {})
    aliases = envelope.get("model_names", {})
    out = []
    for section in ("inputs", "outputs"):
        for name, rng in (envelope.get(section) or {}).items():
            values = signals.get(name)
            if values is None:
                values = signals.get(aliases.get(name))
            if values is None or rng is None:
                continue
            unit = units.get(name, "SI")
            v = np.asarray(values, dtype=float)
            v = v[np.isfinite(v)] * _from_si(unit)
            if v.size:
                out += _leaves(name, float(v.min()), float(v.max()), rng, unit, where, key)
    return out


def envelope_excursions(problem: IdentificationProblem, envelope: dict) -> list[dict]:
    """Where the problem's logs leave ``envelope`` (a :func:`training_envelope`): per signal and
    side, ``{"log", "signal", "side", "by", "value", "range", "unit"}`` (the envelope's units);
    see :func:`signal_excursions`."""
    out = []
    for e in problem.experiments:
        signals = {name: e.inputs[:, k] for k, name in enumerate(problem.model.inputs)}
        signals.update({s: e.measured[:, j] for j, s in enumerate(problem.fitness_spec.signals) if e.used[j]})
        out += signal_excursions(e.name, signals, envelope)
    return out


#: the keys of an envelope (:func:`training_envelope`)
ENVELOPE_KEYS = ("inputs", "outputs", "units", "model_names")


def read_envelope(path, known: Collection[str] | None = None) -> dict | None:
    """The ``envelope`` of a ``params.yaml``, checked (None when the file has none).

    Parameters
    ----------
    path : str or Path
        The ``params.yaml``.
    known : collection of str, optional
        The signal names the envelope may give ranges for (the model's inputs, outputs and
        report names); a name that ``model_names`` maps to a known one is known too. None:
        any name.

    Returns
    -------
    dict or None
        ``{"inputs", "outputs", "units", "model_names"}`` as in the file (ranges in the units of
        ``units``).

    Raises
    ------
    ConfigError
        One line for a section that is not a mapping, an unknown key or signal, a range that
        is not ``[lo, hi]`` of two finite numbers with ``lo <= hi``, or a unit that is not a
        string pamid knows (or ``SI``).
    """
    from pamid.io.yamlfile import read_yaml

    env = read_yaml(path).get("envelope")
    if env is None:
        return None
    where = f"{path}: envelope"
    if not isinstance(env, dict):
        raise ConfigError(
            f"expected a mapping of {', '.join(ENVELOPE_KEYS)}, got {shown(env)}",
            where=where,
            hint="pamid identify writes the envelope of its training logs; remove the section or restore it",
        )
    for key in env:
        if key not in ENVELOPE_KEYS:
            raise ConfigError(f"unknown key {shown(key)}", where=where, hint=f"known: {', '.join(ENVELOPE_KEYS)}")
    sections = {}
    for key in ENVELOPE_KEYS:
        sec = env.get(key)
        if sec is None:
            sec = {}
        if not isinstance(sec, dict):
            raise ConfigError(f"expected a mapping of signal names, got {shown(sec)}", where=f"{where}.{key}")
        sections[key] = sec
    for key in ("units", "model_names"):
        for name, v in sections[key].items():
            if not isinstance(v, str):
                raise ConfigError(f"expected a string, got {shown(v)}", where=f"{where}.{key}.{name}")
    for name, unit in sections["units"].items():
        if unit not in ("", "SI") and not U.is_unit(unit):
            raise ConfigError(
                f"unknown unit {shown(unit)}",
                where=f"{where}.units.{name}",
                hint=f"SI (the model's own unit) or one of {', '.join(U.accepted_units())}",
            )
    aliases = sections["model_names"]
    for key in ("inputs", "outputs"):
        for name, rng in sections[key].items():
            at = f"{where}.{key}.{name}"
            if known is not None and name not in known and aliases.get(name) not in known:
                raise ConfigError(
                    f"unknown signal {shown(name)}",
                    where=at,
                    hint=f"the model's signals: {', '.join(sorted(known))}; "
                    "was the file identified with another model or config?",
                )
            if not (
                isinstance(rng, list)
                and len(rng) == 2
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in rng)
            ):
                raise ConfigError(f"a range must be [lo, hi], two numbers, got {shown(rng)}", where=at)
            try:
                lo, hi = float(rng[0]), float(rng[1])
            except OverflowError:
                raise ConfigError(f"a range must be [lo, hi] of finite numbers, got {shown(rng)}", where=at) from None
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ConfigError(f"a range must be [lo, hi] of finite numbers, got {shown(rng)}", where=at)
            if lo > hi:
                raise ConfigError(f"a range [lo, hi] must have lo <= hi, got {shown(rng)}", where=at)
    return env


def excursion_text(x: dict) -> str:
    """One phrase: ``log L: u_cmd reaches 0.93, 0.33 above the training range [-0.5, 0.6]``
    (``scenario S: ...`` for a closed-loop scenario)."""
    unit = f" {x['unit']}" if x["unit"] and x["unit"] != "SI" else ""
    where = f"scenario {x['scenario']}" if "scenario" in x else f"log {x['log']}"
    return (
        f"{where}: {x['signal']} reaches {x['value']:.4g}{unit}, {x['by']:.3g}{unit} {x['side']} the "
        f"training range [{x['range'][0]:.4g}, {x['range'][1]:.4g}]"
    )
