"""What the pipelines return: plain data with the parameters, fits, traces and search record (user units)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from pamid.models.arm import ARM_PARAMS
from pamid.models.base import ParamSpec

SIGNALS = ("theta1", "p_left", "p_right")


@dataclass
class SimulationResult:
    """Replay of the config's logs with one parameter set.

    Attributes
    ----------
    params : dict
        Parameters (paper units).
    fitness : float
        Eq. 20 fitness over all logs.
    rmse : dict
        Pooled RMSE per signal over all logs (fitness units).
    metrics : dict
        ``{"fitness": f, "logs": {NAME: {"rmse": {...}, "fit_percent": {...}}}}``.
    traces : DataFrame
        Columns ``log``, ``time_s``, ``<signal>_measured``, ``<signal>_simulated``.
    units : dict
        Unit of each signal.
    model : str
        The config's model (``pam-arm``, ``pam-joint``, ``cascaded-tanks``, a user's model).
    spec : ParamSpec
        The model's parameters (names, units, defaults, default bounds).
    signals : tuple of str
        The reported output signals, in report order.
    reference_label : str
        What the model's default parameter values are called in reports.
    step_check : dict or None
        The RK4 step of each log and its estimated error (:func:`check_steps`); identify adds
        the half-step comparison. None with ``simulator.step_check: off``, and for a physically
        invalid set or one of the worst fitness.
    initial_state : dict
        With ``simulator.initial_state: estimate``, the estimated first-sample values
        ``{LOG: {SIGNAL: value}}`` (fitness units); empty otherwise.
    """

    params: dict[str, float]
    fitness: float
    rmse: dict[str, float]
    metrics: dict
    traces: pd.DataFrame
    units: dict[str, str]
    model: str = "pam-arm"
    spec: ParamSpec = ARM_PARAMS
    signals: tuple[str, ...] = SIGNALS
    reference_label: str = "default"
    excursions: list | None = None
    step_check: dict | None = None
    initial_state: dict = field(default_factory=dict)


@dataclass(kw_only=True)
class GARecord:
    """What a GA run adds to a result.

    Attributes
    ----------
    history : DataFrame
        Per generation: ``generation``, ``best``, ``mean``, ``std``, ``evaluations``, ``elapsed_s``.
    success : bool
        False if the run was stopped early by a callback or found nothing finite.
    message : str
        Why the GA stopped.
    generations, evaluations : int
        GA counters (identify's evaluations include the polish's).
    elapsed_s : float
        Wall-clock time of the search (s).
    bounds : dict
        ``{name: (lower, upper)}`` searched (user units).
    seed : int
        The seed of the run.
    """

    history: pd.DataFrame = field(default_factory=pd.DataFrame)
    success: bool = True
    message: str = ""
    generations: int = 0
    evaluations: int = 0
    elapsed_s: float = 0.0
    bounds: dict = field(default_factory=dict)
    seed: int = 0


@dataclass
class IdentificationResult(SimulationResult, GARecord):
    """Outcome of :func:`identify`: a :class:`SimulationResult` and a :class:`GARecord`, plus

    Attributes
    ----------
    fixed : dict
        Parameters held fixed.
    polish : dict or None
        ``{"fitness_before", "fitness_after", "nfev"}`` when the polish ran (and
        ``"windows"``, their number, when the search ran on windows of the logs: its
        ``fitness_before`` is on them, ``fitness_after`` on the whole logs).
    step_check : dict or None
        The RK4 step of each log (:func:`check_steps`: ``"mode"``, ``"refined"``,
        ``"tolerance"``, ``"logs"``) and the identified set replayed with half of those steps:
        ``"step_ms"`` (the largest), ``"fitness"``, ``"fitness_half_step"``,
        ``"relative_change"``. A large change means the parameters make the model stiff for
        the step (the fit may exploit integration error).
    """

    fixed: dict = field(default_factory=dict)
    polish: dict | None = None
    uncertainty: Any = None
    uncertainty_note: str = ""
    residual_tests: dict | None = None
    validation: dict | None = None
    envelope: dict | None = None


# ---------------------------------------------------------------- control


@dataclass
class ControlResult:
    """A closed-loop run of one controller on the config's scenarios.

    Attributes
    ----------
    controller : str
        Controller type.
    gains : dict
        Gain values (user units).
    cost : float
        Weighted sum over scenarios of the tracked state's RMSE (in :attr:`unit`: deg for an
        angle); lower is better.
    metrics : dict
        ``{"fitness": cost, "scenarios": {NAME: {TRACKED: {"rmse_UNIT", "max_UNIT"}, "saturation_fraction",
        "control_effort", "stable", ...}}}``; the arm adds ``theta2`` and ``contour``
        (``{"rmse_mm", "max_mm"}``) where they apply.
    traces : DataFrame
        Per scenario and sample: the plant adapter's columns (the arm: references, angles (deg),
        command, pressures (kPa), x, y (mm); the joint: angles, command and pressures (bar)).
    tracked : str
        Report name of the tracked state (``theta1``, ``theta``, a model's output).
    adapter : ClosedLoopAdapter
        The plant's closed-loop adapter (for reports and plots).
    excursions : list of dict or None
        Where the scenarios leave the training envelope of the plant's ``params.yaml``
        (:func:`pamid.identification.diagnostics.signal_excursions`; empty inside; also in
        ``metrics["envelope_excursions"]``); None when the plant's parameters do not come from a
        ``params.yaml`` with an envelope.
    """

    controller: str
    gains: dict[str, float]
    cost: float
    metrics: dict
    traces: pd.DataFrame
    tracked: str = "theta1"
    adapter: Any = field(default=None, repr=False)
    excursions: list | None = None

    @property
    def unit(self) -> str:
        """Report unit of the tracked state (``"deg"`` for an angle)."""
        return getattr(self.adapter, "tracked_unit", "deg")


@dataclass
class TuningResult(ControlResult, GARecord):
    """Outcome of :func:`tune_controller`: a :class:`ControlResult` and a :class:`GARecord`."""
