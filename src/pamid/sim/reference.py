"""A high-accuracy reference integrator for checking the fixed-step simulator.

scipy's DOP853 on one candidate, restarted at every sample because the input is held
(zero-order hold) and jumps between samples. Slow (seconds per log); for tests, the
convergence study and benchmarks, never for the search.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from pamid.errors import SimulationError
from pamid.models.base import Model, column_forms

__all__ = ["dop853_replay"]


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

    def f(_t, x, u):
        dx = np.empty((s, 1))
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
