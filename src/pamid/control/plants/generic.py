"""The closed loop of any model: a PID drives one of its inputs to track one of its states.

A model with no closed-loop adapter of its own (a user's model, :mod:`pamid.models.equations`)
is controllable through this one. What it needs of the model is data the model declares:
its inputs (a controller may drive those in ``actuated``, default all), its outputs (a
sensor may read those in ``sensed``, default all), the quantity of each (``quantities``) and
the report units (``report_units``). The control config's ``plant:`` section
(:class:`GenericPlantConfig`) names the tracked output (a state of the same name) and the
driven input, the command's unit and range, and the other inputs' values.

The law's command u is the driven input in the command's unit (``plant.command.unit``, gauge or
absolute for a pressure); the loop clips it to ``plant.command.range``. The sensors are
y = (tracked state + noise, its backward difference / Ts) in SI; a PID's gains are per unit of
the tracked output's report unit (the error is r - y[0] in that unit), so ``kp`` is in command
units per report unit (kPa per mm). The plant starts from the model's :meth:`initial_state` for
the initial command, at the reference's first value and rate when ``simulation.start_on_reference``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from pamid.control.adapter import ClosedLoopAdapter
from pamid.models.base import kernel

__all__ = ["generic_closed_loop", "GenericPlantConfig", "CommandConfig", "controllable"]

#: scenario parameters (``PlantInputs.params``): the driven input's row, the command's factor
#: and offset to SI, the tracked state's row; then the value (SI) of every input
GDRIVE, GFACTOR, GOFFSET, GTRACK, GBASE = range(5)


@kernel
def generic_loop_start(mem, prm, w):
    """Memory row 0: the previous measured tracked value (0 at the start)."""
    mem[0, w] = 0.0


@kernel
def generic_loop_measure(x, c, w, kk, sig, prm, acc):
    """No metric beyond the tracked state's."""
    return None


@kernel
def generic_loop_sense(x, c, w, kk, sig, prm, mem, y, ts):
    """y = (tracked state + the sample's noise, its backward difference / ts; 0 at the start)."""
    m = x[int(prm[GTRACK]), w] + sig[kk, 0]
    y[0] = m
    y[1] = (m - mem[0, w]) / ts if kk > 0 else 0.0
    mem[0, w] = m


@kernel
def generic_loop_actuate(u, y, x, c, w, kk, sig, prm, mem, scr, uu, ts):
    """Every input at its scenario value, the driven one at the command ``u`` in SI."""
    for j in range(uu.shape[0]):
        uu[j, w] = prm[GBASE + j]
    uu[int(prm[GDRIVE]), w] = u * prm[GFACTOR] + prm[GOFFSET]


@kernel
def generic_loop_trace(u, x, c, w, kk, sig, prm, uu, traces, i):
    """The command (its unit), then every state (SI)."""
    traces[kk, 0, i] = u
    for j in range(x.shape[0]):
        traces[kk, 1 + j, i] = x[j, w]


class CommandConfig(BaseModel):
    """The law's command: the driven input in a unit of its quantity, and its range."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    unit: str | None = Field(None, description="unit of the command (default: the input's SI unit)")
    reference: Literal["absolute", "gauge"] = Field("absolute", description="a pressure command: gauge or absolute")
    p_atm_kPa: float = Field(101.325, gt=0, description="atmospheric pressure of a gauge command (kPa)")
    range: tuple[float, float] = Field(
        description="[lowest, highest] command (the command's unit); the law is clipped to it"
    )
    initial: float | None = Field(
        None, description="the command at t = 0, where a PID's integral starts (default: the range's middle)"
    )

    @model_validator(mode="after")
    def _order(self) -> CommandConfig:
        lo, hi = self.range
        if not lo < hi:
            raise ValueError(f"range [{lo:g}, {hi:g}]: the lower end must be below the upper")
        if self.initial is not None and not lo <= self.initial <= hi:
            raise ValueError(f"initial {self.initial:g} lies outside the range [{lo:g}, {hi:g}]")
        return self


class GenericPlantConfig(BaseModel):
    """The ``plant:`` section of a control config for a model without an adapter of its own."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)

    parameters: dict[str, float] | Path = Field(
        default_factory=dict,
        description="the model's parameters: a parameter file (params.yaml of pamid identify, relative "
        "to the config's folder) or {name: value} in the model's units; default: the model's defaults",
    )
    mismatch_percent: dict[str, float] = Field(default_factory=dict, description="plant = nominal * (1 + pct/100)")
    track: str | None = Field(
        None, description="the tracked output, a state of the same name (default: the first sensed)"
    )
    drive: str | None = Field(None, description="the input the law drives (default: the first actuated)")
    command: CommandConfig = Field(description="the command's unit, range and initial value")
    inputs: dict[str, float] = Field(
        default_factory=dict, description="the other inputs' values (SI); default: the model's default_inputs()"
    )
    noise: float = Field(0.0, ge=0, description="std of the tracked sensor's noise (the tracked output's report unit)")


def controllable(model_cls) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(actuated inputs, sensed outputs that are states)`` of a model class: what a generic
    controller may drive and track."""
    actuated = tuple(getattr(model_cls, "actuated", None) or model_cls.inputs)
    sensed = tuple(getattr(model_cls, "sensed", None) or model_cls.outputs)
    return actuated, tuple(s for s in sensed if s in model_cls.states)


def _controllers():
    from pamid.control import laws
    from pamid.control.gains import ControllerSpec

    # per unit of the tracked output's report unit; the defaults hold the initial command (no
    # gain): give gains for pamid control and bounds fit for the plant for tune-controller
    return {
        "pid": ControllerSpec(
            "pid",
            ("kp", "ki", "kd", "tf"),
            ("command/unit", "command/(unit s)", "command s/unit", "s"),
            (0.0, 0.0, 0.0, 0.01),
            (0.0, 0.0, 0.0, 0.001),
            (10.0, 100.0, 1.0, 0.1),
            laws.pid,
        ),
        "pid-standard": ControllerSpec(
            "pid-standard",
            ("Kc", "Ti", "Td", "N"),
            ("command/unit", "s", "s", "-"),
            (0.0, 1.0, 0.0, 10.0),
            (0.0, 0.01, 0.0, 2.0),
            (10.0, 100.0, 1.0, 100.0),
            laws.pid,
        ),
    }


_ADAPTERS: dict = {}


def generic_closed_loop(desc):
    """The :class:`~pamid.control.adapter.ClosedLoopAdapter` of model ``desc`` (a
    :class:`~pamid.models.descriptor.ModelDescriptor`) for the plant section's choice of
    tracked output and driven input, made per (model class, tracked state) and kept."""

    def make(plant=None):
        cls = desc.model_class
        actuated, tracked = controllable(cls)
        track = (plant.track if plant is not None and plant.track else None) or (tracked[0] if tracked else None)
        if track is None:
            return None
        drive = (plant.drive if plant is not None and plant.drive else None) or actuated[0]
        cunit = plant.command.unit if plant is not None and plant.command.unit else ""
        if cunit and plant.command.reference == "gauge":
            cunit += " gauge"
        key = (cls, track, drive, cunit)
        if key not in _ADAPTERS:
            unit = desc.units().get(track, "1")
            _ADAPTERS[key] = ClosedLoopAdapter(
                name=f"the {desc.name} plant",
                tracked=track,
                tracked_state=cls.states.index(track),
                tracked_unit=unit,
                error_unit=unit,
                n_sensors=2,
                start=generic_loop_start,
                measure=generic_loop_measure,
                sense=generic_loop_sense,
                actuate=generic_loop_actuate,
                trace=generic_loop_trace,
                trace_rows=("command", *cls.states),
                command="command",
                command_unit=cunit or "SI",
                command_label=f"{drive} [{cunit or 'SI'}]",
                controllers=_controllers(),
                default_controller="pid",
                plant_schema=GenericPlantConfig,
                scenarios=generic_scenarios,
                report=generic_report,
                envelope_signals=generic_envelope_signals,
                stability_hint="check the reference's amplitude, offset and unit, plant.command and the gains",
            )
        return _ADAPTERS[key]

    make.per_plant = True  # type: ignore[attr-defined]
    return make


def _names(cfg):
    """``(model class, tracked, driven, actuated, trackable)`` of a control config, checked."""
    from pamid.errors import ConfigError

    cls = cfg.descriptor.model_class
    actuated, trackable = controllable(cls)
    pc = cfg.plant
    src = f"{cfg.source}: " if cfg.source else ""
    if pc.track is not None and pc.track not in trackable:
        raise ConfigError(
            f"{pc.track!r} is not an output of {cfg.model_name} that is also a state",
            where=f"{src}plant.track",
            hint=f"track one of {', '.join(trackable) or '(none)'}",
        )
    drive = pc.drive or (actuated[0] if actuated else None)
    if drive not in actuated:
        raise ConfigError(
            f"{drive!r} is not an input of {cfg.model_name} a controller may drive",
            where=f"{src}plant.drive",
            hint=f"drive one of {', '.join(actuated) or '(none)'}",
        )
    for name in pc.inputs:
        if name not in cls.inputs:
            raise ConfigError(
                f"{name!r} is not an input of {cfg.model_name}",
                where=f"{src}plant.inputs.{name}",
                hint=f"its inputs are {', '.join(cls.inputs)}",
            )
    return cls, cfg.adapter.tracked, drive


def _command_si(cfg, cls, drive) -> tuple[float, float]:
    """``(factor, offset)``: the command u in its unit is ``u * factor + offset`` in SI."""
    from pamid.errors import ConfigError, LogError
    from pamid.io.units import QUANTITIES, canonical_unit, quantity_of

    cc = cfg.plant.command
    quantity = dict(getattr(cls, "quantities", {}) or {}).get(drive, "dimensionless")
    unit = cc.unit or next(iter(QUANTITIES.get(quantity, {"1": 1.0})))
    src = f"{cfg.source}: " if cfg.source else ""
    try:
        name = canonical_unit(unit)
        if quantity_of(name) != quantity and name not in QUANTITIES.get(quantity, {}):
            raise LogError(f"{unit!r} is not a unit of {quantity}")
    except LogError:
        accepted = ", ".join(QUANTITIES.get(quantity, {"1": 1.0}))
        raise ConfigError(
            f"{unit!r} is not a unit of the {quantity} {drive}",
            where=f"{src}plant.command.unit",
            hint=f"use one of {accepted}",
        ) from None
    offset = cc.p_atm_kPa * 1e3 if (quantity == "pressure" and cc.reference == "gauge") else 0.0
    return float(QUANTITIES[quantity][name]), offset


def _reference_unit(cfg, sc, index: int, quantity: str, unit: str) -> float:
    """The factor to SI of a scenario's reference unit (default: the tracked output's unit)."""
    from pamid.errors import ConfigError
    from pamid.io.units import QUANTITIES, canonical_unit

    rc = sc.reference
    given = canonical_unit(rc.unit) if "unit" in rc.model_fields_set else unit
    if given not in QUANTITIES.get(quantity, {}):
        src = f"{cfg.source}: " if cfg.source else ""
        raise ConfigError(
            f"the reference's unit {given!r} is not a unit of the {quantity} {cfg.adapter.tracked}",
            where=f"{src}scenarios[{index}].reference.unit",
            hint=f"use one of {', '.join(QUANTITIES.get(quantity, {}))}",
        )
    return float(QUANTITIES[quantity][given])


def generic_scenarios(cfg) -> list:
    """The prepared runs of a control config of a model without an adapter of its own."""
    from pamid.control.loop import PlantInputs
    from pamid.control.problem import Scenario, reference_jet, scenario_time, timing
    from pamid.errors import ConfigError
    from pamid.io.params import MISSING_HINT_CONFIG, load_params

    src = f"{cfg.source}: " if cfg.source else ""
    cls, track, drive = _names(cfg)
    model = cfg.build_model()
    spec = model.params
    pc = cfg.plant
    try:
        spec.check_names(pc.mismatch_percent, cfg.model_name)
        if isinstance(pc.parameters, Path):
            given = load_params(pc.parameters, spec, cfg.model_name, missing_hint=MISSING_HINT_CONFIG)
        else:
            given = spec.check_names(dict(pc.parameters), cfg.model_name)
    except ValueError as exc:
        raise ConfigError(str(exc), where=f"{src}plant") from None
    nominal = spec.from_dict(given)
    plant_vals = nominal.copy()
    for name, pct in pc.mismatch_percent.items():
        plant_vals[spec.index(name)] *= 1.0 + pct / 100.0
    c_plant, ok = model.pack(spec.to_si(plant_vals)[None, :])
    if not ok[0]:
        raise ConfigError("the plant parameters are physically invalid", where=f"{src}plant.parameters")
    factor, offset = _command_si(cfg, cls, drive)
    lo, hi = pc.command.range
    u0 = pc.command.initial if pc.command.initial is not None else 0.5 * (lo + hi)
    base = {**model.default_inputs(), **pc.inputs}
    base[drive] = u0 * factor + offset
    quantity = dict(getattr(cls, "quantities", {}) or {}).get(track, "dimensionless")
    unit = cfg.adapter.tracked_unit
    from pamid.io.units import to_si

    noise_si = float(to_si([pc.noise], unit)[0])
    ts, substeps = timing(cfg)
    prm = np.array([cls.inputs.index(drive), factor, offset, cls.states.index(track)] + [base[n] for n in cls.inputs])
    out = []
    for index, sc in enumerate(cfg.scenarios):
        where = f"{src}scenarios[{index}].reference ({sc.name})"
        scale = _reference_unit(cfg, sc, index, quantity, unit)
        t = scenario_time(cfg, sc)
        try:
            jet = reference_jet(sc.reference, t, scale)
        except ConfigError as exc:
            raise ConfigError(exc.what, where=where, hint=exc.hint) from None
        y0 = dict(base)
        dy0 = {}
        if cfg.simulation.start_on_reference:
            y0[track], dy0[track] = float(jet[0, 0]), float(jet[1, 0])
        with np.errstate(all="ignore"):
            x0 = np.asarray(model.initial_state(y0, dy0, c_plant), dtype=float)[:, 0]
        if not np.all(np.isfinite(x0)):
            raise ConfigError(
                f"the model gives no finite initial state for the command {u0:g}",
                where=f"{src}plant.command.initial",
                hint="choose an initial command the plant can start from",
            )
        rng = np.random.default_rng([cfg.seed, index])
        noise = rng.normal(0.0, noise_si, size=(t.size, 1)) if noise_si > 0 else np.zeros((t.size, 1))
        inp = PlantInputs(
            adapter=cfg.adapter,
            model_class=cls,
            ref=np.ascontiguousarray(jet.T),
            x0=x0,
            c_plant=c_plant[:, 0],
            c_ctrl=c_plant[:, 0],
            ts=ts,
            substeps=substeps,
            signals=noise,
            params=prm,
            command_range=(float(lo), float(hi)),
            hold=float(u0),
        )
        out.append(Scenario(sc.name, t, inp, sc.weight, {"drive": drive, "unit": pc.command.unit or "SI"}))
    return out


def generic_report(scenario, r) -> tuple[dict, dict]:
    """The command's range and the trace columns: the tracked output and its reference in its
    report unit, the command in its unit, every state in SI (``NAME_si``)."""
    ad = scenario.inputs.adapter
    tr = r.traces[:, :, 0]
    unit = ad.tracked_unit
    cmd = tr[:, 0]
    entry = {"command": {"min": float(np.nanmin(cmd)), "max": float(np.nanmax(cmd))}}
    cols = {
        f"{ad.tracked}_ref_{unit}": ad.to_report(scenario.inputs.ref[:, 0]),
        f"{ad.tracked}_{unit}": ad.to_report(tr[:, 1 + ad.tracked_state]),
        "command": cmd,
    }
    for j, name in enumerate(ad.trace_rows[1:]):
        cols[f"{name}_si"] = tr[:, 1 + j]
    return entry, cols


def generic_envelope_signals(scenario, frame) -> dict:
    """What a scenario asks of the plant (SI): the tracked output's reference and the driven
    input as applied."""
    ad = scenario.inputs.adapter
    prm = scenario.inputs.params
    drive = scenario.info["drive"]
    return {
        ad.tracked: np.asarray(scenario.inputs.ref[: len(frame), 0], dtype=float),
        drive: np.asarray(frame["command"], dtype=float) * prm[GFACTOR] + prm[GOFFSET],
    }
