"""What pamid knows of one model beyond its physics: :class:`ModelDescriptor`, data the model
declares and the layers act on (:mod:`pamid.models.registry` collects them)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pamid.models.base import Model, ParamSpec

__all__ = ["ModelDescriptor", "by_name"]

#: SI unit and accepted report units of each quantity a model output may have
_QUANTITY_UNITS = {
    "angle": ("rad", "deg"),
    "pressure": ("Pa", "kPa", "bar", "MPa", "psi"),
    "length": ("m", "mm"),
    "level": ("m", "mm"),
    "voltage": ("V",),
    "time": ("s", "ms"),
    "dimensionless": ("1",),
}


@dataclass(frozen=True)
class ModelDescriptor:
    """What pamid knows of one model beyond its physics.

    Parameters
    ----------
    name : str
        The name a config gives as ``model:``.
    model_class : type of Model
        The plant.
    constants : type, optional
        A pydantic schema of the config's ``constants:`` section, whose ``model()`` returns
        the :class:`Model` with those constants (in SI). None: the model has no constants
        and is built as ``model_class()``.
    summary : str
        One line for ``--help`` and docs.
    report_units : mapping of str to tuple of str
        Per report signal (an output), the default report unit first, then the other
        accepted ones.
    default_format : mapping, optional
        The log column mapping used when a config gives none (a :class:`~pamid.io.logs.LogFormat`
        as a plain mapping); None: a config must give one.
    reference_label : str
        What the model's default parameter values are called in reports.
    signals : callable, optional
        ``signals(cfg) -> tuple``: the report name of each output, in the model's output
        order (default: the output names).
    log_signals : callable, optional
        ``log_signals(cfg, model, outputs_optional) -> (required, optional)``: the signals read
        from a log (default: the inputs and the outputs, the outputs optional when asked).
    experiment : callable, optional
        ``experiment(cfg, exp, log, model) -> (inputs (T, U), measured (T, Y), used (Y,))`` in
        SI: how a loaded log (``log[name]`` SI arrays, ``log.dt``, ``log.signals``) becomes the
        model's inputs and measured outputs (default: by name).
    check_config : callable, optional
        ``check_config(cfg)``: raises ValueError for settings this model refuses.
    forced : callable, optional
        ``forced(cfg) -> {parameter: value}``: parameter values the config's options fix
        (user units).
    synth : callable, optional
        ``synth(cfg, model, theta_si, rng, dt, substeps)``: the model's own way of making
        synthetic logs when a synth config gives no ``inputs:`` (the arm's closed-loop PID),
        yielding ``(log spec, time, {signal: SI values})``; None: open-loop ``inputs:`` only.
    extensions : mapping of str to type
        The keys this model adds to a config's sections: ``{section: pydantic schema}`` with
        the sections ``identify``, ``identify.experiments`` (also the validation logs),
        ``synth`` and ``synth.logs`` (the arm: ``muscles``, ``configuration``). The config
        reads them as the section's own attributes; a config of another model that sets one is
        refused, naming the models it belongs to.
    closed_loop : callable, optional
        ``closed_loop() -> ClosedLoopAdapter``: what makes the model controllable by
        ``pamid control`` and ``pamid tune-controller`` (:mod:`pamid.control.adapter`): the
        plant integrated in closed loop, how the law's command becomes its inputs, the
        tracked state, the sensors, the controllers, the ``plant:`` schema of a control
        config. A function, so that the control code is imported only when used. None: the
        model cannot be controlled.
    source : str
        Where the model comes from (``"built-in"``, a file path, an entry point).
    default_step_ms : float, optional
        The largest internal RK4 step (ms) of an identify config that gives no
        ``simulator.step_ms`` (default: ``DEFAULT_STEP_MS`` of :mod:`pamid.config`, 5 ms).
    """

    name: str
    model_class: type[Model]
    constants: type[Any] | None = None
    summary: str = ""
    report_units: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    default_format: Mapping[str, Any] | None = None
    reference_label: str = "default"
    signals: Callable | None = None
    log_signals: Callable | None = None
    experiment: Callable | None = None
    check_config: Callable | None = None
    forced: Callable | None = None
    synth: Callable | None = None
    extensions: Mapping[str, type] = field(default_factory=dict)
    closed_loop: Callable | None = None
    source: str = "built-in"
    default_step_ms: float | None = None

    @property
    def params(self) -> ParamSpec:
        """The model's parameters (names, user units, default bounds)."""
        return self.default_model().params

    @property
    def outputs(self) -> tuple[str, ...]:
        return tuple(self.model_class.outputs)

    @property
    def inputs(self) -> tuple[str, ...]:
        return tuple(self.model_class.inputs)

    def default_model(self) -> Model:
        """The model with its default constants."""
        if self.constants is None:
            return self.model_class()
        return self.constants().model()

    def report_names(self, cfg=None) -> tuple[str, ...]:
        """Report names of the outputs in the model's output order."""
        if self.signals is not None and cfg is not None:
            return tuple(self.signals(cfg))
        return self.outputs

    def units(self) -> dict[str, str]:
        """Default report unit of each report signal."""
        return {k: v[0] for k, v in self.report_units.items()}


def by_name(cfg, exp, log, model) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The default :attr:`ModelDescriptor.experiment`: the model's inputs and outputs are the
    log's signals of the same names (SI); outputs the log lacks are not used."""
    inputs = np.column_stack([log[n] for n in model.inputs])
    measured = np.zeros((log.n_samples, model.n_outputs))
    used = np.zeros(model.n_outputs, dtype=bool)
    for j, name in enumerate(model.outputs):
        if name in log.signals:
            measured[:, j] = log[name]
            used[j] = True
    return np.ascontiguousarray(inputs), measured, used
