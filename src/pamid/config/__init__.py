"""YAML experiment configs, validated with pydantic.

Every config is read with ``yaml.safe_load`` (bounded: :mod:`pamid.io.yamlfile`) and
validated against a schema in which unknown keys are errors. Problems become one
:class:`~pamid.errors.ConfigError` line: ``FILE: key.path: what (how to fix)``. Relative
paths in a config resolve against the config file's folder. Units are the user's and named
in the keys (``step_ms``, ``p_atm_kPa``...); they are converted to SI where the config is
turned into a model.

The package is split by concern: :mod:`~pamid.config.common` (the strict base, limits),
:mod:`~pamid.config.messages` (one-line errors), :mod:`~pamid.config.model` (``model:`` and
its declared ``constants:``), :mod:`~pamid.config.search` (``ga:`` and ``compute:``),
:mod:`~pamid.config.identify`, :mod:`~pamid.config.synth`, :mod:`~pamid.config.control`
(the three config kinds) and
:mod:`~pamid.config.loading` (files, kinds, overrides).
"""

from pamid.config.common import (
    DEFAULT_STEP_MS,
    MAX_GENERATIONS,
    MAX_POPULATION,
    MAX_SAMPLES,
    SYNTH_STEP_MS,
    WORKERS_PER_CPU,
    Int,
    Strict,
    check_name,
    check_samples,
)
from pamid.config.identify import (
    ExperimentConfig,
    FitnessConfig,
    IdentifyConfig,
    ParameterConfig,
    SimulatorConfig,
)
from pamid.config.loading import load_config, load_identify_config, load_synth_config, read_yaml
from pamid.config.model import ConstantsConfig, PythonModel, descriptor_of
from pamid.config.search import ComputeConfig, GAConfig, PolishConfig
from pamid.config.synth import SynthConfig
from pamid.models.arm import MusclesConfig  # the arm's (it declares its own config keys)

__all__ = [
    "ConstantsConfig",
    "ParameterConfig",
    "ExperimentConfig",
    "SimulatorConfig",
    "PolishConfig",
    "GAConfig",
    "ComputeConfig",
    "FitnessConfig",
    "MusclesConfig",
    "IdentifyConfig",
    "SynthConfig",
    "PythonModel",
    "Strict",
    "descriptor_of",
    "load_config",
    "load_identify_config",
    "load_synth_config",
    "read_yaml",
    "DEFAULT_STEP_MS",
    "SYNTH_STEP_MS",
    "MAX_POPULATION",
    "MAX_GENERATIONS",
    "WORKERS_PER_CPU",
    "MAX_SAMPLES",
    "Int",
    "check_name",
    "check_samples",
]
