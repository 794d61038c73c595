"""Synthetic logs of any model: open-loop waveforms on its inputs, noisy sensors on its outputs.

Each input of the model gets a waveform of :class:`~pamid.synthesis.generate.Signal`
(``inputs:`` of a synth config or of one of its logs, amplitudes and offsets in the unit of the input's column in
``format``); the model is replayed with them by the identification's own simulator (RK4,
``step_ms``) and each output gets Gaussian noise of the standard deviation ``noise:`` gives
(in its column's unit). Randomness, in this order per log: the inputs' waveforms in the
model's input order, then the outputs' noise in the model's output order.
"""

from __future__ import annotations

import numpy as np

from pamid.errors import ConfigError, PamidError
from pamid.io.logs import signal_to_si
from pamid.sim.replay import Status, replay
from pamid.synthesis.generate import Signal
from pamid.synthesis.sensors import add_noise

__all__ = ["open_loop_logs"]


def open_loop_logs(cfg, model, theta_si: np.ndarray, rng: np.random.Generator, dt: float, substeps: int):
    """Yield ``(log spec, time (s), {signal: SI values})`` for each of ``cfg.logs``: the inputs as
    applied and the outputs as measured (noise added)."""
    fmt = cfg.format
    p_atm = getattr(model, "p_atm", 101_300.0)
    for name in tuple(model.inputs) + tuple(model.outputs):
        if name not in fmt.signals:
            raise ConfigError(
                f"signal {name!r} of model {model.name} is not mapped",
                where="format.signals",
                hint="map every input and output to a column and unit",
            )
    n = int(round(cfg.duration_s / dt)) + 1
    t = np.arange(n) * dt
    c, valid = model.pack(np.asarray(theta_si, dtype=float)[None, :])
    if not bool(valid[0]):
        raise PamidError(
            "the parameter set is physically invalid for the model",
            where="parameters",
            hint="check the values against the model's validity rules",
        )
    for spec in cfg.logs:
        u = np.empty((n, model.n_inputs))
        waves = cfg.waves(spec)
        for j, name in enumerate(model.inputs):
            if name not in waves:
                raise ConfigError(
                    f"no waveform for input {name!r} of model {model.name}",
                    where=f"logs.{spec.name}",
                    hint=f"give inputs: {{{', '.join(model.inputs)}}} (top level or per log)",
                )
            w = waves[name]
            sig = Signal(
                kind=w.kind,
                amplitude=w.amplitude,
                frequencies=tuple(w.frequencies_hz),
                f0=w.f0_hz,
                f1=w.f1_hz,
                hold_s=tuple(w.hold_s),
                offset=w.offset,
            )
            raw = sig.sample(t, rng)
            if w.minimum is not None or w.maximum is not None:
                raw = np.clip(
                    raw, -np.inf if w.minimum is None else w.minimum, np.inf if w.maximum is None else w.maximum
                )
            u[:, j] = signal_to_si(raw, fmt.signals[name], p_atm)
        y0 = {name: float(u[0, j]) for j, name in enumerate(model.inputs)}
        y0.update(
            {name: float(signal_to_si(np.array([v]), fmt.signals[name], p_atm)[0]) for name, v in cfg.initial.items()}
        )
        x0 = model.initial_state(y0, {}, c)
        r = replay(model, c, valid, x0, u, dt, substeps, record=True)
        if r.status[0] != Status.OK:
            raise PamidError(
                f"the synthetic run went {Status(int(r.status[0])).label} at sample {int(r.fail_sample[0])}",
                where=f"logs.{spec.name}",
                hint="lower the input amplitudes or check the parameters",
            )
        assert r.traces is not None  # recorded
        out = {name: u[:, j] for j, name in enumerate(model.inputs)}
        for j, name in enumerate(model.outputs):
            sc = fmt.signals[name]
            sigma = cfg.noise.get(name, 0.0)
            # noise in the column's unit: its SI size from the unit's factor (gauge offsets cancel)
            scale = float(signal_to_si(np.array([1.0]), sc, p_atm)[0] - signal_to_si(np.array([0.0]), sc, p_atm)[0])
            out[name] = add_noise(r.traces[:, j, 0], sigma * abs(scale), rng)
        yield spec, t, out
