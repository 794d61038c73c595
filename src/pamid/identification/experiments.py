"""Logs into experiments: what a config's ``experiments:`` become for the simulator.

Each log is read through its column mapping (:func:`pamid.io.logs.load_log`, SI units),
then the model's descriptor (:mod:`pamid.models.registry`) says how its signals become the
model's inputs and measured outputs. The initial angular velocity, where the config asks
for it, is the smoothed derivative of each measured output at the first sample.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pamid.errors import ConfigError
from pamid.identification.data import Experiment
from pamid.io import units as U
from pamid.io.logs import load_log
from pamid.models.base import Model
from pamid.models.registry import ModelDescriptor, by_name

__all__ = ["build_experiments", "initial_slope", "check_quantities", "slopes", "window_experiments"]


def _fit_samples(n_samples: int, width_s: float, dt: float) -> int:
    """Samples of a Savitzky-Golay fit of degree 2 over ``width_s`` seconds at sample time
    ``dt`` (s): odd, at least 5, at most the signal's; 0 where the signal has fewer than 5."""
    n = min(n_samples, max(5, int(round(width_s / dt)) | 1))
    if n % 2 == 0:
        n -= 1
    return n if n >= 5 else 0


def initial_slope(theta: np.ndarray, dt: float) -> float:
    """Smoothed derivative (SI per s) of a signal at the first sample (Savitzky-Golay, 0.2 s)."""
    from scipy.signal import savgol_filter

    n = _fit_samples(len(theta), 0.2, dt)
    if not n:
        return 0.0
    return float(savgol_filter(theta[:n], n, 2, deriv=1, delta=dt, mode="interp")[0])


def slopes(y: np.ndarray, dt: float, width_s: float) -> np.ndarray:
    """Smoothed derivative (SI per s) of a signal at every sample: a centred Savitzky-Golay
    fit of degree 2 over ``width_s`` seconds (an odd number of samples, at least 5; one-sided
    within half a width of the ends). Zeros where the signal has fewer than 5 samples."""
    from scipy.signal import savgol_filter

    n = _fit_samples(len(y), width_s, dt)
    if not n:
        return np.zeros(len(y))
    return savgol_filter(y, n, 2, deriv=1, delta=dt, mode="interp")


def window_experiments(
    experiments: Sequence[Experiment], outputs: Sequence[str], length_s: float, slope_s: float
) -> list[Experiment]:
    """Every log cut into windows of about ``length_s`` seconds (multiple shooting).

    Window ``k`` of a log holds its samples ``k n`` to ``(k + 1) n`` (``n`` the samples in
    ``length_s``, at least 1): consecutive windows share one sample, so every step of the log
    is simulated once. A last window of fewer than ``n / 2`` steps joins the one before it.
    The first window starts as the log does (its :attr:`Experiment.dy0`); every other one
    from its measured first sample, with the time derivative of each measured output taken
    from a centred Savitzky-Golay fit (degree 2) of ``slope_s`` seconds of the whole log
    (:func:`slopes`). This suits models whose state follows from the measured outputs and
    their derivatives (:attr:`~pamid.models.base.Model.window_starts`).

    Parameters
    ----------
    experiments : sequence of Experiment
        The logs (SI).
    outputs : sequence of str
        The model's output names (the keys of :attr:`Experiment.dy0`).
    length_s : float
        Window length (s).
    slope_s : float
        Width of the fit that gives the derivatives at a window's start (s).

    Returns
    -------
    list of Experiment
        The windows, log after log, each named ``"<log>@<start>s"`` (start from the log's
        first sample).
    """
    out: list[Experiment] = []
    for e in experiments:
        t_len = e.measured.shape[0]
        n = max(1, int(round(length_s / e.dt)))
        starts = list(range(0, max(t_len - 1, 1), n))
        if len(starts) > 1 and (t_len - 1) - starts[-1] < n / 2:
            starts.pop()  # a short tail joins the window before it
        rates = (
            {}
            if len(starts) == 1
            else {name: slopes(e.measured[:, j], e.dt, slope_s) for j, name in enumerate(outputs) if e.used[j]}
        )
        for k, s in enumerate(starts):
            end = starts[k + 1] + 1 if k + 1 < len(starts) else t_len
            out.append(
                Experiment(
                    name=f"{e.name}@{e.time[s] - e.time[0]:g}s",
                    time=e.time[s:end],
                    dt=e.dt,
                    inputs=np.ascontiguousarray(e.inputs[s:end]),
                    measured=np.ascontiguousarray(e.measured[s:end]),
                    used=e.used,
                    dy0=dict(e.dy0) if k == 0 else {name: float(v[s]) for name, v in rates.items()},
                )
            )
    return out


def check_quantities(model: Model, fmt, where) -> None:
    """Each mapped model signal must be the quantity the model expects (an angle, a pressure...);
    checked on the column mapping, before the log is read (a clearer message than the loader's)."""
    for sig, sc in fmt.signals.items():
        want = model.quantities.get(sig)
        if want is not None and sc.quantity != want:
            raise ConfigError(
                f"signal {sig!r} of model {model.name} is a {want}, but its unit {sc.unit!r} is a {sc.quantity}",
                where=f"{where}, format.signals.{sig}",
                hint=f"give a {want} unit ({', '.join(U.accepted_units(want))})",
            )


def build_experiments(cfg, model: Model, desc: ModelDescriptor, outputs_optional: bool = False) -> list[Experiment]:
    """Load every log of an identify config and make it an :class:`Experiment` (SI).

    ``outputs_optional`` accepts logs without the measured outputs (to simulate them);
    models whose descriptor names its own log signals decide for themselves.
    """
    p_atm = getattr(model, "p_atm", 101_300.0)
    out = []
    for e in cfg.experiments:
        fmt = e.format or cfg.log_format
        check_quantities(model, fmt, e.log)
        if desc.log_signals is not None:
            required, optional = desc.log_signals(cfg, model, outputs_optional)
        else:
            required = model.inputs + (() if outputs_optional else model.outputs)
            optional = model.outputs if outputs_optional else ()
        log = load_log(
            e.log,
            fmt,
            name=e.name,
            window=e.window,
            resample=e.resample,
            p_atm=p_atm,
            required=required,
            optional=optional,
            inputs=model.inputs,
        )
        inputs, measured, used = (desc.experiment or by_name)(cfg, e, log, model)
        dy0 = {}
        if cfg.simulator.initial_velocity == "derivative":
            for j, name in enumerate(model.outputs):
                if used[j]:
                    dy0[name] = initial_slope(measured[:, j], log.dt)
        out.append(
            Experiment(
                name=log.name,
                time=log.time,
                dt=log.dt,
                inputs=np.ascontiguousarray(inputs, float),
                measured=np.ascontiguousarray(measured, float),
                used=np.asarray(used, dtype=bool),
                dy0=dy0,
            )
        )
    return out
