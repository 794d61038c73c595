"""What an identification problem is made of: its logs (:class:`Experiment`), its fitness
(:class:`FitnessSpec`) and the first samples it estimates (:class:`InitialEstimate`). SI
inside unless stated."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = ["Experiment", "FitnessSpec", "InitialEstimate"]


@dataclass(frozen=True)
class Experiment:
    """One log prepared for the simulator (SI units).

    Attributes
    ----------
    name : str
        Log name used in reports.
    time : ndarray, shape (T,)
        Sample instants (s), uniform.
    dt : float
        Sample time (s).
    inputs : ndarray, shape (T, U)
        Model inputs at each sample, in the model's input order (SI / normalised).
    measured : ndarray, shape (T, Y)
        Measured outputs in the model's output order (SI); columns not measured hold 0.
    used : ndarray of bool, shape (Y,)
        Which outputs are measured and enter the fitness.
    dy0 : mapping
        Derivatives (SI per s) of outputs at the first sample, for the initial state.
    """

    name: str
    time: np.ndarray
    dt: float
    inputs: np.ndarray
    measured: np.ndarray
    used: np.ndarray
    dy0: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class FitnessSpec:
    """How errors turn into a fitness.

    Attributes
    ----------
    signals : tuple of str
        Report name of each model output (e.g. ``("theta1", "p_left", "p_right")``).
    units : tuple of str
        Report unit of each output (e.g. ``("deg", "kPa", "kPa")``).
    scales : ndarray, shape (Y,)
        Factor from SI to the report unit (``180/pi`` for deg, ``1e-3`` for kPa).
    weights : ndarray, shape (Y,)
        Weight of each signal's RMSE in the sum.
    variant : {"rmse", "nrmse", "noise"}
        Plain RMSE in report units (the paper), RMSE / std(measured), or RMSE / the noise
        level estimated from the logs (:func:`~pamid.identification.initial.noise_level`,
        pooled over the logs as a root mean square weighted by their samples).
    """

    signals: tuple[str, ...]
    units: tuple[str, ...]
    scales: np.ndarray
    weights: np.ndarray
    variant: Literal["rmse", "nrmse", "noise"] = "rmse"


@dataclass(frozen=True)
class InitialEstimate:
    """One log's first-sample value of one output, fitted as a nuisance parameter.

    Attributes
    ----------
    log : int
        Index of the experiment.
    output : int
        Index of the model output whose value at the first sample is estimated.
    name : str
        Its parameter name, ``"<log>:<signal>(0)"`` (e.g. ``"short:p_left(0)"``).
    lower, upper : float
        Its search range (report units of the fitness, e.g. kPa), around the measured first sample.
    """

    log: int
    output: int
    name: str
    lower: float
    upper: float
