"""Logs into experiments: what a config's ``experiments:`` become for the simulator.

Each log is read through its column mapping (:func:`pamid.io.logs.load_log`, SI units),
then the model's descriptor (:mod:`pamid.models.registry`) says how its signals become the
model's inputs and measured outputs. The initial angular velocity, where the config asks
for it, is the smoothed derivative of each measured output at the first sample.
"""

from __future__ import annotations

import numpy as np

from pamid.errors import ConfigError
from pamid.identification.problem import Experiment
from pamid.io import units as U
from pamid.io.logs import load_log
from pamid.models.base import Model
from pamid.models.registry import ModelDescriptor, by_name

__all__ = ["build_experiments", "initial_slope", "check_quantities"]


def initial_slope(theta: np.ndarray, dt: float) -> float:
    """Smoothed derivative (SI per s) of a signal at the first sample (Savitzky-Golay, 0.2 s)."""
    from scipy.signal import savgol_filter

    n = min(len(theta), max(5, int(round(0.2 / dt)) | 1))
    if n % 2 == 0:
        n -= 1
    if n < 5:
        return 0.0
    return float(savgol_filter(theta[:n], n, 2, deriv=1, delta=dt, mode="interp")[0])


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
