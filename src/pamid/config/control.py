"""YAML configs of ``pamid control`` and ``pamid tune-controller`` (pydantic schema).

Units are in the key names or stated per key: angles of references in ``unit`` (rad or
deg), times in s or ms, pressures in kPa, lengths in mm. Unknown keys are errors, like the
identify config (:mod:`pamid.config`, whose loader and messages this reuses).

The plant is a registered model (``model:``, default ``pam-arm``) that has a closed-loop
adapter (:class:`~pamid.control.adapter.ClosedLoopAdapter`, named by its descriptor): its
``constants:`` are validated with the model's constants schema (the identify config's), its
``plant:`` section with the adapter's schema, and the controller types are the adapter's.
Keys that one plant adds (the arm's ``theta2_controller``...: its adapter's ``extensions``) are
refused for others.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import Field, PrivateAttr, ValidationError, field_validator, model_validator

from pamid.config import ComputeConfig, GAConfig, Int, Strict, check_name, check_samples, descriptor_of, read_yaml
from pamid.config.common import Extensible, OutputDir, check_step_ms, extension_owners, split_extension
from pamid.config.loading import _merge, _resolve, _validate, check_kind
from pamid.config.messages import _validation_message
from pamid.config.model import ModelRef, _base_of, _check_model_name, _check_param_names, _constants_for, _model_ref
from pamid.control.plants import adapter_for
from pamid.errors import PamidError
from pamid.models import registry

__all__ = ["ControlConfig", "load_control_config", "ScenarioConfig", "ReferenceConfig"]

_log = logging.getLogger(__name__)


class ControllerConfig(Strict):
    """The controller of the tracked angle: its type, gains and tuning bounds (the names are
    checked against the plant's controllers by :class:`ControlConfig`)."""

    type: str | None = Field(None, description="a controller type of the plant (default: the plant's first)")
    gains: dict[str, float] = Field(default_factory=dict, description="gain values (default: the type's defaults)")
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict, description="tuning range per gain")
    fixed: dict[str, float] = Field(default_factory=dict, description="gains held during tuning")
    error_unit: Literal["rad", "deg"] = Field("rad", description="unit of the PID's error")
    model_parameters: dict[str, float] = Field(
        default_factory=dict,
        description="the controller's own parameter estimate (the model's units); default: the plant's nominal",
    )

    def check_for(self, controllers, default: str, desc) -> None:
        """Resolve the type (the plant's default when none is given) and check the gain and
        parameter names; raises ValueError naming the key."""
        if self.type is None:
            self.__dict__["type"] = default
        if self.type not in controllers:
            import difflib

            close = difflib.get_close_matches(str(self.type), list(controllers), n=1)
            raise ValueError(
                f"controller.type: unknown controller type {self.type!r} for model {desc.name}; "
                + (f"did you mean {close[0]!r}? " if close else "")
                + f"use one of {', '.join(controllers)}"
            )
        spec = controllers[self.type]
        for key in ("gains", "bounds", "fixed"):
            for name in getattr(self, key):
                if name not in spec.gains:
                    raise ValueError(
                        f"controller.{key}: unknown gain {name!r} for {self.type}; its gains are "
                        f"{', '.join(spec.gains)}"
                    )
        for name, (lo, hi) in self.bounds.items():
            if lo > hi:
                raise ValueError(f"controller.bounds.{name}: lower {lo} is above upper {hi} (did you swap them?)")
        try:
            _check_param_names(self.model_parameters, desc.params, desc.name)
        except ValueError as exc:
            raise ValueError(f"controller.model_{exc}") from None


class ReferenceConfig(Strict):
    """A theta1 reference (or a circle for both axes)."""

    kind: Literal["sine", "multisine", "step", "csv", "circle"] = "sine"
    unit: str = Field(
        "rad", description="unit of the values: rad or deg for an angle; a model's tracked output's unit (mm...)"
    )
    amplitude: float = 0.22
    frequency_hz: float = Field(0.1, gt=0)
    offset: float = 0.0
    amplitudes: list[float] = Field(default_factory=list)
    frequencies_hz: list[float] = Field(default_factory=list)
    times_s: list[float] = Field(default_factory=list)
    levels: list[float] = Field(default_factory=list)
    rise_s: float = Field(0.0, ge=0)
    file: Path | None = None
    time_column: str = "time_s"
    value_column: str = "theta1"
    centre_mm: tuple[float, float] = (400.0, 0.0)
    radius_mm: float = Field(100.0, gt=0)
    period_s: float = Field(20.0, gt=0)
    phase_deg: float = 0.0

    @model_validator(mode="after")
    def _consistent(self) -> ReferenceConfig:
        if self.kind == "multisine" and (not self.frequencies_hz or len(self.amplitudes) != len(self.frequencies_hz)):
            raise ValueError("a multisine needs frequencies_hz and as many amplitudes")
        if self.kind == "step" and len(self.times_s) != len(self.levels):
            raise ValueError("a step reference needs as many levels as times_s")
        if self.kind == "csv" and self.file is None:
            raise ValueError("a csv reference needs file")
        return self

    @field_validator("unit")
    @classmethod
    def _unit(cls, v: str) -> str:
        from pamid.io.units import is_unit

        if not is_unit(v):
            raise ValueError(
                f"unknown unit {v!r}; use rad or deg for an angle, or the tracked output's unit (mm, kPa...)"
            )
        return v

    @property
    def scale(self) -> float:
        return math.pi / 180.0 if self.unit == "deg" else 1.0


class ScenarioConfig(Extensible):
    """One closed-loop run (a plant may add keys of its own: the arm's ``theta2_deg``,
    ``payload_kg``, ``tau_load_Nm``)."""

    extension_section: ClassVar[str] = "control.scenarios"

    name: str = Field(
        description="name in reports and file names (control_NAME.png); no '/', '\\' or control characters"
    )
    reference: ReferenceConfig = ReferenceConfig()

    _name = field_validator("name")(classmethod(lambda cls, v: check_name(v)))
    duration_s: float | None = Field(None, gt=0)
    weight: float = Field(1.0, ge=0, description="weight of this scenario's angle RMSE in the tuning fitness")


class SimulationConfig(Extensible):
    """Closed-loop timing and initial state (a plant may add keys: the arm's ``initial_pressure_kPa``)."""

    extension_section: ClassVar[str] = "control.simulation"

    sample_time_ms: float = Field(10.0, gt=0, description="controller sample time Ts (ms)")
    step_ms: float = Field(1.0, gt=0, description="largest internal RK4 step (ms)")

    _step = field_validator("step_ms")(classmethod(lambda cls, v: check_step_ms(v)))
    duration_s: float = Field(20.0, gt=0)
    start_on_reference: bool = Field(True, description="start at the reference's angle and velocity")


class ControlSensorsConfig(Strict):
    """Sensor models of the closed loop."""

    encoder_counts_per_rev: Int | None = Field(None, ge=1)
    pressure_noise_kPa: float = Field(0.0, ge=0)
    velocity: Literal["exact", "difference"] = "exact"


class ControlConfig(Extensible):
    """A ``pamid control`` / ``pamid tune-controller`` config (a plant may add keys of its own:
    the arm's ``theta2_controller``)."""

    extension_section: ClassVar[str] = "control"

    seed: Int = Field(0, ge=0)
    output_dir: OutputDir = Path("runs/control")
    plots: bool = Field(
        True,
        description="write the run's figures (PNG); false leaves them out, for runs nobody looks at "
        "(a sweep, a script)",
    )
    model: ModelRef = Field(
        "pam-arm", description="the plant: a registered model with a closed-loop adapter (pam-arm, pam-joint)"
    )
    constants: Any = Field(None, description="fixed constants of the model (its identify config's schema)")
    plant: Any = Field(None, description="the simulated plant (schema of the model's closed-loop adapter)")
    controller: ControllerConfig = ControllerConfig()
    simulation: SimulationConfig = SimulationConfig()
    sensors: ControlSensorsConfig = ControlSensorsConfig()
    scenarios: list[ScenarioConfig] = Field(min_length=1)
    ga: GAConfig = GAConfig()
    compute: ComputeConfig | None = Field(None, description="a Dask cluster to run on (null: this process)")
    source: Path | None = Field(None, exclude=True)

    _desc: Any = PrivateAttr(None)

    @field_validator("ga")
    @classmethod
    def _objective(cls, v: GAConfig) -> GAConfig:
        if v.objective != "fitness":
            raise ValueError("objective: a tuning cost has no noise level; remove ga.objective")
        if v.windows is not None:
            raise ValueError("windows: a tuning scenario is simulated whole, not cut into windows; remove ga.windows")
        if v.polish.enabled and v.polish.method == "least-squares":
            raise ValueError(
                "polish.method: least-squares needs a residual vector and a tuning cost has none; "
                "use Powell, Nelder-Mead or CMA-ES"
            )
        return v

    @model_validator(mode="before")
    @classmethod
    def _sections(cls, data, info):
        """``constants`` with the model's schema, ``plant`` with its adapter's."""
        data = _constants_for(data, info)
        if not isinstance(data, dict):
            return data
        ref = _model_ref(data.get("model", "pam-arm"))
        if ref is None or (isinstance(ref, str) and ref not in registry.names()):
            return data  # the model field reports the problem
        desc = descriptor_of(ref, _base_of(info))
        adapter = _adapter_of(desc)
        data = _split_plant_keys(data, adapter, desc.name)
        given = data.get("plant")
        if isinstance(given, adapter.plant_schema):
            return data
        if given is not None and not isinstance(given, dict):
            raise ValueError(f"plant must be a mapping, got {given!r}")
        try:
            obj = adapter.plant_schema.model_validate(given or {}, context=getattr(info, "context", None))
        except ValidationError as exc:
            where, msg = _validation_message(exc)
            if msg.startswith("unknown key"):
                msg += f" (keys of the {desc.name} plant: {', '.join(adapter.plant_schema.model_fields)})"
            raise ValueError(f"plant.{where}: {msg}" if where else f"plant: {msg}") from None
        return {**data, "plant": obj}

    _model_name = field_validator("model", mode="before")(classmethod(lambda cls, v: _check_model_name(v)))

    @property
    def descriptor(self):
        """The registry's description of the plant model."""
        if self._desc is None:
            self._desc = descriptor_of(self.model, self.source.parent if self.source is not None else None)
        return self._desc

    @property
    def adapter(self):
        """The plant's :class:`~pamid.control.adapter.ClosedLoopAdapter`."""
        return _adapter_of(self.descriptor, self.plant)

    @property
    def model_name(self) -> str:
        return self.descriptor.name

    def build_model(self):
        """The plant model with the config's constants (SI)."""
        return self.descriptor.default_model() if self.constants is None else self.constants.model()

    def forced(self) -> dict[str, float]:
        """Parameter values that the model's options fix (user units)."""
        return dict(self.descriptor.forced(self)) if self.descriptor.forced is not None else {}

    @model_validator(mode="after")
    def _for_plant(self, info) -> ControlConfig:
        desc = descriptor_of(self.model, _base_of(info) or (self.source.parent if self.source else None))
        self._desc = desc
        adapter = _adapter_of(desc)
        if self.constants is None and desc.constants is not None:
            self.__dict__["constants"] = desc.constants()  # not an assignment: no re-validation
        if self.plant is None:
            self.__dict__["plant"] = adapter.plant_schema()
        adapter = _adapter_of(desc, self.plant)
        self.controller.check_for(adapter.controllers, adapter.default_controller, desc)
        if adapter.error_unit is not None and "error_unit" in self.controller.model_fields_set:
            raise ValueError(
                f"controller.error_unit: the PID's error of {desc.name} is in its tracked output's unit "
                f"({adapter.tracked_unit}); remove error_unit"
            )
        if adapter.error_unit is None:
            for i, sc in enumerate(self.scenarios):
                if sc.reference.unit not in ("rad", "deg"):
                    raise ValueError(f"scenarios[{i}].reference.unit: {sc.reference.unit!r}: use rad or deg")
        check_samples(self.simulation.duration_s, self.simulation.sample_time_ms, "simulation.duration_s")
        for i, sc in enumerate(self.scenarios):
            if sc.duration_s is not None:
                check_samples(sc.duration_s, self.simulation.sample_time_ms, f"scenarios[{i}].duration_s")
        names = [s.name for s in self.scenarios]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"scenario names must be unique, {dup[0]!r} appears twice")
        return self


def _split_plant_keys(data: dict, adapter, model: str) -> dict:
    """The plant's own keys of the config, its ``simulation`` and each scenario split off
    (:func:`~pamid.config.common.split_extension`, the adapter's ``extensions``); a key that
    another built-in plant declares is refused naming it."""
    plants = []
    for d in registry.builtin().values():
        make = adapter_for(d)
        if make is not None and not getattr(make, "per_plant", False):
            plants.append(_Named(d.name, make().extensions))
    ext = adapter.extensions or {}
    out = split_extension(data, ext.get("control"), "", model, extension_owners("control", plants))
    sim = out.get("simulation")
    if isinstance(sim, dict) or (sim is None and ext.get("control.simulation") is not None):
        owners = extension_owners("control.simulation", plants)
        out["simulation"] = split_extension(sim or {}, ext.get("control.simulation"), "simulation.", model, owners)
    items = out.get("scenarios")
    if isinstance(items, list):
        owners = extension_owners("control.scenarios", plants)
        out["scenarios"] = [
            split_extension(it, ext.get("control.scenarios"), f"scenarios[{i}].", model, owners)
            for i, it in enumerate(items)
        ]
    return out


class _Named:
    def __init__(self, name: str, extensions) -> None:
        self.name, self.extensions = name, extensions


def _adapter_of(desc, plant=None):
    """The closed-loop adapter of a model descriptor (for the config's ``plant`` section);
    ValueError when it has none."""
    make = adapter_for(desc)
    if make is None:
        raise ValueError(
            f"model: {desc.name} cannot be controlled: it has no closed-loop adapter, and no input a "
            "controller may drive with an output that is a state (see docs/controllers.md)"
        )
    try:
        return make(plant) if getattr(make, "per_plant", False) else make()
    except PamidError as exc:
        raise ValueError(f"model: the closed-loop adapter of {desc.name} does not load: {exc.what}") from None


def load_control_config(path: str | Path, overrides: dict | None = None) -> ControlConfig:
    """Read and validate a control config; relative paths resolve against its folder."""
    p = Path(path)
    raw = read_yaml(p)
    check_kind(raw, "control", p)
    cfg = _validate(ControlConfig, _merge(raw, overrides or {}), p)
    base = p.resolve().parent
    cfg.output_dir = _resolve(base, cfg.output_dir)
    for s in cfg.scenarios:
        if s.reference.file is not None:
            s.reference.file = _resolve(base, s.reference.file)
    for name in type(cfg.plant).model_fields:  # files named in the plant section (a parameter file)
        value = getattr(cfg.plant, name)
        if isinstance(value, Path):
            cfg.plant.__dict__[name] = _resolve(base, value)
    cfg.source = p.resolve()
    _log.info(
        "config %s: control, controller %s, %d scenario(s), output_dir %s",
        cfg.source,
        cfg.controller.type,
        len(cfg.scenarios),
        cfg.output_dir,
    )
    return cfg
