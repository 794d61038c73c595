"""The least-squares polish: trust-region reflective steps on a residual vector in the unit cube.

A fitness ``1 / D`` with ``D = sum_j c_j sqrt(SSE_j)`` (pamid's eq. 20: a weighted sum of
RMSEs) is not a sum of squares, but at a point ``x_k`` its gradient is that of
``1/2 sum_j a_j SSE_j`` with ``a_j = c_j / sqrt(SSE_j(x_k))``. The problem gives, for a
reference genome, the batched residual function of those weights
(``residuals(x_k)(genomes (n, d)) -> (n, M)``); :func:`least_squares_polish` minimises its
sum of squares with :func:`scipy.optimize.least_squares` (``trf``, bounds ``[0, 1]`` on the free
genes), reweights at the result and repeats until the fitness stops improving: the fixed
point is a stationary point of the fitness itself.

The Jacobian is computed by central differences as **one** population call: the ``2 d``
perturbed genomes are lanes of one batch (one-sided at a bound, and from the side that
simulated where the other failed; a column with neither side is zero). Non-finite residuals
of a trial point are left to the method, which shrinks its trust region. The rank of the last
Jacobian is reported, not hidden: a rank-deficient problem (two parameters whose product
alone is determined) still takes well-defined steps.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["least_squares_polish", "JAC_STEP", "REWEIGHTS"]

#: central-difference step of the Jacobian (genome units, the unit cube)
JAC_STEP = 1e-5
#: at most this many rounds of least squares, each with the weights of its start point
REWEIGHTS = 4
#: a singular value of the last Jacobian below this fraction of the largest counts as zero (the
#: differences' own error is about 1e-10 relative)
RANK_RTOL = 1e-7
#: scipy's tolerances (relative: the cost's change, the step, the gradient's scaled norm)
TOL = 1e-8
#: scipy's x_scale (the unit cube is already scaled; "jac" took 1.7x the evaluations on the sample)
X_SCALE = 1.0


def _jacobian(fun: Callable, x: np.ndarray, free: np.ndarray, r0: np.ndarray) -> np.ndarray:
    """``(M, f)``: central differences of ``fun`` at genome ``x`` over the free genes, one call."""
    f = free.size
    lo = np.clip(x[free] - JAC_STEP, 0.0, 1.0)
    hi = np.clip(x[free] + JAC_STEP, 0.0, 1.0)
    batch = np.repeat(x[None, :], 2 * f, axis=0)
    batch[np.arange(f), free] = lo
    batch[f + np.arange(f), free] = hi
    with np.errstate(all="ignore"):
        r = np.asarray(fun(batch), dtype=float)  # (2f, M)
    r_lo, r_hi = r[:f], r[f:]
    ok_lo = np.all(np.isfinite(r_lo), axis=1)
    ok_hi = np.all(np.isfinite(r_hi), axis=1)
    x0 = x[free]
    jac = np.zeros((r0.size, f))
    for k in range(f):
        if ok_lo[k] and ok_hi[k] and hi[k] > lo[k]:
            jac[:, k] = (r_hi[k] - r_lo[k]) / (hi[k] - lo[k])
        elif ok_hi[k] and hi[k] > x0[k]:
            jac[:, k] = (r_hi[k] - r0) / (hi[k] - x0[k])
        elif ok_lo[k] and lo[k] < x0[k]:
            jac[:, k] = (r0 - r_lo[k]) / (x0[k] - lo[k])
    return jac


def least_squares_polish(
    fitness_of: Callable[[np.ndarray], float],
    residuals: Callable[[np.ndarray], Callable[[np.ndarray], np.ndarray]],
    x: np.ndarray,
    free: np.ndarray,
    best: dict[str, Any],
    maxiter: int | None,
    progress: Callable[[int, float], Any] | None,
    count: Callable[[int], int],
) -> tuple[bool, str]:
    """Polish ``best["x"]`` (fitness ``best["fitness"]``) in place; ``(success, message)``.

    Parameters
    ----------
    fitness_of : callable
        ``fitness_of(genome (d,)) -> float``, higher is better (counts one evaluation).
    residuals : callable
        ``residuals(genome (d,))`` -> the batched residual function weighted at that genome:
        ``fun(genomes (n, d)) -> (n, M)`` (non-finite where a candidate fails).
    x : ndarray, shape (d,)
        The start genome, fixed genes set.
    free : ndarray of int
        Indices of the genes varied.
    best : dict
        ``{"x": genome, "fitness": float}``, updated with every better point.
    maxiter : int, optional
        Residual evaluations (Jacobians not counted) of each round (default 100).
    progress : callable, optional
        ``progress(evaluations, best_fitness)`` after each round and Jacobian.
    count : callable
        ``count(k)`` adds ``k`` genomes evaluated to the polish's count and returns the total.
    """
    from scipy.optimize import least_squares

    budget = int(maxiter) if maxiter is not None else 100
    xk, fk = x.copy(), float(best["fitness"])
    messages, success, rank = [], False, free.size
    for _ in range(REWEIGHTS):
        fun = residuals(xk)

        def genome(z: np.ndarray, base: np.ndarray = xk) -> np.ndarray:
            g = base.copy()
            g[free] = np.clip(z, 0.0, 1.0)
            return g

        last: dict[str, Any] = {}  # the last point's residuals: scipy asks for f, then jac, at a point

        def f(z: np.ndarray, fun: Callable = fun, last: dict = last) -> np.ndarray:
            if "z" in last and np.array_equal(last["z"], z):
                return last["r"].copy()
            with np.errstate(all="ignore"):
                r = np.asarray(fun(genome(z)[None, :]), dtype=float)[0]
            count(1)
            last["z"], last["r"] = np.array(z, copy=True), r
            return r.copy()

        def jac(z: np.ndarray, fun: Callable = fun) -> np.ndarray:
            r0 = f(z)
            j = _jacobian(fun, genome(z), free, r0)
            total = count(2 * free.size)
            if progress is not None:
                progress(total, best["fitness"])
            return j

        r_start = f(xk[free])
        if not np.all(np.isfinite(r_start)):
            messages.append("the start point does not simulate")
            break
        res = least_squares(
            f,
            xk[free],
            jac=jac,
            bounds=(0.0, 1.0),
            method="trf",
            max_nfev=budget,
            xtol=TOL,
            ftol=TOL,
            gtol=TOL,
            x_scale=X_SCALE,
        )
        success = bool(res.success)
        jac_end = np.asarray(res.jac, dtype=float)
        if jac_end.ndim == 2 and jac_end.size and np.all(np.isfinite(jac_end)):
            sv = np.linalg.svd(jac_end, compute_uv=False)
            rank = int(np.sum(sv > RANK_RTOL * sv[0])) if sv[0] > 0 else 0
        g_new = genome(res.x)
        f_new = fitness_of(g_new)
        if f_new > best["fitness"]:
            best["fitness"], best["x"] = f_new, g_new
        if progress is not None:
            progress(count(0), best["fitness"])
        messages.append(f"{res.message} ({res.nfev} steps)")
        if not f_new > fk * (1.0 + 1e-12):  # the weights' fixed point: the fitness stopped improving
            break
        xk, fk = g_new, f_new
    note = f"least squares ({len(messages)} round(s)): {messages[-1] if messages else 'no step'}"
    if rank < free.size:
        note += f"; the Jacobian has rank {rank} of {free.size}: some combination of parameters is not determined"
    return success, note
