"""Make synthetic logs from a parameter set and an excitation.

Open-loop excitations drive the valve command directly; the ``pid`` excitation closes a
PID loop on the *measured* (quantised) angle around a reference and logs the command it
applied, as a rig's data logger would. The plant is integrated with the same RK4 and
model kernels as the identification, one sample at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pamid.errors import ConfigError
from pamid.models.base import Model
from pamid.sim.replay import advance
from pamid.synthesis.excitation import chirp, multisine, random_steps
from pamid.synthesis.sensors import add_noise, quantise_angle

__all__ = ["Signal", "PID", "SynthRun", "generate"]


@dataclass(frozen=True)
class Signal:
    """A waveform: ``kind`` in {"multisine", "chirp", "steps", "sine"}; amplitude in the
    unit of its use (valve command in [-1, 1], or reference angle in rad)."""

    kind: str = "multisine"
    amplitude: float = 0.2
    frequencies: tuple[float, ...] = (0.05, 0.11, 0.19, 0.31, 0.5)
    f0: float = 0.05
    f1: float = 1.0
    hold_s: tuple[float, float] = (0.5, 2.0)
    offset: float = 0.0

    def sample(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Values at ``t`` (s)."""
        if self.kind == "multisine":
            return multisine(t, self.amplitude, self.frequencies, rng, self.offset)
        if self.kind == "sine":
            return self.offset + self.amplitude * np.sin(2 * math.pi * self.frequencies[0] * (t - t[0]))
        if self.kind == "chirp":
            return chirp(t, self.amplitude, self.f0, self.f1, self.offset)
        if self.kind == "steps":
            return random_steps(t, self.amplitude, self.hold_s, rng, self.offset)
        raise ConfigError(
            f"unknown excitation kind {self.kind!r}",
            where="excitation.kind",
            hint="use multisine, sine, chirp, steps or pid",
        )


@dataclass(frozen=True)
class PID:
    """Parallel PID on the angle error (rad), output in valve units [-1, 1].

    ``u = kp e + ki int(e) + kd de/dt``, derivative through a first-order filter of time
    constant ``tau_d`` (s), integration stopped while the output saturates (anti-windup).
    """

    kp: float = 1.0
    ki: float = 0.5
    kd: float = 0.0
    tau_d: float = 0.02


@dataclass
class SynthRun:
    """One synthetic log (SI): time (s), command (normalised), true and measured signals."""

    time: np.ndarray
    command: np.ndarray
    reference: np.ndarray | None
    theta1_true: np.ndarray
    theta1: np.ndarray
    p_a: np.ndarray
    p_b: np.ndarray
    ok: bool


def generate(
    model: Model,
    theta_si: np.ndarray,
    *,
    theta2: float,
    duration: float,
    dt: float,
    substeps: int,
    excitation: Signal,
    pid: PID | None,
    p0: tuple[float, float],
    counts_per_rev: int | None,
    pressure_noise: float,
    rng: np.random.Generator,
) -> SynthRun:
    """Simulate one log of the arm.

    Parameters
    ----------
    model : Model
        The arm model (states theta1, omega, p_a, p_b; inputs u_cmd, theta2, tau_load).
    theta_si : ndarray, shape (d,)
        Parameters (SI).
    theta2 : float
        Fold angle of the run (rad): 0 short, pi long.
    duration, dt : float
        Log length and sample time (s).
    substeps : int
        RK4 steps per sample.
    excitation : Signal
        The valve command (open loop, ``pid is None``) or the angle reference (rad).
    pid : PID or None
        Closed-loop controller; None for open loop.
    p0 : (float, float)
        Initial absolute pressures of muscles a and b (Pa).
    counts_per_rev : int or None
        Encoder resolution for the logged (and fed back) angle.
    pressure_noise : float
        Standard deviation of the logged pressures' noise (Pa).
    rng : numpy.random.Generator
        The only source of randomness.
    """
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    c, valid = model.pack(np.asarray(theta_si, dtype=float)[None, :])
    if not valid[0]:
        raise ConfigError(
            "the parameter set is physically invalid",
            where="parameters",
            hint="check b > L0 + r * 15 deg, D > 0, J > 0",
        )
    wave = excitation.sample(t, rng)
    x = np.array([[0.0], [0.0], [p0[0]], [p0[1]]])
    cmd = np.zeros(n)
    th_true = np.zeros(n)
    th_meas = np.zeros(n)
    pa = np.zeros(n)
    pb = np.zeros(n)
    integ = 0.0
    e_prev = 0.0
    dfilt = 0.0
    ok = True
    for k in range(n):
        th_true[k] = x[0, 0]
        th_meas[k] = quantise_angle(x[0, 0], counts_per_rev)
        pa[k], pb[k] = x[2, 0], x[3, 0]
        if pid is None:
            u = float(np.clip(wave[k], -1.0, 1.0))
        else:
            e = wave[k] - th_meas[k]
            if k:
                dfilt += ((e - e_prev) / dt - dfilt) * dt / (pid.tau_d + dt)
            e_prev = e
            trial = integ + e * dt
            u_raw = pid.kp * e + pid.ki * trial + pid.kd * dfilt
            if abs(u_raw) <= 1.0:
                integ = trial
            u = float(np.clip(pid.kp * e + pid.ki * integ + pid.kd * dfilt, -1.0, 1.0))
        cmd[k] = u
        if k + 1 < n:
            x = advance(model, x, np.array([u, theta2, 0.0]), c, dt, substeps)
            if not bool(type(model).check(x, c, 0)):
                ok = False
                break
    pa_meas = add_noise(pa, pressure_noise, rng)
    pb_meas = add_noise(pb, pressure_noise, rng)
    return SynthRun(
        time=t,
        command=cmd,
        reference=wave if pid is not None else None,
        theta1_true=th_true,
        theta1=th_meas,
        p_a=pa_meas,
        p_b=pb_meas,
        ok=ok,
    )
