"""The closed loops of the built-in models: what makes each controllable.

A plant module holds one model's closed-loop adapter
(:class:`~pamid.control.adapter.ClosedLoopAdapter`): the plant integrated in closed loop,
how a law's command becomes its inputs, its sensors, controllers and the ``plant:`` schema of
a control config. :func:`adapter_for` finds a model's adapter: a built-in one by the model's
name, else the one a plug-in model's descriptor brings (``ModelDescriptor.closed_loop``), else
the generic one of :mod:`~pamid.control.plants.generic`.
"""

from __future__ import annotations

from collections.abc import Callable

from pamid.models.registry import ModelDescriptor

__all__ = ["adapter_for", "BUILTIN"]


def _arm():
    from pamid.control.plants.arm import arm_closed_loop

    return arm_closed_loop()


def _joint():
    from pamid.control.plants.elbow import joint_closed_loop

    return joint_closed_loop()


#: the built-in models' adapters, by model name (imported when first used)
BUILTIN: dict[str, Callable] = {"pam-arm": _arm, "pam-joint": _joint}


def adapter_for(desc: ModelDescriptor) -> Callable | None:
    """The function that builds ``desc``'s closed-loop adapter, or None: the model cannot be
    controlled. A model without an adapter of its own gets the generic one
    (:mod:`pamid.control.plants.generic`: a PID drives one input to track one state) when it
    has an actuated input and a sensed output that is a state; that function takes the config's
    ``plant`` section (its attribute ``per_plant`` is True)."""
    if desc.source == "built-in" and desc.name in BUILTIN:
        return BUILTIN[desc.name]
    if desc.closed_loop is not None:
        return desc.closed_loop
    from pamid.control.plants.generic import controllable, generic_closed_loop

    actuated, trackable = controllable(desc.model_class)
    return generic_closed_loop(desc) if actuated and trackable else None
