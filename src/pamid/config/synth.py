"""The synth config: a synthetic log's truth model, excitation, sensors, noise."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, ClassVar, Literal

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from pamid.config.common import (
    SYNTH_STEP_MS,
    Extensible,
    Int,
    OutputDir,
    Strict,
    check_name,
    check_samples,
    check_step_ms,
)
from pamid.config.model import ModelRef, ModelSection, _base_of, _check_param_names, _extensions_for, descriptor_of
from pamid.io.logs import LogFormat

# --------------------------------------------------------------------------- loading
from pamid.synthesis import closed_loop_synth


class ReferenceConfig(Strict):
    """A waveform for synth (angle reference in deg, or valve command in [-1, 1])."""

    kind: Literal["multisine", "sine", "chirp", "steps"] = "multisine"
    amplitude: float = Field(18.0, ge=0, description="deg for a PID reference, valve units for a command")
    frequencies_hz: list[float] = Field(default_factory=lambda: [0.05, 0.11, 0.19, 0.31, 0.5, 0.8])
    f0_hz: float = Field(0.05, gt=0)
    f1_hz: float = Field(1.0, gt=0)
    hold_s: tuple[float, float] = (0.5, 2.0)
    offset: float = 0.0


class PIDConfig(Strict):
    """Synth's PID on the angle error in rad, output in valve units."""

    kp: float = Field(1.0, ge=0)
    ki: float = Field(0.5, ge=0)
    kd: float = Field(0.0, ge=0)
    tau_d_s: float = Field(0.02, gt=0)


class ExcitationConfig(Strict):
    """What drives the synthetic logs."""

    kind: Literal["pid", "multisine", "sine", "chirp", "steps"] = "pid"
    reference: ReferenceConfig = ReferenceConfig()
    pid: PIDConfig = PIDConfig()


class SensorsConfig(Strict):
    """Sensor models of synthetic logs."""

    encoder_counts_per_rev: Int | None = Field(8000, ge=1)
    pressure_noise_kPa: float = Field(0.5, ge=0)


class InputWaveConfig(Strict):
    """The waveform of one model input in a synth config (values in the unit of the input's
    column in ``format``)."""

    kind: Literal["multisine", "sine", "chirp", "steps"] = "steps"
    amplitude: float = Field(1.0, ge=0, description="peak deviation from the offset (the column's unit)")
    offset: float = Field(0.0, description="centre value (the column's unit)")
    frequencies_hz: list[float] = Field(default_factory=lambda: [0.05, 0.11, 0.19, 0.31, 0.5, 0.8])
    f0_hz: float = Field(0.05, gt=0)
    f1_hz: float = Field(1.0, gt=0)
    hold_s: tuple[float, float] = Field((0.5, 2.0), description="range of the hold time of each step (s)")
    minimum: float | None = Field(None, description="clip the waveform below this (the column's unit)")
    maximum: float | None = Field(None, description="clip the waveform above this (the column's unit)")


class SynthLogConfig(Extensible):
    """One synthetic log to write (a model may add keys of its own: the arm's ``configuration``)."""

    extension_section: ClassVar[str] = "synth.logs"

    name: str

    _name = field_validator("name")(classmethod(lambda cls, v: check_name(v)))
    path: Path
    inputs: dict[str, InputWaveConfig] | None = Field(
        None, description="this log's own waveforms (open loop), over the top-level inputs"
    )


class SynthConfig(ModelSection, Extensible):
    """A ``pamid synth`` run: parameter set, excitation, sensors, output files.

    The arm is driven by ``excitation:`` (an open-loop valve command or a PID on the measured
    angle) with ``sensors:``; any model can instead be driven open loop by ``inputs:`` (one
    waveform per model input) with ``noise:`` on its outputs.
    """

    extension_section: ClassVar[str] = "synth"

    seed: Int = Field(0, ge=0)
    model: ModelRef = "pam-arm"
    constants: Any = None
    parameters: dict[str, float] | Path = Field(
        default_factory=dict,
        description="values in the model's units (default: its defaults), or a parameter "
        "file (a params.yaml), relative to the config's folder",
    )
    sample_time_ms: float = Field(10.0, gt=0)
    duration_s: float = Field(20.0, gt=0)
    step_ms: float = Field(SYNTH_STEP_MS, gt=0)

    _step = field_validator("step_ms")(classmethod(lambda cls, v: check_step_ms(v)))
    excitation: ExcitationConfig = ExcitationConfig()
    sensors: SensorsConfig = SensorsConfig()
    inputs: dict[str, InputWaveConfig] | None = Field(None, description="open-loop waveform of each model input")
    initial: dict[str, float] = Field(default_factory=dict, description="initial value of outputs (column units)")
    noise: dict[str, float] = Field(default_factory=dict, description="sensor noise std of each output (column units)")
    format: LogFormat | None = None
    logs: list[SynthLogConfig] = Field(min_length=1)
    output_dir: OutputDir = Path(".")
    source: Path | None = Field(None, exclude=True)

    @model_validator(mode="before")
    @classmethod
    def _extensions(cls, data, info):
        """The model's own keys of the config and of each log (the arm's ``muscles``,
        ``initial_pressure_kPa``, ``configuration``)."""
        return _extensions_for(data, info, "synth", {"logs": "synth.logs"})

    @property
    def open_loop(self) -> bool:
        """Whether the logs are driven by ``inputs:`` waveforms (any model) rather than the
        model's own generator (the arm's ``excitation:``)."""
        return self.inputs is not None or any(lg.inputs for lg in self.logs)

    def waves(self, log: SynthLogConfig) -> dict[str, InputWaveConfig]:
        """The waveform of each input for one log: its own, else the top-level ones."""
        return {**(self.inputs or {}), **(log.inputs or {})}

    @model_validator(mode="after")
    def _for_model(self, info) -> SynthConfig:
        check_samples(self.duration_s, self.sample_time_ms)
        desc = descriptor_of(self.model, _base_of(info) or (self.source.parent if self.source else None))
        self._desc = desc
        if self.constants is None and desc.constants is not None:
            self.__dict__["constants"] = desc.constants()
        if isinstance(self.parameters, dict):
            _check_param_names(self.parameters, self.build_model().params, desc.name)
        if self.format is None:
            if desc.default_format is None:
                raise ValueError(
                    f"format: model {desc.name} needs a column mapping of its inputs "
                    f"({', '.join(desc.inputs)}) and outputs ({', '.join(desc.outputs)})"
                )
            self.__dict__["format"] = LogFormat.model_validate(desc.default_format)
        if not self.open_loop:
            if closed_loop_synth(desc) is None:
                raise ValueError(
                    f"inputs: model {desc.name} is driven open loop: give a waveform for each of its "
                    f"inputs ({', '.join(desc.inputs)})"
                )
        else:
            for i, lg in enumerate(self.logs):
                waves = self.waves(lg)
                unknown = [k for k in waves if k not in desc.inputs]
                if unknown:
                    raise ValueError(
                        f"inputs.{unknown[0]}: not an input of model {desc.name} (its inputs: {', '.join(desc.inputs)})"
                    )
                missing = [k for k in desc.inputs if k not in waves]
                if missing:
                    raise ValueError(
                        f"logs[{i}]: no waveform for input {missing[0]!r} of model {desc.name}; give "
                        f"inputs: {{{', '.join(desc.inputs)}}} (top level or per log)"
                    )
            for key, given in (("initial", self.initial), ("noise", self.noise)):
                bad = [k for k in given if k not in desc.outputs]
                if bad:
                    raise ValueError(
                        f"{key}.{bad[0]}: not an output of model {desc.name} (its outputs: {', '.join(desc.outputs)})"
                    )
            bad = [k for k, v in self.noise.items() if not (math.isfinite(v) and v >= 0)]
            if bad:
                raise ValueError(f"noise.{bad[0]}: must be a finite number >= 0")
        paths = [str(lg.path) for lg in self.logs]
        dup = sorted({x for x in paths if paths.count(x) > 1})
        if dup:
            raise ValueError(f"logs: two logs write the same file {dup[0]!r}; give each its own path")
        return self
