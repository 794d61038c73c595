"""The identify config: experiments, parameters, simulator, fitness, uncertainty."""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import (
    Field,
    PrivateAttr,
    field_validator,
    model_validator,
)

from pamid.config.common import (
    DEFAULT_STEP_MS,
    Extensible,
    Int,
    OutputDir,
    Strict,
    check_name,
    check_step_ms,
    yaml_switch,
)
from pamid.config.model import ModelRef, ModelSection, _base_of, _check_param_names, _extensions_for, descriptor_of
from pamid.config.search import DEFAULT_SEARCH, ComputeConfig, GAConfig
from pamid.errors import ConfigError, shown
from pamid.io.logs import LogFormat

# --------------------------------------------------------------------------- loading
from pamid.models.base import ParamSpec
from pamid.models.registry import ModelDescriptor


class ParameterConfig(Strict):
    """Search settings of one parameter, in the paper's units (see docs/config.md)."""

    lower: float | None = Field(None, description="lower bound (default: Table 4)")
    upper: float | None = Field(None, description="upper bound (default: Table 4)")
    fixed: float | None = Field(None, description="hold the parameter at this value")
    initial: float | None = Field(None, description="initial guess, seeded into the first population")

    @field_validator("lower", "upper", "fixed", "initial")
    @classmethod
    def _finite(cls, v):
        if v is not None and not math.isfinite(v):
            raise ValueError(f"must be a finite number, got {v}")
        return v


class ExperimentConfig(Extensible):
    """One log to fit (a model may add keys of its own: the arm's ``configuration``)."""

    extension_section: ClassVar[str] = "identify.experiments"

    name: str | None = Field(
        None, description="name in reports and file names (default: the file stem); no '/', '\\' or control characters"
    )
    log: Path = Field(description="CSV or Parquet file, relative to the config's folder")

    _name = field_validator("name")(classmethod(lambda cls, v: check_name(v)))
    window: tuple[float, float] | None = Field(None, description="[start, end] time window (s)")
    resample: bool = Field(False, description="resample a non-uniform log onto a uniform grid")
    format: LogFormat | None = Field(None, description="column mapping for this log (default: the top-level format)")

    @field_validator("window")
    @classmethod
    def _window_order(cls, v):
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"window start must be before its end, got {list(v)}")
        return v


class SimulatorConfig(Strict):
    """Integrator settings."""

    step_ms: float = Field(
        DEFAULT_STEP_MS,
        gt=0,
        le=1000,
        description="largest internal RK4 step (ms); default: the model's (the arm 2.5 ms), else 5 ms",
    )

    _step = field_validator("step_ms")(classmethod(lambda cls, v: check_step_ms(v)))
    _switch = field_validator("step_check", mode="before")(classmethod(lambda cls, v: yaml_switch(v)))
    step_check: Literal["refine", "check", "off"] = Field(
        "refine",
        description="per log, halve the step until step doubling puts the reported parameter set's outputs "
        "within tolerance; refine: then re-optimise locally at those steps; check: only re-score; off: fixed step",
    )
    tolerance: dict[str, float] | None = Field(
        None,
        description="largest RK4 error per signal, in the fitness units (default: the model's, "
        "the arm 0.01 deg and 0.5 kPa; else 1 % of the signal's standard deviation)",
    )
    backend: Literal["numba", "numpy"] = Field("numba", description="compiled (numba) or pure numpy")
    threads: Int | None = Field(None, ge=1, description="numba threads (default: all cores)")
    initial_velocity: Literal["derivative", "zero"] = Field(
        "zero", description="initial omega: 0 (log starts at rest) or the smoothed derivative of the logged angle"
    )
    initial_state: Literal["measured", "estimate"] = Field(
        "measured",
        description="each log starts from its first sample (measured), or the first-sample values of "
        "initial_signals are fitted per log as nuisance parameters (estimate)",
    )
    initial_signals: list[str] | None = Field(
        None, description="signals whose first-sample value is estimated (default: every measured output)"
    )
    initial_range: dict[str, float] | None = Field(
        None,
        description="half-width of each estimated first-sample value's search around the measured sample, "
        "fitness units (default: 10 x the log's noise level)",
    )

    @field_validator("tolerance")
    @classmethod
    def _positive_tolerance(cls, v):
        for name, x in (v or {}).items():
            if not (math.isfinite(x) and x > 0):
                raise ValueError(f"the tolerance of {shown(name)} must be a positive number, got {x!r}")
        return v


class FitnessConfig(Strict):
    """The fitness (eq. 20) and the units in which errors are reported.

    ``units`` and ``weights`` are keyed by the model's output signals (the arm: theta1, p_left,
    p_right); signals not given take the model's default unit and weight 1. They are checked
    against the model by :class:`IdentifyConfig`.
    """

    variant: Literal["rmse", "nrmse", "noise"] = Field(
        "rmse", description="RMSE (paper), RMSE / std(measured), or RMSE / the noise level estimated from the logs"
    )
    units: dict[str, str] = Field(default_factory=dict)
    weights: dict[str, float] = Field(default_factory=dict)

    @field_validator("weights")
    @classmethod
    def _weights(cls, v: dict[str, float]) -> dict[str, float]:
        for k, w in v.items():
            if not (math.isfinite(w) and w >= 0):
                raise ValueError(f"weight of {k} must be a finite number >= 0, got {w}")
        return v

    def resolved(self, desc: ModelDescriptor) -> FitnessConfig:
        """Units and weights completed with the model's defaults; ValueError for unknown signals/units."""
        outputs = tuple(desc.report_units)
        # filled in one loop below: values of either kind
        units: dict[str, Any] = desc.units()
        weights: dict[str, Any] = {k: 1.0 for k in outputs}
        for key, given, out in (("units", self.units, units), ("weights", self.weights, weights)):
            for k, v in given.items():
                if k not in outputs:
                    close = difflib.get_close_matches(k, outputs, n=1)
                    hint = f"did you mean {close[0]!r}? " if close else ""
                    raise ValueError(
                        f"fitness.{key}: unknown signal {k!r} of model {desc.name}; {hint}"
                        f"expected one of {', '.join(outputs)}"
                    )
                if key == "units" and v not in desc.report_units[k]:
                    raise ValueError(
                        f"fitness.units: unit {v!r} for {k}; expected one of {', '.join(desc.report_units[k])}"
                    )
                out[k] = v
        if not any(w > 0 for w in weights.values()):
            raise ValueError("fitness.weights: at least one weight must be positive")
        return FitnessConfig(variant=self.variant, units=units, weights=weights)


class UncertaintyConfig(Strict):
    """The parameter uncertainty identify computes after the search (docs/uncertainty.md)."""

    enabled: bool = Field(True, description="covariance, intervals and undetermined directions after the search")
    _switch = field_validator("profiles", mode="before")(classmethod(lambda cls, v: yaml_switch(v)))
    profiles: Literal["auto", "on", "off"] = Field(
        "auto", description="profile likelihoods: 'auto' when they cost at most budget x the search's time"
    )
    budget: float = Field(0.2, ge=0, description="largest cost of the assessment, as a fraction of the search's time")
    grid: Int = Field(6, ge=2, le=40, description="profile points per parameter")


class IdentifyConfig(ModelSection, Extensible):
    """A complete ``pamid identify`` experiment (see docs/config.md); a model may add keys of
    its own (the arm's ``muscles``)."""

    extension_section: ClassVar[str] = "identify"

    seed: Int = Field(0, ge=0, description="seed of the numpy Generator (>= 0): same seed, same result")
    output_dir: OutputDir = Field(Path("runs/identify"), description="where results go (relative to the config)")
    plots: bool = Field(
        True,
        description="write the run's figures (PNG); false leaves them out, for runs nobody looks at "
        "(a sweep, a script)",
    )
    model: ModelRef = Field(
        "pam-arm",
        description="the plant: a registered model's name (pam-arm, pam-joint, cascaded-tanks, or one "
        "an installed package provides) or {python: path/to/file.py:ClassName}",
    )
    constants: Any = Field(None, description="fixed constants of the model (schema depends on model)")
    format: LogFormat | None = Field(
        None, description="default column mapping of the logs (the arm has a default; other models need one)"
    )
    experiments: list[ExperimentConfig] = Field(min_length=1)
    validation: list[ExperimentConfig] = Field(
        default_factory=list, description="logs never fitted, scored beside the training logs"
    )
    parameters: dict[str, ParameterConfig] = Field(default_factory=dict)
    simulator: SimulatorConfig = SimulatorConfig()
    uncertainty: UncertaintyConfig = UncertaintyConfig()
    ga: GAConfig = Field(
        default_factory=lambda: GAConfig.model_validate(DEFAULT_SEARCH),
        description="the search (absent: DEFAULT_SEARCH, islands for a fit from scratch; a section: the paper's GA "
        "with what it sets)",
    )
    compute: ComputeConfig | None = Field(None, description="a Dask cluster to run on (null: this process)")
    fitness: FitnessConfig = FitnessConfig()
    #: the ``ga`` section is the default search (the file had none), whatever overrides changed
    _default_ga: bool = PrivateAttr(False)
    source: Path | None = Field(None, exclude=True, description="the file the config came from (set by the loader)")

    @property
    def model_name(self) -> str:
        """The chosen model's name."""
        return self.descriptor.name

    @property
    def uses_default_search(self) -> bool:
        """The ``ga`` section is :data:`DEFAULT_SEARCH` (the config gave none), whatever
        overrides then changed."""
        return "ga" not in self.model_fields_set or self._default_ga

    def windows_refusal(self) -> tuple[str, str] | None:
        """Why ``ga.windows`` cannot apply to this config, with the fix, or None where it can
        (or is not set): the model's state must follow from its measured outputs
        (:attr:`~pamid.models.base.Model.window_starts`), and the first samples must not be
        estimated per log. The default search then leaves its windows out."""
        if self.ga.windows is None:
            return None
        if not getattr(self.build_model(), "window_starts", False):
            return (
                f"model {self.model_name}'s state at a window's start does not follow from its measured outputs",
                "remove ga.windows (a model whose state does sets window_starts = True)",
            )
        if self.simulator.initial_state == "estimate":
            return (
                "the logs' first samples are estimated (simulator.initial_state: estimate), a window's are not",
                "remove ga.windows, or set simulator.initial_state: measured",
            )
        return None

    @property
    def spec(self) -> ParamSpec:
        """The parameters of the model with the config's constants (names, user units,
        default bounds): a model's options may add parameters of their own."""
        return self.build_model().params

    @property
    def log_format(self) -> LogFormat:
        """The default column mapping (the model's built-in one when none is given)."""
        if self.format is not None:
            return self.format
        if self.descriptor.default_format is None:
            raise ConfigError(
                f"model {self.model_name} has no default column mapping",
                where="format",
                hint="give a format: section (docs/config.md)",
            )
        return LogFormat.model_validate(self.descriptor.default_format)

    def fitness_resolved(self) -> FitnessConfig:
        """The fitness settings completed with the model's default units and weights."""
        return self.fitness.resolved(self.descriptor)

    def forced(self) -> dict[str, float]:
        """Parameter values that the model's options fix (user units)."""
        return dict(self.descriptor.forced(self)) if self.descriptor.forced is not None else {}

    @model_validator(mode="before")
    @classmethod
    def _extensions(cls, data, info):
        """The model's own keys of the config and of each log (:func:`split_extension`)."""
        return _extensions_for(
            data, info, "identify", {"experiments": "identify.experiments", "validation": "identify.experiments"}
        )

    @model_validator(mode="after")
    def _bounds(self, info) -> IdentifyConfig:
        desc = descriptor_of(self.model, _base_of(info) or (self.source.parent if self.source else None))
        self._desc = desc
        if self.constants is None and desc.constants is not None:
            self.__dict__["constants"] = desc.constants()  # not an assignment: no re-validation
        spec = self.build_model().params  # a model's options may add parameters
        _check_param_names(self.parameters, spec, desc.name)
        self.fitness.resolved(desc)  # raises for unknown signals or units
        if "step_ms" not in self.simulator.model_fields_set and desc.default_step_ms is not None:
            # the model's own default step (a copy: the section's default instance is shared)
            step = check_step_ms(float(desc.default_step_ms))
            self.__dict__["simulator"] = self.simulator.model_copy(update={"step_ms": step})
        if self.format is None and desc.default_format is None and any(e.format is None for e in self.experiments):
            ins = ", ".join(desc.inputs)
            raise ValueError(
                f"format: model {desc.name} needs a column mapping of its signals: the inputs {ins} "
                f"and the measured outputs ({', '.join(desc.outputs)}); see docs/config.md"
            )
        if desc.check_config is not None:
            desc.check_config(self)
        for name, pc in self.parameters.items():
            p = spec[name]
            lo = p.lower if pc.lower is None else pc.lower
            hi = p.upper if pc.upper is None else pc.upper
            if lo > hi:
                raise ValueError(
                    f"parameters.{name}: lower bound {lo} is above upper bound {hi} (did you swap lower and upper?)"
                )
            for key in ("fixed", "initial"):
                val = getattr(pc, key)
                if val is not None and not lo <= val <= hi:
                    raise ValueError(f"parameters.{name}.{key}: value {val} lies outside its bounds [{lo}, {hi}]")
        for key, logs in (("experiment", self.experiments), ("validation log", self.validation)):
            names = [e.name or e.log.stem for e in logs]
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{key} names must be unique, {dup[0]!r} appears twice (set 'name:')")
        return self

    def bounds(self):
        """``(lower, upper, fixed, initial)`` in the model's user units after applying the overrides."""
        spec = self.spec
        lower = spec.lower.copy()
        upper = spec.upper.copy()
        fixed: dict[str, float] = {}
        initial: dict[str, float] = {}
        for name, v in self.forced().items():
            i = spec.index(name)
            lower[i], upper[i] = min(lower[i], v), max(upper[i], v)
            fixed[name] = v
        for name, pc in self.parameters.items():
            i = spec.index(name)
            if pc.lower is not None:
                lower[i] = pc.lower
            if pc.upper is not None:
                upper[i] = pc.upper
            if pc.fixed is not None:
                fixed[name] = pc.fixed
            if pc.initial is not None:
                initial[name] = pc.initial
        return lower, upper, fixed, initial
