"""Closed-loop scenarios and the controller-tuning problem (the same GA as identify).

The tuning cost is the weighted sum over scenarios of the theta1 RMSE in degrees (the
paper's criterion); the GA maximises its negative. An unstable run costs ``inf``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from pamid.control import references as refs
from pamid.control.gains import ControllerSpec, to_internal
from pamid.control.loop import METRICS, LoopInputs, run_loop
from pamid.errors import ConfigError
from pamid.models.arm import ARM_PARAMS, ArmModel
from pamid.models.raxis import RAxis, TwoAxisPlant
from pamid.sim.status import Status

__all__ = ["Scenario", "build_scenarios", "TuningProblem"]


@dataclass
class Scenario:
    """One prepared closed-loop run (SI inside)."""

    name: str
    time: np.ndarray
    inputs: LoopInputs
    weight: float
    two_axis: bool
    circle: tuple[float, float, float] | None  # centre x, y and radius (m)
    xy_ref: np.ndarray | None


def _reference(rc, t, l2, l3):
    if rc.kind == "sine":
        return refs.sine(t, rc.amplitude * rc.scale, rc.frequency_hz, rc.offset * rc.scale), None, None
    if rc.kind == "multisine":
        return refs.multisine(t, [a * rc.scale for a in rc.amplitudes], rc.frequencies_hz,
                              offset=rc.offset * rc.scale), None, None
    if rc.kind == "step":
        return refs.step(t, rc.times_s, [v * rc.scale for v in rc.levels], rc.offset * rc.scale, rc.rise_s), None, None
    if rc.kind == "csv":
        tr, vr = refs.load_csv(rc.file, rc.time_column, rc.value_column, rc.unit)
        return refs.from_samples(t, tr, vr), None, None
    th1, th2, xy = refs.circle(t, (rc.centre_mm[0] * 1e-3, rc.centre_mm[1] * 1e-3), rc.radius_mm * 1e-3,
                               rc.period_s, math.radians(rc.phase_deg), l2, l3)
    return th1, th2, xy


def build_scenarios(cfg) -> list[Scenario]:
    """Prepare every scenario of a :class:`~pamid.io.control_config.ControlConfig`."""
    arm: ArmModel = cfg.constants.model()
    ra = cfg.plant.raxis
    raxis = RAxis(tau=ra.tau_s, p_max_gauge=ra.p_max_bar * 1e5, lever=ra.lever_mm * 1e-3,
                  stiffness=ra.stiffness_Nm_per_rad, preload=ra.preload_Nm, inertia=ra.inertia_kgm2,
                  damping=ra.damping_Nms_per_rad)
    nominal = ARM_PARAMS.from_dict(cfg.plant.parameters)
    plant_vals = nominal.copy()
    for name, pct in cfg.plant.mismatch_percent.items():
        plant_vals[ARM_PARAMS.index(name)] *= 1.0 + pct / 100.0
    ctrl_vals = ARM_PARAMS.from_dict(cfg.controller.model_parameters, base=nominal)
    c_ctrl, ok = replace(arm, payload=0.0).pack(ARM_PARAMS.to_si(ctrl_vals)[None, :])
    if not ok[0]:
        raise ConfigError("the controller's model parameters are physically invalid", where="controller.model_parameters")
    sim = cfg.simulation
    ts = sim.sample_time_ms * 1e-3
    substeps = max(1, int(math.ceil(ts / (sim.step_ms * 1e-3) - 1e-9)))
    t2 = cfg.theta2_controller
    g2_base = [t2.kp, t2.ki, t2.kd, t2.tf_s, 180.0 / math.pi if t2.error_unit == "deg" else 1.0]
    out = []
    for index, sc in enumerate(cfg.scenarios):
        duration = sc.duration_s or sim.duration_s
        t = np.arange(int(round(duration / ts)) + 1) * ts
        try:
            ref1, ref2, xy = _reference(sc.reference, t, arm.link2, arm.link3)
        except ConfigError as exc:
            raise ConfigError(exc.what, where=f"{cfg.source}: scenarios[{index}].reference ({sc.name})",
                              hint=exc.hint) from None
        two_axis = ref2 is not None
        if ref2 is None:
            ref2 = refs.step(t, [], [], initial=math.radians(sc.theta2_deg))
        plant = TwoAxisPlant(arm=replace(arm, payload=arm.payload + sc.payload_kg), raxis=raxis)
        c_plant, ok = plant.pack(ARM_PARAMS.to_si(plant_vals)[None, :], active=two_axis)
        if not ok[0]:
            raise ConfigError("the plant parameters are physically invalid", where="plant")
        on = sim.start_on_reference
        th2_0 = float(ref2[0, 0])
        p2_0 = raxis.pressure_for(th2_0, arm.p_atm) if two_axis else arm.p_atm
        g2 = np.array(g2_base + [(p2_0 - arm.p_atm) / 1e5])  # the theta2 PID starts at the holding pressure
        x0 = np.array([ref1[0, 0] if on else 0.0, ref1[1, 0] if on else 0.0,
                       sim.initial_pressure_kPa[0] * 1e3, sim.initial_pressure_kPa[1] * 1e3,
                       th2_0, ref2[1, 0] if (on and two_axis) else 0.0, p2_0])
        rng = np.random.default_rng([cfg.seed, index])
        noise = rng.normal(0.0, cfg.sensors.pressure_noise_kPa * 1e3, size=(t.size, 2)) \
            if cfg.sensors.pressure_noise_kPa > 0 else None
        counts = cfg.sensors.encoder_counts_per_rev
        q = 2.0 * math.pi / counts if counts else 0.0
        circ = None
        if sc.reference.kind == "circle":
            rc = sc.reference
            circ = (rc.centre_mm[0] * 1e-3, rc.centre_mm[1] * 1e-3, rc.radius_mm * 1e-3)
        inp = LoopInputs(ref1=np.ascontiguousarray(ref1.T), ref2=np.ascontiguousarray(ref2.T), x0=x0,
                         c_plant=c_plant[:, 0], c_ctrl=c_ctrl[:, 0], g2=g2, ts=ts, substeps=substeps,
                         quantum1=q, quantum2=q if two_axis else 0.0, pressure_noise=noise,
                         velocity=1 if cfg.sensors.velocity == "difference" else 0,
                         tau_load=np.full(t.size, sc.tau_load_Nm),
                         circle=np.array([1.0, *circ, 0.0]) if circ else None)
        out.append(Scenario(sc.name, t, inp, sc.weight, two_axis, circ, xy))
    return out


class TuningProblem:
    """Tune one controller's gains over scenarios.

    Parameters
    ----------
    spec : ControllerSpec
        The controller type.
    scenarios : list of Scenario
    lower, upper : ndarray, shape (G,)
        Gain bounds (user units).
    fixed : dict
        Gains held at a value.
    error_unit : {"rad", "deg"}
        PID error unit.
    """

    def __init__(self, spec: ControllerSpec, scenarios, lower, upper, fixed=None, error_unit="rad"):
        self.spec = spec
        self.scenarios = list(scenarios)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.fixed = dict(fixed or {})
        self.error_unit = error_unit

    @property
    def dim(self) -> int:
        return len(self.spec.gains)

    def ga_fixed(self) -> dict[int, float]:
        out = {}
        for i, name in enumerate(self.spec.gains):
            width = self.upper[i] - self.lower[i]
            if name in self.fixed:
                out[i] = 0.0 if width == 0 else float((self.fixed[name] - self.lower[i]) / width)
            elif width == 0:
                out[i] = 0.0
        return out

    def decode(self, genomes) -> np.ndarray:
        g = np.atleast_2d(np.asarray(genomes, dtype=float))
        vals = self.lower + g * (self.upper - self.lower)
        for name, v in self.fixed.items():
            vals[:, self.spec.gains.index(name)] = v
        return vals

    def encode(self, values) -> np.ndarray:
        v = np.atleast_2d(np.asarray(values, dtype=float))
        width = np.where(self.upper > self.lower, self.upper - self.lower, 1.0)
        return np.clip((v - self.lower) / width, 0.0, 1.0)

    def cost(self, values) -> tuple[np.ndarray, np.ndarray]:
        """Weighted sum of theta1 RMSEs (deg) ``(n,)`` and per-scenario RMSEs ``(n, S)``."""
        internal = to_internal(self.spec, values, self.error_unit)
        per = np.empty((internal.shape[1], len(self.scenarios)))
        for j, s in enumerate(self.scenarios):
            per[:, j] = np.degrees(run_loop(self.spec.law, internal, s.inputs).rmse("sse1"))
        w = np.array([s.weight for s in self.scenarios])
        return np.sum(np.where(w > 0, per * w, 0.0), axis=1), per

    def evaluate(self, genomes) -> np.ndarray:
        """GA objective: minus the cost (to maximise); unstable -> -inf."""
        c, _ = self.cost(self.decode(genomes))
        return np.where(np.isfinite(c), -c, -np.inf)

    def report(self, values) -> tuple[float, dict, pd.DataFrame]:
        """Cost, metrics dict (per scenario, user units) and traces of one gain set ``(G,)``."""
        internal = to_internal(self.spec, np.atleast_2d(values), self.error_unit)
        scen = {}
        frames = []
        total = 0.0
        for s in self.scenarios:
            r = run_loop(self.spec.law, internal, s.inputs, record=True)
            m = r.metrics[:, 0]
            ok = r.status[0] == Status.OK
            rm1 = float(np.degrees(r.rmse("sse1")[0]))
            total += s.weight * rm1 if s.weight > 0 else 0.0
            entry = {"theta1": {"rmse_deg": rm1, "max_deg": float(np.degrees(m[1])) if ok else math.inf},
                     "saturation_fraction": float(m[METRICS.index("saturated")] / r.n_samples),
                     "control_effort": float(m[METRICS.index("effort")] / r.n_samples),
                     "stable": bool(ok)}
            if s.two_axis:
                entry["theta2"] = {"rmse_deg": float(np.degrees(r.rmse("sse2")[0])),
                                   "max_deg": float(np.degrees(m[3])) if ok else math.inf}
            if s.circle is not None:
                entry["contour"] = {"rmse_mm": float(r.rmse("sse_contour")[0] * 1e3),
                                    "max_mm": float(m[5] * 1e3) if ok else math.inf}
            scen[s.name] = entry
            tr = r.traces[:, :, 0]
            df = pd.DataFrame({
                "scenario": s.name, "time_s": s.time,
                "theta1_ref_deg": np.degrees(s.inputs.ref1[:, 0]), "theta1_deg": np.degrees(tr[:, 0]),
                "theta2_ref_deg": np.degrees(s.inputs.ref2[:, 0]), "theta2_deg": np.degrees(tr[:, 1]),
                "u_cmd": tr[:, 2], "p_a_kPa": tr[:, 3] / 1e3, "p_b_kPa": tr[:, 4] / 1e3, "p2_kPa": tr[:, 5] / 1e3,
                "x_mm": tr[:, 6] * 1e3, "y_mm": tr[:, 7] * 1e3,
            })
            if s.xy_ref is not None:
                df["x_ref_mm"] = s.xy_ref[0] * 1e3
                df["y_ref_mm"] = s.xy_ref[1] * 1e3
            frames.append(df)
        return total, scen, pd.concat(frames, ignore_index=True)
