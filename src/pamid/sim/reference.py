"""A high-accuracy reference integrator for checking the fixed-step simulator.

scipy's DOP853 on one candidate, restarted at every sample because the input is held
(zero-order hold) and jumps between samples. For tests, the convergence study and
benchmarks, never for the search.

The derivative DOP853 calls is the model's lane kernel on one column, compiled by numba
with IEEE arithmetic (no fast-math flags: none of the replay kernel's contractions) once per
model class and process; where it does not compile, the numpy column form
(:func:`pamid.models.base.column_forms`, the same arithmetic, about 300 us a call against
a few us). The integrator, not the model's code, is what the reference stands for.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from pamid.errors import SimulationError
from pamid.models.base import Model, column_forms

__all__ = ["dop853_replay"]

_log = logging.getLogger(__name__)
_RHS: dict = {}


def _compiled_rhs(model_cls):
    """``f(x, u, c, dx, uu)``: the derivative of one column ``x`` ``(S, 1)`` with the
    inputs ``u`` ``(U,)`` (copied to ``uu`` ``(U, 1)`` and prepared), the constants ``c``
    ``(K, 1)``, into ``dx`` ``(S, 1)``; compiled once per model class, or None where numba
    cannot compile it."""
    if model_cls in _RHS:
        return _RHS[model_cls]
    import numba
    from numba import njit

    derivative, prepare = model_cls.derivative, model_cls.prepare
    U = len(model_cls.inputs)

    @njit(error_model="numpy")
    def f(x, u, c, dx, uu):  # pragma: no cover - compiled
        for j in range(U):
            uu[j, 0] = u[j]
        prepare(uu, c, 0)
        derivative(x, uu, c, dx, 0)

    s = len(model_cls.states)
    probe = (np.zeros((s, 1)), np.zeros(U), np.zeros((1, 1)), np.zeros((s, 1)), np.zeros((U, 1)))
    compiled: Any = f
    try:
        f.compile(tuple(numba.typeof(a) for a in probe))
    except Exception as exc:  # noqa: BLE001 - any failure: the numpy column form instead
        _log.debug("the DOP853 reference of %s uses the numpy derivative: %s", model_cls.__name__, exc)
        compiled = None
    _RHS[model_cls] = compiled
    return compiled


def dop853_replay(
    model: Model,
    c: np.ndarray,
    x0: np.ndarray,
    inputs: np.ndarray,
    dt: float,
    rtol: float = 1e-10,
    atol: np.ndarray | float = 1e-12,
) -> np.ndarray:
    """Outputs ``(T, Y)`` (SI) of one candidate replaying ``inputs`` ``(T, U)`` from ``x0``.

    Parameters
    ----------
    model : Model
        The plant.
    c : ndarray, shape (K, 1)
        Packed constants of one candidate.
    x0 : ndarray, shape (S, 1)
        Initial state (SI).
    inputs : ndarray, shape (T, U)
        Inputs, each held over one sample interval.
    dt : float
        Sample time (s).
    rtol, atol : float or ndarray
        DOP853 tolerances (``atol`` per state, SI units).
    """
    rhs, output, _ = column_forms(type(model))
    s, y = model.n_states, model.n_outputs
    fast = _compiled_rhs(type(model))
    cc = np.ascontiguousarray(np.asarray(c, dtype=float).reshape(-1, 1))
    uu = np.empty((model.n_inputs, 1))

    def f(_t, x, u):
        dx = np.empty((s, 1))
        if fast is not None:
            fast(np.ascontiguousarray(x, dtype=float).reshape(s, 1), u, cc, dx, uu)
        else:
            rhs(x.reshape(s, 1), u, c, dx)
        return dx[:, 0]

    x = np.asarray(x0, dtype=float)[:, 0].copy()
    out = np.empty((inputs.shape[0], y))
    yk = np.empty((y, 1))
    output(x.reshape(s, 1), c, yk, inputs[0])
    out[0] = yk[:, 0]
    for k in range(inputs.shape[0] - 1):
        sol = solve_ivp(f, (0.0, dt), x, method="DOP853", rtol=rtol, atol=atol, args=(inputs[k],))
        if not sol.success:
            raise SimulationError(f"DOP853 failed at sample {k}: {sol.message}")
        x = sol.y[:, -1]
        output(x.reshape(s, 1), c, yk, inputs[k + 1])
        out[k + 1] = yk[:, 0]
    return out
