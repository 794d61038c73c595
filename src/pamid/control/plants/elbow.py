"""The closed loop of the pressure-regulated joint (:mod:`pamid.models.elbow`): its adapter.

The law's command u is the differential pressure p1_cmd - p2_cmd in bar, around a mean
(co-contraction) pressure p0: p1_cmd = p_atm + p0 + u dp, p2_cmd = p_atm + p0 - u dp with
dp = 0.5 bar per bar of u, each clipped to the regulators' range. The loop clips u to
+-2 min(p0 - p_lo, p_hi - p0) / (1 bar), where both commands stay inside that range, and
counts the samples at its ends as saturated. Sensors y = (theta [rad], omega [rad/s],
p1, p2 [Pa gauge]): the encoder's quantum on theta, omega exact or by backward difference
of the measured angle, additive noise on the pressures (the rig measures no pressures: a law
that reads y[2:4] assumes pressure sensors). The tracked state is theta.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from pamid.control.adapter import ClosedLoopAdapter
from pamid.models.base import kernel
from pamid.models.elbow import DP_PER_BAR, ELBOW_PARAMS, PATM, ElbowDahlModel, holding_command
from pamid.models.ops import clip

__all__ = ["joint_closed_loop", "joint_scenarios", "JointPlantConfig"]

JQ, JVEL, JP0, JDP, JPLO, JPHI = range(6)  #: scenario parameters (``PlantInputs.params``) of a joint run


@kernel
def joint_loop_start(mem, prm, w):
    """Memory row 0: the previous measured angle (0 at the start)."""
    mem[0, w] = 0.0


@kernel
def joint_loop_measure(x, c, w, kk, sig, prm, acc):
    """No metric beyond the tracked angle's."""
    return None


@kernel
def joint_loop_sense(x, c, w, kk, sig, prm, mem, y, ts):
    """y = (theta, omega, p1, p2) measured."""
    q = prm[JQ]
    m = x[0, w] if q <= 0.0 else np.round(x[0, w] / q) * q
    if prm[JVEL] > 0.5:
        om = (m - mem[0, w]) / ts if kk > 0 else x[1, w]
    else:
        om = x[1, w]
    mem[0, w] = m
    y[0] = m
    y[1] = om
    y[2] = x[2, w] + sig[kk, 0]
    y[3] = x[3, w] + sig[kk, 1]


@kernel
def joint_loop_actuate(u, y, x, c, w, kk, sig, prm, mem, scr, uu, ts):
    """The commands (absolute Pa) of a differential command ``u`` (bar) around p0."""
    d = u * prm[JDP]
    uu[0, w] = c[PATM] + clip(prm[JP0] + d, prm[JPLO], prm[JPHI])
    uu[1, w] = c[PATM] + clip(prm[JP0] - d, prm[JPLO], prm[JPHI])


@kernel
def joint_loop_trace(u, x, c, w, kk, sig, prm, uu, traces, i):
    """theta, u (bar), p1_cmd, p2_cmd, p1, p2 (gauge Pa)."""
    traces[kk, 0, i] = x[0, w]
    traces[kk, 1, i] = u
    traces[kk, 2, i] = uu[0, w] - c[PATM]
    traces[kk, 3, i] = uu[1, w] - c[PATM]
    traces[kk, 4, i] = x[2, w]
    traces[kk, 5, i] = x[3, w]


class JointPlantConfig(BaseModel):
    """The ``plant:`` section of a joint control config (``model: pam-joint``)."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    parameters: dict[str, float] | Path = Field(
        default_factory=dict,
        description="the joint's parameters: a parameter file (params.yaml of pamid identify, "
        "relative to the config's folder) or {name: value} in the model's units; "
        "default: the model's defaults",
    )
    mismatch_percent: dict[str, float] = Field(
        default_factory=dict, description="plant = nominal * (1 + pct/100); the controller keeps the nominal"
    )
    mean_pressure_bar: float = Field(
        2.1,
        gt=0,
        description="co-contraction: the mean gauge pressure p0 of both muscles (bar); the logs hold p1 + p2 = 4.2 bar",
    )
    regulator_bar: tuple[float, float] = Field(
        (0.0, 4.0), description="the regulators' range, gauge (bar): the commands are clipped to it"
    )

    @field_validator("mismatch_percent")
    @classmethod
    def _names(cls, v):
        return _check_names(v)

    @field_validator("parameters")
    @classmethod
    def _param_names(cls, v):
        return _check_names(v) if isinstance(v, dict) else v

    @model_validator(mode="after")
    def _range(self) -> JointPlantConfig:
        lo, hi = self.regulator_bar
        if not lo < self.mean_pressure_bar < hi:
            raise ValueError(
                f"mean_pressure_bar {self.mean_pressure_bar:g} must lie inside regulator_bar [{lo:g}, {hi:g}]"
            )
        return self


def _check_names(v: dict) -> dict:
    import difflib

    for name in v:
        if name not in ELBOW_PARAMS.names:
            close = difflib.get_close_matches(name, ELBOW_PARAMS.names, n=1)
            raise ValueError(
                f"unknown parameter {name!r}; "
                + (f"did you mean {close[0]!r}? " if close else "")
                + f"known (pam-joint): {', '.join(ELBOW_PARAMS.names)}"
            )
    return v


def joint_scenarios(cfg) -> list:
    """The prepared runs of a joint control config (:class:`~pamid.control.problem.Scenario`)."""
    from pamid.control.loop import PlantInputs
    from pamid.control.problem import Scenario, reference_jet, scenario_time, timing
    from pamid.errors import ConfigError
    from pamid.io.params import MISSING_HINT_CONFIG, load_params

    src = f"{cfg.source}: " if cfg.source else ""
    if cfg.constants.dead_time_ms > 0:
        raise ConfigError(
            "the closed loop does not model the regulator dead time",
            where=f"{src}constants.dead_time_ms",
            hint="set it to 0",
        )
    model = cfg.build_model()
    spec = model.params
    pc = cfg.plant
    if isinstance(pc.parameters, Path):
        given = load_params(pc.parameters, spec, "pam-joint", missing_hint=MISSING_HINT_CONFIG)
    else:
        given = dict(pc.parameters)
    nominal = spec.from_dict(given)
    for name, v in cfg.forced().items():
        nominal[spec.index(name)] = v
    plant_vals = nominal.copy()
    for name, pct in pc.mismatch_percent.items():
        plant_vals[spec.index(name)] *= 1.0 + pct / 100.0
    ctrl_vals = spec.from_dict(cfg.controller.model_parameters, base=nominal)
    c_plant, ok = model.pack(spec.to_si(plant_vals)[None, :])
    if not ok[0]:
        raise ConfigError("the plant parameters are physically invalid", where=f"{src}plant")
    c_ctrl, ok = model.pack(spec.to_si(ctrl_vals)[None, :])
    if not ok[0]:
        raise ConfigError(
            "the controller's model parameters are physically invalid", where=f"{src}controller.model_parameters"
        )
    c = c_plant[:, 0]
    p0 = pc.mean_pressure_bar * 1e5
    plo, phi = (v * 1e5 for v in pc.regulator_bar)
    hi = 2.0 * min(p0 - plo, phi - p0) / 1e5  # bar of differential pressure: both commands inside the range
    ts, substeps = timing(cfg)
    counts = cfg.sensors.encoder_counts_per_rev
    prm = np.array(
        [
            2.0 * math.pi / counts if counts else 0.0,
            1.0 if cfg.sensors.velocity == "difference" else 0.0,
            p0,
            DP_PER_BAR,
            plo,
            phi,
        ]
    )
    ch = np.concatenate([c_ctrl[:, 0], [p0, 1.0 if isinstance(model, ElbowDahlModel) else 0.0]])
    adapter = joint_closed_loop()
    out = []
    for index, sc in enumerate(cfg.scenarios):
        where = f"{src}scenarios[{index}].reference ({sc.name})"
        t = scenario_time(cfg, sc)
        try:
            jet = reference_jet(sc.reference, t)
        except ConfigError as exc:
            raise ConfigError(exc.what, where=where, hint=exc.hint) from None
        for th in (float(jet[0].min()), float(jet[0].max())):
            if holding_command(th, c, p0, -hi, hi) is None:
                raise ConfigError(
                    f"the joint cannot be held at {math.degrees(th):.1f} deg with the mean pressure "
                    f"{pc.mean_pressure_bar:g} bar inside the regulators' range "
                    f"[{pc.regulator_bar[0]:g}, {pc.regulator_bar[1]:g}] bar",
                    where=where,
                    hint="change the reference's offset or amplitude (and its unit), or plant.mean_pressure_bar",
                )
        on = cfg.simulation.start_on_reference
        theta0 = float(jet[0, 0]) if on else 0.0
        hold = holding_command(theta0, c, p0, -hi, hi)
        if hold is None:
            raise ConfigError(
                f"the joint cannot be held at its initial angle {math.degrees(theta0):.1f} deg",
                where=f"{src}simulation.start_on_reference",
                hint="start on the reference",
            )
        x0 = np.zeros(model.n_states)  # at rest on its holding pressures (and no pre-sliding)
        x0[:4] = (theta0, float(jet[1, 0]) if on else 0.0, p0 + hold * DP_PER_BAR, p0 - hold * DP_PER_BAR)
        rng = np.random.default_rng([cfg.seed, index])
        sigma = cfg.sensors.pressure_noise_kPa * 1e3
        noise = rng.normal(0.0, sigma, size=(t.size, 2)) if sigma > 0 else np.zeros((t.size, 2))
        inp = PlantInputs(
            adapter=adapter,
            model_class=type(model),
            ref=np.ascontiguousarray(jet.T),
            x0=x0,
            c_plant=c,
            c_ctrl=ch,
            ts=ts,
            substeps=substeps,
            signals=noise,
            params=prm,
            command_range=(-hi, hi),
            hold=hold,
        )
        out.append(Scenario(sc.name, t, inp, sc.weight, {}))
    return out


def joint_report(scenario, r) -> tuple[dict, dict]:
    """The regulated pressures' range (bar gauge), the mean change of the command from one
    sample to the next (bar: how much the set-points chatter) and the trace columns (deg, bar
    gauge)."""
    tr = r.traces[:, :, 0]
    p1, p2 = tr[:, 4] / 1e5, tr[:, 5] / 1e5
    entry = {
        "pressure_bar": {
            "p1_min": float(np.nanmin(p1)),
            "p1_max": float(np.nanmax(p1)),
            "p2_min": float(np.nanmin(p2)),
            "p2_max": float(np.nanmax(p2)),
        },
        "command_variation_bar": float(np.nanmean(np.abs(np.diff(tr[:, 1])))) if len(tr) > 1 else 0.0,
    }
    cols = {
        "theta_ref_deg": np.degrees(scenario.inputs.ref[:, 0]),
        "theta_deg": np.degrees(tr[:, 0]),
        "dp_cmd_bar": tr[:, 1],
        "p1_cmd_bar": tr[:, 2] / 1e5,
        "p2_cmd_bar": tr[:, 3] / 1e5,
        "p1_bar": p1,
        "p2_bar": p2,
    }
    return entry, cols


def joint_envelope_signals(scenario, frame) -> dict:
    """What a scenario asks of the joint, by the model's names (SI), from its trace columns: the
    angle reference and the regulators' pressure commands as applied (absolute)."""
    p_atm = float(scenario.inputs.c_plant[PATM])
    return {
        "theta": np.radians(np.asarray(frame["theta_ref_deg"], dtype=float)),
        "p1_cmd": np.asarray(frame["p1_cmd_bar"], dtype=float) * 1e5 + p_atm,
        "p2_cmd": np.asarray(frame["p2_cmd_bar"], dtype=float) * 1e5 + p_atm,
    }


def _joint_panels(df) -> list:
    return [
        (
            "pressure [bar gauge]",
            [("p1_cmd_bar", "p1 command"), ("p1_bar", "p1"), ("p2_cmd_bar", "p2 command"), ("p2_bar", "p2")],
        )
    ]


#: the joint's controllers: gains (in the law's order), units, defaults and tuning bounds
def _joint_controllers():
    from pamid.control import laws
    from pamid.control.gains import ControllerSpec

    return {
        # PID on the angle error, output the differential pressure command (bar); per rad of
        # error (times pi/180 per deg with error_unit: deg). The defaults are a stable loop that
        # never saturates on configs/elbow-pid.yaml; the integral gain needs to be large (the
        # holding pressure changes with the angle, by about 2.6 bar from 30 to 70 deg)
        "pid": ControllerSpec(
            "pid",
            ("kp", "ki", "kd", "tf"),
            ("bar/rad", "bar/(rad s)", "bar s/rad", "s"),
            (4.0, 16.0, 0.4, 0.01),
            (0.0, 0.0, 0.0, 0.002),
            (40.0, 200.0, 5.0, 0.2),
            laws.pid,
        ),
        "pid-standard": ControllerSpec(
            "pid-standard",
            ("Kc", "Ti", "Td", "N"),
            ("bar/rad", "s", "s", "-"),
            (4.0, 0.25, 0.1, 10.0),
            (0.0, 0.01, 0.0, 2.0),
            (40.0, 100.0, 0.5, 100.0),
            laws.pid,
        ),
        # sliding mode on s = e' + lambda e with the controller's own joint model (laws.joint_smc);
        # the defaults are a stable loop on configs/elbow-smc.yaml, the bounds wide
        "smc": ControllerSpec(
            "smc",
            ("lambda", "G", "phi", "lead"),
            ("1/s", "rad/s^2", "rad/s", "s"),
            (10.0, 20.0, 2.0, 0.15),
            (0.0, 0.0, 0.0, 0.0),
            (100.0, 1000.0, 20.0, 0.5),
            laws.joint_smc,
        ),
    }


_JOINT_ADAPTER: list[ClosedLoopAdapter] = []  # the adapter, built on first use


def joint_closed_loop():
    """The joint's :class:`~pamid.control.adapter.ClosedLoopAdapter`: co-contraction around the
    mean pressure p0, the differential command u in bar, theta tracked."""
    if not _JOINT_ADAPTER:
        from pamid.control.adapter import ClosedLoopAdapter

        _JOINT_ADAPTER.append(
            ClosedLoopAdapter(
                name="the pressure-regulated joint",
                tracked="theta",
                tracked_state=0,
                n_sensors=4,
                start=joint_loop_start,
                measure=joint_loop_measure,
                sense=joint_loop_sense,
                actuate=joint_loop_actuate,
                trace=joint_loop_trace,
                n_memory=1,
                n_scratch=1,
                metric_names=("sse", "max"),
                trace_rows=("theta", "dp_cmd", "p1_cmd", "p2_cmd", "p1", "p2"),
                command="dp_cmd_bar",
                command_unit="bar",
                command_label="p1 - p2 command [bar]",
                controllers=_joint_controllers(),
                default_controller="pid",
                plant_schema=JointPlantConfig,
                scenarios=joint_scenarios,
                report=joint_report,
                plot_panels=_joint_panels,
                envelope_signals=joint_envelope_signals,
                summary_columns=(("command variation [bar]", "command_variation_bar", None),),
                stability_hint="check the reference's amplitude, offset and unit, and the gains",
            )
        )
    return _JOINT_ADAPTER[0]
