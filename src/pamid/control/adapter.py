"""What a plant needs to be controllable: its closed-loop adapter.

The closed-loop kernel (:mod:`pamid.control.loop`) is written once for any plant model of
the lane-form protocol (:mod:`pamid.models.base`). A plant model becomes controllable when
its model module provides a :class:`ClosedLoopAdapter` and its
:class:`~pamid.models.registry.ModelDescriptor` names it (``closed_loop``, a function of no
arguments that returns the adapter, so that importing a model does not import the control
code). The adapter says:

- which plant state the controller tracks (``tracked_state``) and what it is called in
  reports (``tracked``);
- how the plant's state becomes the sensor vector ``y`` the control law sees (``sense``);
- how the law's scalar command ``u`` becomes the plant's inputs (``actuate``), after the loop
  has clipped it to the scenario's command range;
- any extra metrics it accumulates (``measure``) and the rows it records (``trace``);
- on the Python side: the config sections it reads (``plant_schema``, ``extensions``), the
  controllers it offers (``controllers``), how a config's scenarios become kernel inputs
  (``scenarios``) and how its results are reported (``report``, ``plot_panels``).

The lane kernels are numba functions in lane form (decorate them with
:func:`pamid.models.base.kernel`: inlined into the compiled loop, so the arithmetic is
exactly what the source says) with these signatures; ``x`` ``(S, W)`` is the plant's state
block, ``w`` a lane, ``kk`` the sample, ``c`` the plant's packed constants ``(K,)``, ``sig``
``(T, n)`` the scenario's per-sample signals and ``prm`` ``(m,)`` its parameters (both made
by the adapter's ``scenarios``), ``mem`` ``(n_memory, W)`` the adapter's per-lane memory::

    start(mem, prm, w)                                   # lane w's memory at t = 0
    measure(x, c, w, kk, sig, prm, acc)                  # extra metric rows of acc (2 ...)
    sense(x, c, w, kk, sig, prm, mem, y, ts)             # y[0 .. n_sensors - 1]
    actuate(u, y, x, c, w, kk, sig, prm, mem, scr, uu, ts)   # uu[:, w], the plant's inputs
    trace(u, x, c, w, kk, sig, prm, uu, traces, i)       # traces[kk, 0 .. len(trace_rows) - 1, i]

``scr`` is a work array of ``n_scratch`` numbers. The metric rows are
``metric_names``: the tracked error's sum of squares and maximum first (rows 0 and 1,
accumulated by the loop), then ``extra_metrics`` (the adapter's, all errors: +inf when the
run is unstable), then the effort sum(u^2) and the count of saturated samples (the loop's).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["ClosedLoopAdapter"]


@dataclass(frozen=True, eq=False)
class ClosedLoopAdapter:
    """A plant's closed-loop adapter (see the module docstring).

    Parameters
    ----------
    name : str
        The plant, for messages (``"the two-axis arm"``).
    tracked : str
        Report name of the tracked angle (``"theta1"``); reports give it in deg.
    tracked_state : int
        Row of the plant state that is tracked (SI).
    tracked_unit : str
        Report unit of the tracked state (``"deg"`` for an angle; a unit of
        :mod:`pamid.io.units`): the RMSE, the cost and the trace columns
        (``{tracked}_ref_{unit}``, ``{tracked}_{unit}``) are in it.
    error_unit : str, optional
        Unit of a PID's error: None for the controller config's ``error_unit`` (rad or deg),
        else this unit (the gains are then per this unit).
    n_sensors : int
        Length of the sensor vector ``y``; ``y[0]`` should be the measured tracked angle
        (rad) and ``y[1]`` its rate (rad/s), which the PID and model-free laws use.
    start, measure, sense, actuate, trace : function
        The lane kernels.
    n_memory, n_scratch : int
        Rows of the per-lane memory and length of the work array.
    metric_names : tuple of str
        Names of the tracked error's sum of squares and maximum (rows 0 and 1).
    extra_metrics : tuple of str
        Names of the adapter's metric rows.
    trace_rows : tuple of str
        Names of the rows ``trace`` writes (SI).
    command : str, command_unit : str, command_label : str
        Report name, unit and plot label of the law's command ``u``.
    controllers : mapping
        ``{type: ControllerSpec}``, the controller types a config may name for this plant.
    default_controller : str
        The type used when a config names none.
    plant_schema : type
        Pydantic schema of the control config's ``plant:`` section.
    extensions : mapping of str to type
        The keys this plant adds to a control config: ``{section: pydantic schema}`` with the
        sections ``control``, ``control.simulation`` and ``control.scenarios`` (the arm's
        ``theta2_controller``, ``initial_pressure_kPa``, ``theta2_deg``...); they read as the
        section's own attributes, and a config of another plant that sets one is refused.
    scenarios : callable
        ``scenarios(cfg) -> list[Scenario]``: the prepared runs of a control config.
    report : callable
        ``report(scenario, result, index) -> (entry, columns)``: the adapter's part of a
        scenario's metrics (a dict merged into it) and its trace columns (a dict of arrays, in
        report units) from a :class:`~pamid.control.loop.LoopResult` recorded for one candidate.
    summary_columns : tuple
        ``(header, key, subkey)`` per extra column of the printed and written tables
        (``("theta2 RMSE [deg]", "theta2", "rmse_deg")``; subkey None: the number under key); a
        scenario without the key shows "-".
    plot_panels : callable, optional
        ``plot_panels(frame) -> [(ylabel, [(column, label), ...]), ...]``: extra panels of a
        scenario's plot below the angle, the error and the command.
    stability_hint : str
        Added to the warning about an unstable closed loop.
    envelope_signals : callable, optional
        ``envelope_signals(scenario, frame) -> {name: SI values}``: what a scenario asks of the
        plant, by the model's input and output names, from its trace columns ``frame`` (report
        units): the tracked output by its reference, the other outputs as simulated, the inputs
        as applied. ``pamid control`` and ``tune-controller`` compare them with the training
        envelope of the plant's ``params.yaml`` (None: not compared).
    """

    name: str
    tracked: str
    n_sensors: int
    start: Callable
    measure: Callable
    sense: Callable
    actuate: Callable
    trace: Callable
    trace_rows: tuple[str, ...]
    controllers: Mapping[str, Any]
    default_controller: str
    plant_schema: type
    scenarios: Callable
    report: Callable
    tracked_state: int = 0
    tracked_unit: str = "deg"
    error_unit: str | None = None
    n_memory: int = 1
    n_scratch: int = 1
    metric_names: tuple[str, str] = ("sse", "max")
    extra_metrics: tuple[str, ...] = ()
    command: str = "u_cmd"
    command_unit: str = "-"
    command_label: str = "u_cmd [-]"
    extensions: Mapping[str, type] = field(default_factory=dict)
    summary_columns: tuple[tuple[str, str, str | None], ...] = ()
    plot_panels: Callable | None = None
    stability_hint: str = ""
    envelope_signals: Callable | None = None

    @property
    def metrics(self) -> tuple[str, ...]:
        """Names of every metric row, in the kernel's order."""
        return tuple(self.metric_names) + tuple(self.extra_metrics) + ("effort", "saturated")

    def to_report(self, values):
        """Tracked-state values (SI) in :attr:`tracked_unit`."""
        import numpy as np

        if self.tracked_unit == "deg":
            return np.degrees(values)
        from pamid.io.units import from_si

        return from_si(values, self.tracked_unit)

    def kernels(self) -> tuple[Callable, ...]:
        """The lane kernels, in the order the loop compiles them."""
        return (self.start, self.measure, self.sense, self.actuate, self.trace)
