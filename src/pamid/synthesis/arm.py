"""Synthetic logs of the paper's arm: an open-loop valve command or a PID on the measured
angle (``excitation:``), an encoder and noisy pressure sensors (``sensors:``)."""

from __future__ import annotations

import math

import numpy as np

from pamid.errors import PamidError
from pamid.synthesis.generate import PID, Signal, generate

__all__ = ["arm_logs"]


def arm_logs(cfg, model, theta_si: np.ndarray, rng: np.random.Generator, dt: float, substeps: int):
    """Yield ``(log spec, time (s), {signal: SI values})`` for each of ``cfg.logs``: the command,
    the quantised angle and the noisy pressures under the config's muscle mapping."""
    ex = cfg.excitation
    ref = ex.reference
    closed = ex.kind == "pid"
    amp = math.radians(ref.amplitude) if closed else ref.amplitude
    off = math.radians(ref.offset) if closed else ref.offset
    wave = Signal(
        kind=ref.kind if closed else ex.kind,
        amplitude=amp,
        frequencies=tuple(ref.frequencies_hz),
        f0=ref.f0_hz,
        f1=ref.f1_hz,
        hold_s=tuple(ref.hold_s),
        offset=off,
    )
    pid = PID(ex.pid.kp, ex.pid.ki, ex.pid.kd, ex.pid.tau_d_s) if closed else None
    for spec in cfg.logs:
        run = generate(
            model,
            theta_si,
            theta2=spec.theta2_rad,
            duration=cfg.duration_s,
            dt=dt,
            substeps=substeps,
            excitation=wave,
            pid=pid,
            p0=(cfg.initial_pressure_kPa[0] * 1e3, cfg.initial_pressure_kPa[1] * 1e3),
            counts_per_rev=cfg.sensors.encoder_counts_per_rev,
            pressure_noise=cfg.sensors.pressure_noise_kPa * 1e3,
            rng=rng,
        )
        if not run.ok:
            raise PamidError(
                "the synthetic run went unstable",
                where=f"logs.{spec.name}",
                hint="lower the excitation amplitude or the PID gains",
            )
        press = {"a": run.p_a, "b": run.p_b}
        yield (
            spec,
            run.time,
            {
                "command": run.command,
                "theta1": run.theta1,
                "p_left": press[cfg.muscles.left],
                "p_right": press[cfg.muscles.right],
            },
        )
