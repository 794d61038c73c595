"""Synthetic logs: a model simulated with known parameters, excited and sensed like a rig.

:func:`closed_loop_synth` finds a model's own way of making logs when a synth config gives
no ``inputs:`` (the arm's closed-loop PID, :mod:`pamid.synthesis.arm`): a built-in one by the
model's name, else the one a plug-in model's descriptor brings (``ModelDescriptor.synth``).
"""

from __future__ import annotations

from collections.abc import Callable

from pamid.models.registry import ModelDescriptor

__all__ = ["closed_loop_synth", "BUILTIN"]


def _arm(cfg, model, theta_si, rng, dt, substeps):
    from pamid.synthesis.arm import arm_logs

    return arm_logs(cfg, model, theta_si, rng, dt, substeps)


#: the built-in models' closed-loop log makers, by model name
BUILTIN: dict[str, Callable] = {"pam-arm": _arm}


def closed_loop_synth(desc: ModelDescriptor) -> Callable | None:
    """``synth(cfg, model, theta_si, rng, dt, substeps)`` of ``desc`` (see
    :attr:`~pamid.models.registry.ModelDescriptor.synth`), or None: open-loop ``inputs:`` only."""
    if desc.source == "built-in" and desc.name in BUILTIN:
        return BUILTIN[desc.name]
    return desc.synth
