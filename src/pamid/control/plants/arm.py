"""The closed loop of the arm (:mod:`~pamid.control.plants.two_axis`): its adapter.

The theta1 controller's valve command u_cmd in [-1, 1]; the theta2 axis driven by its own PID
(a pressure command, bar gauge) on the measured theta2; an external torque on theta1. Sensors
y = (theta1, omega1, p_a, p_b, theta2): encoder quantisation of both angles, additive noise on
the pressures, omega exact or by backward difference of the measured angle. Extra metrics: the
theta2 error and the contour error of a circle; traces: theta1, theta2, u_cmd, p_a, p_b, p2
and the end point x, y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field, field_validator

from pamid.control.adapter import ClosedLoopAdapter
from pamid.control.laws import pid_update
from pamid.control.plants.arm_hardware import Hardware, HardwarePlant
from pamid.control.plants.two_axis import ACTIVE, PMAX2, RAxis, TwoAxisPlant
from pamid.models.arm import (
    ARM_PARAMS,
    L2,
    L3,
    ArmModel,
)
from pamid.models.base import kernel
from pamid.models.ops import inlined
from pamid.sim.status import Status

__all__ = ["TwoAxisInputs", "arm_closed_loop", "arm_scenarios", "arm_report", "hardware_closed_loop"]

#: the scenario parameters (``PlantInputs.params``) of a two-axis run
KP2, KI2, KD2, TF2, SCALE2, P2_START, Q1, Q2, VELOCITY, CIRCLE, XC, YC, RADIUS = range(13)
#: the per-sample signals (``PlantInputs.signals``): the theta2 reference, the pressure noise, the load
SIG_REF2, SIG_NOISE_A, SIG_NOISE_B, SIG_TAU = range(4)


@njit(cache=True, nogil=True)
def _theta2_pid(error, state, kp, ki, kd, tf, ts, p_max_bar):
    """theta2 PID in bar (gauge) per error unit; anti-windup at the regulator's range."""
    return pid_update(error, state, kp, ki, kd, tf, 0.0, p_max_bar, ts)


@inlined
def _end_point(x, c, w):
    """The end point (m) of lane ``w``: rho(theta2) (cos theta1, sin theta1)."""
    rho = np.sqrt(max(c[L2] * c[L2] + c[L3] * c[L3] - 2.0 * c[L2] * c[L3] * np.cos(x[4, w]), 0.0))
    return rho * np.cos(x[0, w]), rho * np.sin(x[0, w])


@kernel
def arm_loop_start(mem, prm, w):
    """Bumpless start of the theta2 PID: its integral (memory row 1) holds the initial pressure
    command; row 0 is the previous measured theta1."""
    if prm[KI2] > 0.0:
        mem[1, w] = prm[P2_START] / prm[KI2]


@kernel
def arm_loop_measure(x, c, w, kk, sig, prm, acc):
    """The theta2 error (rows 2, 3) when the R axis is active, the contour error (rows 4, 5)
    of a circle."""
    e2 = x[4, w] - sig[kk, SIG_REF2]
    if c[ACTIVE] > 0.0:
        acc[2, w] += e2 * e2
        acc[3, w] = max(acc[3, w], abs(e2))
    if prm[CIRCLE] > 0.0:  # the end point (three libm calls): only when used
        px, py = _end_point(x, c, w)
        ce = abs(np.sqrt((px - prm[XC]) ** 2 + (py - prm[YC]) ** 2) - prm[RADIUS])
        acc[4, w] += ce * ce
        acc[5, w] = max(acc[5, w], ce)


@kernel
def arm_loop_sense(x, c, w, kk, sig, prm, mem, y, ts):
    """y = (theta1, omega1, p_a, p_b, theta2) measured."""
    q1 = prm[Q1]
    q2 = prm[Q2]
    m1 = x[0, w] if q1 <= 0.0 else np.round(x[0, w] / q1) * q1
    m2 = x[4, w] if q2 <= 0.0 else np.round(x[4, w] / q2) * q2
    if prm[VELOCITY] > 0.5:
        w1 = (m1 - mem[0, w]) / ts if kk > 0 else x[1, w]
    else:
        w1 = x[1, w]
    mem[0, w] = m1
    y[0] = m1
    y[1] = w1
    y[2] = x[2, w] + sig[kk, SIG_NOISE_A]
    y[3] = x[3, w] + sig[kk, SIG_NOISE_B]
    y[4] = m2


@kernel
def arm_loop_actuate(u, y, x, c, w, kk, sig, prm, mem, scr, uu, ts):
    """Inputs (u_cmd, p2_cmd [Pa gauge] from the theta2 PID on the measured theta2, tau_load)."""
    uu[0, w] = u
    if c[ACTIVE] > 0.0:
        err2 = (sig[kk, SIG_REF2] - y[4]) * prm[SCALE2]
        for j in range(4):
            scr[j] = mem[1 + j, w]
        uu[1, w] = _theta2_pid(err2, scr, prm[KP2], prm[KI2], prm[KD2], prm[TF2], ts, c[PMAX2] / 1e5) * 1e5  # bar -> Pa
        for j in range(4):
            mem[1 + j, w] = scr[j]
    uu[2, w] = sig[kk, SIG_TAU]


@kernel
def arm_loop_trace(u, x, c, w, kk, sig, prm, uu, traces, i):
    """theta1, theta2, u_cmd, p_a, p_b, p2, x, y (SI)."""
    px, py = _end_point(x, c, w)
    traces[kk, 0, i] = x[0, w]
    traces[kk, 1, i] = x[4, w]
    traces[kk, 2, i] = u
    traces[kk, 3, i] = x[2, w]
    traces[kk, 4, i] = x[3, w]
    traces[kk, 5, i] = x[6, w]
    traces[kk, 6, i] = px
    traces[kk, 7, i] = py


@dataclass
class TwoAxisInputs:
    """Everything but the gains of one closed-loop scenario of the two-axis arm (SI units);
    :meth:`plant_inputs` makes the generic :class:`~pamid.control.loop.PlantInputs`.

    Attributes
    ----------
    ref1, ref2 : ndarray, shape (T, 4)
        Reference jets of theta1 and theta2 (rad, rad/s, ...); ref2 is used only when the
        R axis is active.
    x0 : ndarray, shape (7,)
        Initial plant state.
    c_plant : ndarray, shape (K,)
        Plant constants (``TwoAxisPlant.pack``), payload and mismatch included.
    c_ctrl : ndarray, shape (23,)
        The theta1 controller's own arm constants.
    g2 : ndarray, shape (6,)
        theta2 PID: kp, ki, kd (bar per error unit...), tf (s), error scale (180/pi for deg),
        and the initial pressure command (bar gauge) its integral starts from (bumpless start).
    ts : float
        Controller sample time (s).
    substeps : int
        RK4 steps per sample.
    quantum1, quantum2 : float
        Encoder quanta (rad); 0 for exact angles.
    pressure_noise : ndarray, shape (T, 2)
        Noise added to the measured p_a, p_b (Pa).
    velocity : int
        0: exact omega; 1: backward difference of the measured angle.
    tau_load : ndarray, shape (T,)
        External torque on theta1 (N m).
    circle : ndarray, shape (5,)
        (active, x_c, y_c, radius, unused) for the contour error (m); link lengths from c_plant.
    hardware : bool
        The plant is :class:`~pamid.control.plants.arm_hardware.HardwarePlant` (``c_plant`` and ``x0``
        are its own).
    """

    ref1: np.ndarray
    ref2: np.ndarray
    x0: np.ndarray
    c_plant: np.ndarray
    c_ctrl: np.ndarray
    g2: np.ndarray
    ts: float
    substeps: int
    quantum1: float = 0.0
    quantum2: float = 0.0
    pressure_noise: np.ndarray | None = None
    velocity: int = 0
    tau_load: np.ndarray | None = None
    circle: np.ndarray | None = None
    hardware: bool = False

    def plant_inputs(self):
        """The generic closed-loop inputs (:class:`~pamid.control.loop.PlantInputs`)."""
        from pamid.control.loop import PlantInputs

        ref1 = np.ascontiguousarray(self.ref1, float)
        t_len = ref1.shape[0]
        noise = np.zeros((t_len, 2)) if self.pressure_noise is None else np.asarray(self.pressure_noise, float)
        tau = np.zeros(t_len) if self.tau_load is None else np.asarray(self.tau_load, float)
        circ = np.zeros(5) if self.circle is None else np.asarray(self.circle, float)
        sig = np.ascontiguousarray(np.column_stack([np.asarray(self.ref2, float)[:, 0], noise[:, 0], noise[:, 1], tau]))
        g2 = np.asarray(self.g2, float)
        prm = np.array([*g2[:6], self.quantum1, self.quantum2, float(self.velocity), *circ[:4]])
        adapter, model_class = arm_closed_loop(), TwoAxisPlant
        if self.hardware:
            adapter, model_class = hardware_closed_loop(), HardwarePlant
        return PlantInputs(
            adapter=adapter,
            model_class=model_class,
            ref=ref1,
            x0=np.asarray(self.x0, float),
            c_plant=np.asarray(self.c_plant, float),
            c_ctrl=np.asarray(self.c_ctrl, float),
            ts=self.ts,
            substeps=self.substeps,
            signals=sig,
            params=prm,
            command_range=(-1.0, 1.0),
            hold=0.0,
        )


def _reference(rc, t, l2, l3):
    from pamid.control import references as refs
    from pamid.control.problem import reference_jet

    if rc.kind != "circle":
        return reference_jet(rc, t), None, None
    return refs.circle(
        t,
        (rc.centre_mm[0] * 1e-3, rc.centre_mm[1] * 1e-3),
        rc.radius_mm * 1e-3,
        rc.period_s,
        math.radians(rc.phase_deg),
        l2,
        l3,
    )


def arm_scenarios(cfg) -> list:
    """The prepared runs of an arm control config (:class:`~pamid.control.problem.Scenario`)."""
    from dataclasses import replace

    from pamid.control import references as refs
    from pamid.control.problem import Scenario, timing
    from pamid.errors import ConfigError

    arm: ArmModel = cfg.constants.model()
    ra = cfg.plant.raxis
    hw = cfg.plant.hardware
    raxis = RAxis(
        tau=ra.tau_s,
        p_max_gauge=ra.p_max_bar * 1e5,
        lever=ra.lever_mm * 1e-3,
        stiffness=ra.stiffness_Nm_per_rad,
        preload=ra.preload_Nm,
        inertia=ra.inertia_kgm2,
        damping=ra.damping_Nms_per_rad,
    )
    given = cfg.plant.parameters
    if not isinstance(given, dict):
        from pamid.io.params import MISSING_HINT_CONFIG, load_params

        given = load_params(given, ARM_PARAMS, "pam-arm", missing_hint=MISSING_HINT_CONFIG)
    nominal = ARM_PARAMS.from_dict(given)
    plant_vals = nominal.copy()
    for name, pct in cfg.plant.mismatch_percent.items():
        plant_vals[ARM_PARAMS.index(name)] *= 1.0 + pct / 100.0
    ctrl_vals = ARM_PARAMS.from_dict(cfg.controller.model_parameters, base=nominal)
    c_ctrl, ok = replace(arm, payload=0.0).pack(ARM_PARAMS.to_si(ctrl_vals)[None, :])
    if not ok[0]:
        raise ConfigError(
            "the controller's model parameters are physically invalid", where="controller.model_parameters"
        )
    sim = cfg.simulation
    ts, substeps = timing(cfg)
    t2 = cfg.theta2_controller
    g2_base = [t2.kp, t2.ki, t2.kd, t2.tf_s, 180.0 / math.pi if t2.error_unit == "deg" else 1.0]
    out = []
    for index, sc in enumerate(cfg.scenarios):
        duration = sc.duration_s or sim.duration_s
        t = np.arange(int(round(duration / ts)) + 1) * ts
        try:
            ref1, ref2, xy = _reference(sc.reference, t, arm.link2, arm.link3)
        except ConfigError as exc:
            raise ConfigError(
                exc.what, where=f"{cfg.source}: scenarios[{index}].reference ({sc.name})", hint=exc.hint
            ) from None
        two_axis = ref2 is not None
        if ref2 is None:
            ref2 = refs.step(t, [], [], initial=math.radians(sc.theta2_deg))
        plant = TwoAxisPlant(arm=replace(arm, payload=arm.payload + sc.payload_kg), raxis=raxis)
        if hw.enabled:
            plant = HardwarePlant(
                arm=plant.arm,
                raxis=raxis,
                hardware=Hardware(
                    valve_tau=hw.valve_tau_ms * 1e-3,
                    delay=hw.response_time_ms * 1e-3,
                    arm_friction=hw.arm_friction_Nm,
                    braid_friction=hw.braid_friction,
                    friction_velocity=math.radians(hw.friction_velocity_deg_s),
                ),
            )
            if hw.response_time_ms * 1e-3 >= ts:
                raise ConfigError(
                    f"the controller's response time {hw.response_time_ms:g} ms must be shorter than "
                    f"the sample time {ts * 1e3:g} ms",
                    where="plant.hardware.response_time_ms",
                )
            c_plant, ok = plant.pack(ARM_PARAMS.to_si(plant_vals)[None, :], active=two_axis, step=ts / substeps)
        else:
            c_plant, ok = plant.pack(ARM_PARAMS.to_si(plant_vals)[None, :], active=two_axis)
        if not ok[0]:
            raise ConfigError("the plant parameters are physically invalid", where="plant")
        on = sim.start_on_reference
        th2_0 = float(ref2[0, 0])
        p2_0 = raxis.pressure_for(th2_0, arm.p_atm) if two_axis else arm.p_atm
        g2 = np.array(g2_base + [(p2_0 - arm.p_atm) / 1e5])  # the theta2 PID starts at the holding pressure
        x0 = np.array(
            [
                ref1[0, 0] if on else 0.0,
                ref1[1, 0] if on else 0.0,
                sim.initial_pressure_kPa[0] * 1e3,
                sim.initial_pressure_kPa[1] * 1e3,
                th2_0,
                ref2[1, 0] if (on and two_axis) else 0.0,
                p2_0,
            ]
        )
        if hw.enabled:
            x0 = np.concatenate([x0, [0.0, 0.0]])  # the valve at neutral, the clock at the sample
        rng = np.random.default_rng([cfg.seed, index])
        noise = (
            rng.normal(0.0, cfg.sensors.pressure_noise_kPa * 1e3, size=(t.size, 2))
            if cfg.sensors.pressure_noise_kPa > 0
            else None
        )
        counts = cfg.sensors.encoder_counts_per_rev
        q = 2.0 * math.pi / counts if counts else 0.0
        circ = None
        if sc.reference.kind == "circle":
            rc = sc.reference
            circ = (rc.centre_mm[0] * 1e-3, rc.centre_mm[1] * 1e-3, rc.radius_mm * 1e-3)
        inp = TwoAxisInputs(
            ref1=np.ascontiguousarray(ref1.T),
            ref2=np.ascontiguousarray(ref2.T),
            x0=x0,
            c_plant=c_plant[:, 0],
            c_ctrl=c_ctrl[:, 0],
            g2=g2,
            ts=ts,
            substeps=substeps,
            quantum1=q,
            quantum2=q if two_axis else 0.0,
            pressure_noise=noise,
            velocity=1 if cfg.sensors.velocity == "difference" else 0,
            tau_load=np.full(t.size, sc.tau_load_Nm),
            circle=np.array([1.0, *circ, 0.0]) if circ else None,
            hardware=hw.enabled,
        )
        info = {"two_axis": two_axis, "circle": circ, "xy_ref": xy, "ref2": np.ascontiguousarray(ref2.T)}
        out.append(Scenario(sc.name, t, inp.plant_inputs(), sc.weight, info))
    return out


def arm_report(scenario, r) -> tuple[dict, dict]:
    """The arm's part of a scenario's metrics (theta2 in two-axis runs, the contour error of a
    circle) and its trace columns (deg, kPa absolute, mm), from a run recorded for one candidate."""
    info = scenario.info
    ok = r.status[0] == Status.OK
    m = r.metrics[:, 0]
    entry = {}
    if info["two_axis"]:
        entry["theta2"] = {
            "rmse_deg": float(np.degrees(r.rmse("sse2")[0])),
            "max_deg": float(np.degrees(m[3])) if ok else math.inf,
        }
    if info["circle"] is not None:
        entry["contour"] = {
            "rmse_mm": float(r.rmse("sse_contour")[0] * 1e3),
            "max_mm": float(m[5] * 1e3) if ok else math.inf,
        }
    tr = r.traces[:, :, 0]
    cols = {
        "theta1_ref_deg": np.degrees(scenario.inputs.ref[:, 0]),
        "theta1_deg": np.degrees(tr[:, 0]),
        "theta2_ref_deg": np.degrees(info["ref2"][:, 0]),
        "theta2_deg": np.degrees(tr[:, 1]),
        "u_cmd": tr[:, 2],
        "p_a_kPa": tr[:, 3] / 1e3,
        "p_b_kPa": tr[:, 4] / 1e3,
        "p2_kPa": tr[:, 5] / 1e3,
        "x_mm": tr[:, 6] * 1e3,
        "y_mm": tr[:, 7] * 1e3,
    }
    if info["xy_ref"] is not None:
        cols["x_ref_mm"] = info["xy_ref"][0] * 1e3
        cols["y_ref_mm"] = info["xy_ref"][1] * 1e3
    return entry, cols


def arm_envelope_signals(scenario, frame) -> dict:
    """What a scenario asks of the arm, by the model's names (SI), from its trace columns: the
    theta1 reference, the valve command and the theta2 configuration as applied, the load
    torque, the muscle pressures simulated (absolute)."""
    return {
        "theta1": np.radians(np.asarray(frame["theta1_ref_deg"], dtype=float)),
        "u_cmd": np.asarray(frame["u_cmd"], dtype=float),
        "theta2": np.radians(np.asarray(frame["theta2_deg"], dtype=float)),
        "tau_load": np.asarray(scenario.inputs.signals[:, SIG_TAU], dtype=float),
        "p_a": np.asarray(frame["p_a_kPa"], dtype=float) * 1e3,
        "p_b": np.asarray(frame["p_b_kPa"], dtype=float) * 1e3,
    }


def _arm_panels(df) -> list:
    """theta2 against its reference when it moves."""
    if np.ptp(np.asarray(df["theta2_ref_deg"], dtype=float)) > 0:
        return [("theta2 [deg]", [("theta2_ref_deg", "reference"), ("theta2_deg", "theta2")])]
    return []


_ARM_ADAPTER: list[ClosedLoopAdapter] = []  # the adapter, built on first use


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class RAxisConfig(_Strict):
    """The assumed theta2 axis (docs/controllers.md)."""

    tau_s: float = Field(0.1, gt=0, description="pressure regulator lag (s)")
    p_max_bar: float = Field(10.0, gt=0, description="regulator range, gauge (bar)")
    lever_mm: float = Field(7.6, gt=0)
    stiffness_Nm_per_rad: float = Field(0.2, ge=0)
    preload_Nm: float = Field(0.05)
    inertia_kgm2: float = Field(0.02, gt=0)
    damping_Nms_per_rad: float = Field(2.5, ge=0)


class HardwareConfig(_Strict):
    """The arm's hardware imperfections (:mod:`pamid.control.plants.arm_hardware`; the defaults' sources
    are in docs/controllers.md). Off by default: the nominal plant."""

    enabled: bool = Field(False, description="simulate the imperfections below")
    valve_tau_ms: float = Field(1.6, gt=0, description="valve spool lag (ms): a 100 Hz corner")
    response_time_ms: float = Field(8.0, ge=0, description="controller response time (ms), the paper's 8 ms")
    arm_friction_Nm: float = Field(0.002, ge=0, description="Coulomb torque of the theta1 bearings (N m)")
    braid_friction: float = Field(0.03, ge=0, lt=1, description="braid friction, fraction of each muscle's force")
    friction_velocity_deg_s: float = Field(0.5, gt=0, description="smoothing velocity of the Coulomb friction")


class Theta2PIDConfig(_Strict):
    """PID of the theta2 axis: pressure command (bar gauge) per error unit (paper: P 3, I 0.12, D 0.04)."""

    kp: float = 3.0
    ki: float = 0.12
    kd: float = 0.04
    tf_s: float = Field(0.01, ge=0)
    error_unit: Literal["rad", "deg"] = "deg"


class ArmControlKeys(_Strict):
    """What the arm adds to a control config: the theta2 axis's PID."""

    theta2_controller: Theta2PIDConfig = Theta2PIDConfig()


class ArmSimulationKeys(_Strict):
    """What the arm adds to a control config's ``simulation``: the muscles' initial pressures."""

    initial_pressure_kPa: tuple[float, float] = Field((300.0, 300.0), description="absolute, muscles a and b")


class ArmScenarioKeys(_Strict):
    """What the arm adds to a control scenario."""

    theta2_deg: float = Field(0.0, ge=0, le=180, description="fixed theta2 for single-axis runs (deg)")
    payload_kg: float = Field(0.0, ge=0, description="point mass at the end effector (plant only)")
    tau_load_Nm: float = Field(0.0, description="constant external torque on theta1")


#: the arm's keys in the sections of a control config
ARM_CONTROL_EXTENSIONS = {
    "control": ArmControlKeys,
    "control.simulation": ArmSimulationKeys,
    "control.scenarios": ArmScenarioKeys,
}


class PlantConfig(_Strict):
    """The simulated arm (``model: pam-arm``): parameters (paper units), mismatch against the
    controller's model, the assumed theta2 axis, the hardware imperfections."""

    parameters: dict[str, float] | Path = Field(
        default_factory=dict,
        description="a parameter file (params.yaml of pamid identify, relative to the config's "
        "folder) or {name: value} in paper units; default: Table 4",
    )
    mismatch_percent: dict[str, float] = Field(default_factory=dict, description="plant = nominal * (1 + pct/100)")
    raxis: RAxisConfig = RAxisConfig()
    hardware: HardwareConfig = HardwareConfig()

    _p = field_validator("parameters", "mismatch_percent")(
        classmethod(lambda cls, v: ARM_PARAMS.check_names(v, "pam-arm") if isinstance(v, dict) else v)
    )


def arm_closed_loop():
    """The arm's :class:`~pamid.control.adapter.ClosedLoopAdapter` (the two-axis plant, the
    valve command u in [-1, 1], the theta2 PID and the load)."""
    if not _ARM_ADAPTER:
        from pamid.control.gains import CONTROLLERS

        _ARM_ADAPTER.append(
            ClosedLoopAdapter(
                name="the two-axis arm",
                tracked="theta1",
                tracked_state=0,
                n_sensors=5,
                start=arm_loop_start,
                measure=arm_loop_measure,
                sense=arm_loop_sense,
                actuate=arm_loop_actuate,
                trace=arm_loop_trace,
                n_memory=5,
                n_scratch=4,
                metric_names=("sse1", "max1"),
                extra_metrics=("sse2", "max2", "sse_contour", "max_contour"),
                trace_rows=("theta1", "theta2", "u_cmd", "p_a", "p_b", "p2", "x", "y"),
                command="u_cmd",
                command_unit="-",
                command_label="u_cmd [-]",
                controllers=CONTROLLERS,
                default_controller="hosmc",
                plant_schema=PlantConfig,
                extensions=ARM_CONTROL_EXTENSIONS,
                scenarios=arm_scenarios,
                report=arm_report,
                envelope_signals=arm_envelope_signals,
                summary_columns=(
                    ("theta2 RMSE [deg]", "theta2", "rmse_deg"),
                    ("contour RMSE [mm]", "contour", "rmse_mm"),
                    ("contour max [mm]", "contour", "max_mm"),
                ),
                plot_panels=_arm_panels,
                stability_hint="check the reference's amplitude and unit, the gains, and that theta1 stays within "
                "about +-15 deg",
            )
        )
    return _ARM_ADAPTER[0]


@kernel
def hardware_loop_actuate(u, y, x, c, w, kk, sig, prm, mem, scr, uu, ts):
    """The arm's inputs (:func:`~pamid.control.plants.arm.arm_loop_actuate`), the previous command
    (memory row 5) for the response time, and the clock reset to the sample instant."""
    arm_loop_actuate(u, y, x, c, w, kk, sig, prm, mem, scr, uu, ts)
    uu[3, w] = mem[5, w]
    mem[5, w] = u
    x[8, w] = 0.0


_ADAPTER: list[ClosedLoopAdapter] = []  # the adapter, built on first use


def hardware_closed_loop():
    """The arm's closed-loop adapter on :class:`HardwarePlant` (one more memory row: the
    previous command)."""
    if not _ADAPTER:
        _ADAPTER.append(
            replace(
                arm_closed_loop(),
                name="the two-axis arm with its hardware imperfections",
                actuate=hardware_loop_actuate,
                n_memory=6,
            )
        )
    return _ADAPTER[0]
