"""YAML configs of ``pamid control`` and ``pamid tune-controller`` (pydantic schema).

Units are in the key names or stated per key: angles of references in ``unit`` (rad or
deg), times in s or ms, pressures in kPa, lengths in mm. Unknown keys are errors, like the
identify config (:mod:`pamid.io.config`, whose loader and messages this reuses).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from pamid.control.gains import CONTROLLERS
from pamid.io.config import (ConstantsConfig, GAConfig, Int, Strict, _check_param_names, _merge, _resolve, _validate,
                             check_name, check_samples, check_step_ms, read_yaml)

__all__ = ["ControlConfig", "load_control_config", "ScenarioConfig", "ReferenceConfig"]


class ControllerConfig(Strict):
    """The theta1 controller: its type, gains and tuning bounds."""

    type: Literal["hosmc", "smc2", "tsmc", "pid", "pid-standard"] = "hosmc"
    gains: dict[str, float] = Field(default_factory=dict, description="gain values (default: the type's defaults)")
    bounds: dict[str, tuple[float, float]] = Field(default_factory=dict, description="tuning range per gain")
    fixed: dict[str, float] = Field(default_factory=dict, description="gains held during tuning")
    error_unit: Literal["rad", "deg"] = Field("rad", description="unit of the PID's error")
    model_parameters: dict[str, float] = Field(
        default_factory=dict, description="the controller's own parameter estimate (paper units); default: the plant's nominal")

    _mp = field_validator("model_parameters")(classmethod(lambda cls, v: _check_param_names(v)))

    @model_validator(mode="after")
    def _names(self) -> "ControllerConfig":
        spec = CONTROLLERS[self.type]
        for key in ("gains", "bounds", "fixed"):
            for name in getattr(self, key):
                if name not in spec.gains:
                    raise ValueError(f"{key}: unknown gain {name!r} for {self.type}; its gains are {', '.join(spec.gains)}")
        for name, (lo, hi) in self.bounds.items():
            if lo > hi:
                raise ValueError(f"bounds.{name}: lower {lo} is above upper {hi} (did you swap them?)")
        return self


class Theta2PIDConfig(Strict):
    """PID of the theta2 axis: pressure command (bar gauge) per error unit (paper: P 3, I 0.12, D 0.04)."""

    kp: float = 3.0
    ki: float = 0.12
    kd: float = 0.04
    tf_s: float = Field(0.01, ge=0)
    error_unit: Literal["rad", "deg"] = "deg"


class RAxisConfig(Strict):
    """The assumed theta2 axis (docs/controllers.md)."""

    tau_s: float = Field(0.1, gt=0, description="pressure regulator lag (s)")
    p_max_bar: float = Field(10.0, gt=0, description="regulator range, gauge (bar)")
    lever_mm: float = Field(7.6, gt=0)
    stiffness_Nm_per_rad: float = Field(0.2, ge=0)
    preload_Nm: float = Field(0.05)
    inertia_kgm2: float = Field(0.02, gt=0)
    damping_Nms_per_rad: float = Field(2.5, ge=0)


class PlantConfig(Strict):
    """The simulated arm: parameters (paper units), mismatch against the controller's model."""

    parameters: dict[str, float] = Field(default_factory=dict, description="default: Table 4")
    mismatch_percent: dict[str, float] = Field(default_factory=dict, description="plant = nominal * (1 + pct/100)")
    raxis: RAxisConfig = RAxisConfig()

    _p = field_validator("parameters", "mismatch_percent")(classmethod(lambda cls, v: _check_param_names(v)))


class ReferenceConfig(Strict):
    """A theta1 reference (or a circle for both axes)."""

    kind: Literal["sine", "multisine", "step", "csv", "circle"] = "sine"
    unit: Literal["rad", "deg"] = "rad"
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
    def _consistent(self) -> "ReferenceConfig":
        if self.kind == "multisine" and (not self.frequencies_hz or len(self.amplitudes) != len(self.frequencies_hz)):
            raise ValueError("a multisine needs frequencies_hz and as many amplitudes")
        if self.kind == "step" and len(self.times_s) != len(self.levels):
            raise ValueError("a step reference needs as many levels as times_s")
        if self.kind == "csv" and self.file is None:
            raise ValueError("a csv reference needs file")
        return self

    @property
    def scale(self) -> float:
        return math.pi / 180.0 if self.unit == "deg" else 1.0


class ScenarioConfig(Strict):
    """One closed-loop run."""

    name: str = Field(description="name in reports and file names (control_NAME.png); no '/', '\\' or control "
                                  "characters")
    reference: ReferenceConfig = ReferenceConfig()

    _name = field_validator("name")(classmethod(lambda cls, v: check_name(v)))
    theta2_deg: float = Field(0.0, ge=0, le=180, description="fixed theta2 for single-axis runs (deg)")
    payload_kg: float = Field(0.0, ge=0, description="point mass at the end effector (plant only)")
    tau_load_Nm: float = Field(0.0, description="constant external torque on theta1")
    duration_s: float | None = Field(None, gt=0)
    weight: float = Field(1.0, ge=0, description="weight of this scenario's angle RMSE in the tuning fitness")


class SimulationConfig(Strict):
    """Closed-loop timing and initial state."""

    sample_time_ms: float = Field(10.0, gt=0, description="controller sample time Ts (ms)")
    step_ms: float = Field(1.0, gt=0, description="largest internal RK4 step (ms)")

    _step = field_validator("step_ms")(classmethod(lambda cls, v: check_step_ms(v)))
    duration_s: float = Field(20.0, gt=0)
    initial_pressure_kPa: tuple[float, float] = Field((300.0, 300.0), description="absolute, muscles a and b")
    start_on_reference: bool = Field(True, description="start at the reference's angle and velocity")


class ControlSensorsConfig(Strict):
    """Sensor models of the closed loop."""

    encoder_counts_per_rev: Int | None = Field(None, ge=1)
    pressure_noise_kPa: float = Field(0.0, ge=0)
    velocity: Literal["exact", "difference"] = "exact"


class ControlConfig(Strict):
    """A ``pamid control`` / ``pamid tune-controller`` config."""

    seed: Int = Field(0, ge=0)
    output_dir: Path = Path("runs/control")
    constants: ConstantsConfig = ConstantsConfig()
    plant: PlantConfig = PlantConfig()
    controller: ControllerConfig = ControllerConfig()
    theta2_controller: Theta2PIDConfig = Theta2PIDConfig()
    simulation: SimulationConfig = SimulationConfig()
    sensors: ControlSensorsConfig = ControlSensorsConfig()
    scenarios: list[ScenarioConfig] = Field(min_length=1)
    ga: GAConfig = GAConfig()
    source: Path | None = Field(None, exclude=True)

    @model_validator(mode="after")
    def _unique(self) -> "ControlConfig":
        check_samples(self.simulation.duration_s, self.simulation.sample_time_ms, "simulation.duration_s")
        for i, sc in enumerate(self.scenarios):
            if sc.duration_s is not None:
                check_samples(sc.duration_s, self.simulation.sample_time_ms, f"scenarios[{i}].duration_s")
        names = [s.name for s in self.scenarios]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"scenario names must be unique, {dup[0]!r} appears twice")
        return self


def load_control_config(path: str | Path, overrides: dict | None = None) -> ControlConfig:
    """Read and validate a control config; relative paths resolve against its folder."""
    p = Path(path)
    cfg = _validate(ControlConfig, _merge(read_yaml(p), overrides or {}), p)
    base = p.resolve().parent
    cfg.output_dir = _resolve(base, cfg.output_dir)
    for s in cfg.scenarios:
        if s.reference.file is not None:
            s.reference.file = _resolve(base, s.reference.file)
    cfg.source = p.resolve()
    return cfg
