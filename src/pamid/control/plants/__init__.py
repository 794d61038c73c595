"""The closed loops of the built-in models: what makes each controllable.

A plant module holds one model's closed-loop adapter
(:class:`~pamid.control.adapter.ClosedLoopAdapter`): the plant integrated in closed loop,
how a law's command becomes its inputs, its sensors, controllers and the ``plant:`` schema of
a control config. :func:`adapter_for` finds a model's adapter: a built-in one by the model's
name, else the one a plug-in model's descriptor brings (``ModelDescriptor.closed_loop``).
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
    controlled."""
    if desc.source == "built-in" and desc.name in BUILTIN:
        return BUILTIN[desc.name]
    return desc.closed_loop
