"""Closed-loop scenarios and the controller-tuning problem (the same GA as identify).

The tuning cost is the weighted sum over scenarios of the tracked state's RMSE in its report
unit (an angle's in degrees: the paper's criterion); the GA maximises its negative. An unstable run costs ``inf``.
The plant-specific parts (how a config's scenarios become kernel inputs, what a report
adds) come from the plant's :class:`~pamid.control.adapter.ClosedLoopAdapter`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pamid.control import references as refs
from pamid.control.gains import ControllerSpec, to_internal
from pamid.control.loop import run_loop
from pamid.errors import ConfigError
from pamid.ga.box import BoxProblem
from pamid.sim.status import Status

__all__ = ["Scenario", "build_scenarios", "TuningProblem", "timing", "reference_jet", "scenario_time"]


@dataclass
class Scenario:
    """One prepared closed-loop run (SI inside).

    ``inputs`` is the kernel's :class:`~pamid.control.loop.PlantInputs`; ``info`` holds what
    the plant's adapter keeps for its report (the arm: whether theta2 moves, the circle).
    """

    name: str
    time: np.ndarray
    inputs: object
    weight: float
    info: dict = field(default_factory=dict)


def timing(cfg) -> tuple[float, int]:
    """``(ts [s], substeps)`` of a control config: RK4 steps of at most ``simulation.step_ms``."""
    sim = cfg.simulation
    ts = sim.sample_time_ms * 1e-3
    return ts, max(1, int(math.ceil(ts / (sim.step_ms * 1e-3) - 1e-9)))


def scenario_time(cfg, sc) -> np.ndarray:
    """The sample instants (s) of one scenario: round(duration / Ts) + 1 samples from 0."""
    ts, _ = timing(cfg)
    duration = sc.duration_s or cfg.simulation.duration_s
    return np.arange(int(round(duration / ts)) + 1) * ts


def reference_jet(rc, t, scale: float | None = None) -> np.ndarray:
    """The jet ``(4, T)`` (SI: rad for an angle) of a single-signal reference (sine, multisine,
    step, csv); ``scale`` is the factor to SI of its values (default: the angle unit's)."""
    rc = rc if scale is None else _Scaled(rc, scale)
    if rc.kind == "sine":
        return refs.sine(t, rc.amplitude * rc.scale, rc.frequency_hz, rc.offset * rc.scale)
    if rc.kind == "multisine":
        return refs.multisine(t, [a * rc.scale for a in rc.amplitudes], rc.frequencies_hz, offset=rc.offset * rc.scale)
    if rc.kind == "step":
        return refs.step(t, rc.times_s, [v * rc.scale for v in rc.levels], rc.offset * rc.scale, rc.rise_s)
    if rc.kind == "csv":
        tr, vr = refs.load_csv(rc.file, rc.time_column, rc.value_column, rc.unit, scale)
        return refs.from_samples(t, tr, vr)
    raise ConfigError(
        f"a {rc.kind} reference needs a plant with two axes",
        where="reference",
        hint="use a sine, multisine, step or csv reference",
    )


class _Scaled:
    """A reference config read with another factor to SI."""

    def __init__(self, rc, scale: float) -> None:
        self._rc, self.scale = rc, scale

    def __getattr__(self, name: str):
        return getattr(self._rc, name)


def build_scenarios(cfg) -> list[Scenario]:
    """Prepare every scenario of a :class:`~pamid.config.control.ControlConfig` (the
    plant's adapter does it)."""
    return list(cfg.adapter.scenarios(cfg))


class TuningProblem(BoxProblem):
    """Tune one controller's gains over scenarios (a :class:`~pamid.ga.box.BoxProblem` over
    the gains: bounds, fixed values and the genome mapping).

    Parameters
    ----------
    spec : ControllerSpec
        The controller type.
    scenarios : list of Scenario
    lower, upper : ndarray, shape (G,)
        Gain bounds (user units).
    fixed : dict
        Gains held at a value.
    error_unit : str
        PID error unit (rad or deg; a plant whose adapter fixes the error unit uses its own).
    """

    def __init__(self, spec: ControllerSpec, scenarios, lower, upper, fixed=None, error_unit="rad"):
        super().__init__(spec.gains, lower, upper, fixed, where="controller")
        self.spec = spec
        self.scenarios = list(scenarios)
        ad = self.scenarios[0].inputs.adapter if self.scenarios else None
        self.error_unit = getattr(ad, "error_unit", None) or error_unit

    @property
    def adapter(self):
        """The plant's closed-loop adapter."""
        return self.scenarios[0].inputs.adapter

    def cost(self, values) -> tuple[np.ndarray, np.ndarray]:
        """Weighted sum of the tracked state's RMSEs (its report unit: deg for an angle) ``(n,)``
        and per-scenario RMSEs ``(n, S)``."""
        internal = to_internal(self.spec, values, self.error_unit)
        per = np.empty((internal.shape[1], len(self.scenarios)))
        for j, s in enumerate(self.scenarios):
            per[:, j] = self.adapter.to_report(run_loop(self.spec.law, internal, s.inputs).rmse())
        w = np.array([s.weight for s in self.scenarios])
        return np.sum(np.where(w > 0, per * w, 0.0), axis=1), per

    def evaluate(self, genomes) -> np.ndarray:
        """GA objective: minus the cost (to maximise); unstable -> -inf."""
        c, _ = self.cost(self.decode(genomes))
        return np.where(np.isfinite(c), -c, -np.inf)

    def report(self, values) -> tuple[float, dict, pd.DataFrame]:
        """Cost, metrics dict (per scenario, user units) and traces of one gain set ``(G,)``."""
        internal = to_internal(self.spec, np.atleast_2d(values), self.error_unit)
        ad = self.adapter
        scen = {}
        frames = []
        total = 0.0
        for s in self.scenarios:
            r = run_loop(self.spec.law, internal, s.inputs, record=True)
            m = r.metrics[:, 0]
            ok = r.status[0] == Status.OK
            rm1 = float(ad.to_report(r.rmse()[0]))
            total += s.weight * rm1 if s.weight > 0 else 0.0
            unit = ad.tracked_unit
            entry = {
                ad.tracked: {f"rmse_{unit}": rm1, f"max_{unit}": float(ad.to_report(m[1])) if ok else math.inf},
                "saturation_fraction": float(r.saturation_fraction[0]),
                "control_effort": float(r.effort[0]),
                "stable": bool(ok),
            }
            extra, cols = ad.report(s, r)
            entry.update(extra)
            scen[s.name] = entry
            frames.append(pd.DataFrame({"scenario": s.name, "time_s": s.time, **cols}))
        return total, scen, pd.concat(frames, ignore_index=True)
