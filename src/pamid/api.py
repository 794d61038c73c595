"""The library API behind the CLI: usable from a notebook.

>>> import pamid
>>> result = pamid.identify("configs/quickstart.yaml")      # doctest: +SKIP
>>> result.params["J_S"], result.fitness                     # doctest: +SKIP

Units: parameters in the model's units (the arm's: the paper's kg mm^2, mm, ...), errors in
the fitness units of the config (deg and kPa by default), time in seconds. Inside,
everything is SI. Each function takes a config (a path or a validated config object) and
returns plain data; the pipelines are in :mod:`pamid.pipeline`.
"""

from __future__ import annotations

from pamid.ga.search import Progress
from pamid.io.params import check_physical, load_params
from pamid.pipeline.control import control, load_gains, tune_controller
from pamid.pipeline.identify import identify
from pamid.pipeline.problem import build_problem, read_initial_state
from pamid.pipeline.results import ControlResult, IdentificationResult, SimulationResult, TuningResult
from pamid.pipeline.simulate import simulate
from pamid.pipeline.steps import check_steps, half_step_check
from pamid.pipeline.synth import synth
from pamid.pipeline.trust import assess, validate

__all__ = [
    "assess",
    "validate",
    "IdentificationResult",
    "SimulationResult",
    "ControlResult",
    "TuningResult",
    "build_problem",
    "identify",
    "simulate",
    "control",
    "tune_controller",
    "load_gains",
    "synth",
    "load_params",
    "check_physical",
    "check_steps",
    "half_step_check",
    "read_initial_state",
    "Progress",
]
