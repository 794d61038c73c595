"""Local polishing of a GA result in the unit cube (like ``differential_evolution(polish=True)``).

A genetic algorithm finds the basin of the optimum quickly but converges slowly
inside it; a local optimiser started from the GA's best genome finishes the job
in a few hundred evaluations. :func:`polish` runs :func:`scipy.optimize.minimize`
over the free genes only, inside the bounds ``[0, 1]``, and never returns a
point worse than the one it started from.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pamid.errors import OptimizerError

__all__ = ["PolishResult", "polish", "POLISH_METHODS"]

#: scipy.optimize.minimize methods that honour box bounds, CMA-ES (the ``cma`` package),
#: which evaluates a whole population per call, and least squares on the problem's residual
#: vector (:mod:`pamid.ga.lsq`).
POLISH_METHODS = (
    "Powell",
    "Nelder-Mead",
    "L-BFGS-B",
    "TNC",
    "SLSQP",
    "trust-constr",
    "COBYLA",
    "CMA-ES",
    "least-squares",
)
#: CMA-ES's step size in unit-cube coordinates and its default iteration limit
CMA_SIGMA0 = 0.1
CMA_MAXITER = 200


@dataclass
class PolishResult:
    """Outcome of :func:`polish`.

    Attributes
    ----------
    x : numpy.ndarray
        Best genome found (``(d,)``, in ``[0, 1]``); never worse than ``x0``.
    fitness : float
        Its fitness (``-inf`` if not finite).
    nfev : int
        Number of calls to ``evaluate`` (each with one genome), including the
        evaluation of ``x0``.
    success : bool
        scipy's success flag (``True`` if there was nothing to optimise).
    message : str
        scipy's message, and whether the start point was improved.
    """

    x: np.ndarray
    fitness: float
    nfev: int
    success: bool
    message: str


def _fmt(value: object) -> str:
    """``repr`` of a value for messages, numpy scalars shown as Python numbers."""
    if isinstance(value, np.generic):
        value = value.item()
    return repr(value)


def polish(  # noqa: C901 - one dispatch over scipy's methods and CMA-ES, each a few lines
    evaluate: Callable[[np.ndarray], Any],
    x0: np.ndarray,
    *,
    fixed: Mapping[int, float] | None = None,
    method: str = "Powell",
    maxiter: int | None = None,
    loss: Callable[[float], float] | None = None,
    progress: Callable[[int, float], Any] | None = None,
    seed: int = 0,
    sigma0: float | Sequence[float] | None = None,
    residuals: Callable[[np.ndarray], Callable[[np.ndarray], np.ndarray]] | None = None,
) -> PolishResult:
    """Locally optimise a genome in the unit cube, varying only the free genes.

    Parameters
    ----------
    evaluate : callable
        The GA's fitness function (maximised): ``evaluate(genomes (n, d)) ->
        (n,)``. It is called with one genome at a time, as a ``(1, d)`` batch.
    x0 : numpy.ndarray
        Start genome, shape ``(d,)``, values in ``[0, 1]`` (usually the GA's best).
    fixed : mapping of int to float, optional
        Gene index -> value in ``[0, 1]``; these genes are set to their value
        and not varied.
    method : str, optional
        A bounded :func:`scipy.optimize.minimize` method, one of
        :data:`POLISH_METHODS` (case-insensitive). Default ``"Powell"``
        (derivative-free, robust to non-smooth simulation error surfaces).
    maxiter : int, optional
        Iteration limit passed to the method (``options={"maxiter": ...}``; for
        TNC, which has no iteration limit, it limits function evaluations).
    loss : callable, optional
        Maps a fitness value to the value minimised; default ``-fitness``. With
        ``fitness = 1/RMSE`` a better-scaled choice is ``lambda f: 1/f``.
        Non-finite fitness and non-finite losses are minimised as ``+inf``.
    progress : callable, optional
        Called as ``progress(evaluations, best_fitness)`` after every evaluation (a
        progress display; its return value is ignored).
    seed : int
        Seed of the ``numpy.random.Generator`` that draws CMA-ES's samples (the scipy
        methods are deterministic).
    sigma0 : float or sequence of float, optional
        CMA-ES only: its initial step size as a fraction of the unit cube (default
        :data:`CMA_SIGMA0`). A sequence runs CMA-ES once per step size, in turn, each run
        from the best point so far and each with up to ``maxiter`` generations: a coarse
        step first, then finer ones, which climb a narrow peak that the coarse run walks
        past.
    residuals : callable, optional
        ``"least-squares"`` only: ``residuals(genome (d,))`` returns the batched residual
        function weighted at that genome, ``fun(genomes (n, d)) -> (n, M)``, whose sum of squares
        has the fitness's gradient there (:mod:`pamid.ga.lsq`).

    Notes
    -----
    ``"CMA-ES"`` runs a local CMA-ES (:class:`cma.CMAEvolutionStrategy`, step size
    ``sigma0``, its default population ``4 + 3 ln d``) from ``x0`` inside the cube,
    evaluating each of its generations in one call of ``evaluate`` (so a vectorised
    simulator fills its lanes); ``maxiter`` counts its generations (default
    :data:`CMA_MAXITER`).

    Returns
    -------
    PolishResult
        The best point evaluated (by fitness), which is ``x0`` itself if nothing
        better was found.

    Raises
    ------
    OptimizerError
        If ``x0``, ``fixed``, ``method``, ``maxiter``, ``loss`` or ``sigma0`` are invalid
        (``sigma0`` with another method than CMA-ES), or ``evaluate`` does not return one
        value.
    """
    from scipy.optimize import minimize

    where = "polish"
    if not callable(evaluate):
        raise OptimizerError(f"evaluate must be callable, got {type(evaluate).__name__}", where=where)
    x = np.array(x0, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise OptimizerError(
            f"x0 must be a non-empty 1-D genome, got shape {np.shape(x0)}",
            where=f"{where}.x0",
        )
    if not np.all(np.isfinite(x)) or np.any(x < 0.0) or np.any(x > 1.0):
        raise OptimizerError(f"x0 must lie in the unit cube [0, 1], got {x.tolist()!r}", where=f"{where}.x0")
    d = x.size
    free = np.ones(d, dtype=bool)
    for key, value in (fixed or {}).items():
        if isinstance(key, bool) or not isinstance(key, numbers.Integral) or not 0 <= key < d:
            raise OptimizerError(
                f"fixed gene index must be an integer in [0, {d - 1}], got {_fmt(key)}",
                where=f"{where}.fixed",
            )
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not 0.0 <= float(value) <= 1.0:
            raise OptimizerError(f"fixed gene {key} has value {_fmt(value)}, outside [0, 1]", where=f"{where}.fixed")
        x[int(key)] = float(value)
        free[int(key)] = False
    names = {m.lower(): m for m in POLISH_METHODS}
    if not isinstance(method, str) or method.lower() not in names:
        raise OptimizerError(
            f"method must be one of {', '.join(POLISH_METHODS)}, got {_fmt(method)}",
            where=f"{where}.method",
            hint="these scipy.optimize.minimize methods honour the [0, 1] bounds",
        )
    method = names[method.lower()]
    if maxiter is not None and (isinstance(maxiter, bool) or not isinstance(maxiter, numbers.Integral) or maxiter < 1):
        raise OptimizerError(
            f"maxiter must be a positive integer or None, got {_fmt(maxiter)}",
            where=f"{where}.maxiter",
        )
    if sigma0 is not None and method != "CMA-ES":
        raise OptimizerError(f"sigma0 is CMA-ES's step size; method {method} has none", where=f"{where}.sigma0")
    sigmas = _sigmas(sigma0, where)
    if loss is None:

        def loss(f: float) -> float:  # noqa: E306 - default loss
            return -f
    elif not callable(loss):
        raise OptimizerError(f"loss must be callable or None, got {type(loss).__name__}", where=f"{where}.loss")

    nfev = 0
    best: dict[str, Any] = {"x": x.copy(), "fitness": -math.inf}

    def fitness_of(genome: np.ndarray) -> float:
        nonlocal nfev
        out = np.asarray(evaluate(genome[None, :].copy()), dtype=float).reshape(-1)
        nfev += 1
        if out.shape != (1,):
            raise OptimizerError(
                f"evaluate must return 1 value for a (1, {d}) batch, got shape {out.shape}",
                where=f"{where}.evaluate",
            )
        value = float(out[0])
        return value if math.isfinite(value) else -math.inf

    f0 = fitness_of(x)
    best["fitness"] = f0
    if progress is not None:
        progress(nfev, f0)
    free_idx = np.flatnonzero(free)
    if free_idx.size == 0:
        return PolishResult(x=x, fitness=f0, nfev=nfev, success=True, message="nothing to polish: every gene is fixed")

    def objective(z: np.ndarray) -> float:
        genome = x.copy()
        genome[free_idx] = np.clip(z, 0.0, 1.0)
        f = fitness_of(genome)
        if f > best["fitness"]:
            best["fitness"] = f
            best["x"] = genome
        if progress is not None:
            progress(nfev, best["fitness"])
        if not math.isfinite(f):
            return math.inf
        value = float(loss(f))
        return value if math.isfinite(value) else math.inf

    if method == "least-squares":
        return _least_squares(fitness_of, residuals, x, free_idx, f0, best, maxiter, progress, lambda: nfev, where)
    if method == "CMA-ES":
        return _cma(evaluate, x, free_idx, f0, best, maxiter, loss, progress, seed, nfev, sigmas)

    # TNC has no iteration limit, only one on function evaluations.
    limit_key = "maxfun" if method == "TNC" else "maxiter"
    options: dict[str, int] = {} if maxiter is None else {limit_key: int(maxiter)}
    with np.errstate(all="ignore"):
        res = minimize(  # type: ignore[call-overload]  # method: a str checked against scipy's names above
            objective,
            x[free_idx],
            method=method,
            bounds=[(0.0, 1.0)] * int(free_idx.size),
            options=options,
        )
    improved = best["fitness"] > f0
    message = str(res.message)
    message += (
        f"; fitness improved from {f0:.6g} to {best['fitness']:.6g}"
        if improved
        else "; no better point than x0 was found"
    )
    return PolishResult(
        x=np.clip(best["x"], 0.0, 1.0),
        fitness=float(best["fitness"]),
        nfev=nfev,
        success=bool(res.success),
        message=message,
    )


def _least_squares(fitness_of, residuals, x, free_idx, f0, best, maxiter, progress, evaluated, where) -> PolishResult:
    """The ``"least-squares"`` polish (:func:`pamid.ga.lsq.least_squares_polish`)."""
    from pamid.ga.lsq import least_squares_polish

    if not callable(residuals):
        raise OptimizerError(
            "the least-squares polish needs the problem's residual vector",
            where=f"{where}.method",
            hint="use it for pamid identify (a tuning cost has no residuals), or another method",
        )
    extra = [0]

    def count(k: int) -> int:
        extra[0] += k
        return evaluated() + extra[0]

    success, message = least_squares_polish(fitness_of, residuals, x, free_idx, best, maxiter, progress, count)
    improved = best["fitness"] > f0
    message += (
        f"; fitness improved from {f0:.6g} to {best['fitness']:.6g}"
        if improved
        else "; no better point than x0 was found"
    )
    return PolishResult(
        x=np.clip(best["x"], 0.0, 1.0), fitness=float(best["fitness"]), nfev=count(0), success=success, message=message
    )


def _sigmas(sigma0: Any, where: str) -> tuple[float, ...]:
    """``sigma0`` as a non-empty tuple of step sizes in (0, 1] (OptimizerError otherwise)."""
    if sigma0 is None:
        return (CMA_SIGMA0,)
    values = [sigma0] if isinstance(sigma0, numbers.Real) else sigma0
    try:
        out = tuple(values)
    except TypeError:
        out = ()
    if not out or any(isinstance(v, bool) or not isinstance(v, numbers.Real) or not 0.0 < float(v) <= 1.0 for v in out):
        raise OptimizerError(
            f"sigma0 must be a step size in (0, 1] or a non-empty list of them, got {_fmt(sigma0)}",
            where=f"{where}.sigma0",
        )
    return tuple(float(v) for v in out)


def _cma(evaluate, x, free_idx, f0, best, maxiter, loss, progress, seed, nfev, sigmas) -> PolishResult:
    """The CMA-ES polish: a local CMA-ES from ``x`` over the free genes, whole generations
    per call of ``evaluate``; one run per step size of ``sigmas``, each from the best so far."""
    rng = np.random.default_rng(seed)
    stops: list[str] = []
    for sigma in sigmas:
        start = x if len(stops) == 0 else best["x"]
        stop, nfev = _cma_run(evaluate, start, free_idx, best, maxiter, loss, progress, rng, nfev, sigma)
        stops.append(stop)
    improved = best["fitness"] > f0
    message = (
        "CMA-ES stopped ("
        + "; ".join(stops)
        + ")"
        + (
            f"; fitness improved from {f0:.6g} to {best['fitness']:.6g}"
            if improved
            else "; no better point than x0 was found"
        )
    )
    return PolishResult(
        x=np.clip(best["x"], 0.0, 1.0), fitness=float(best["fitness"]), nfev=nfev, success=True, message=message
    )


def _cma_run(evaluate, x, free_idx, best, maxiter, loss, progress, rng, nfev, sigma) -> tuple[str, int]:
    """One local CMA-ES run of step size ``sigma`` from ``x``: why it stopped, and ``nfev``."""
    import cma

    opts = {
        "bounds": [0.0, 1.0],
        "verbose": -9,
        "seed": int(rng.integers(1, 2**31 - 1)),
        "randn": lambda *shape: rng.standard_normal(shape),
        "maxiter": int(maxiter or CMA_MAXITER),
        "tolfun": 1e-12,
        "tolx": 1e-9,
        "verb_log": 0,
        "verb_disp": 0,
    }
    es = cma.CMAEvolutionStrategy(x[free_idx].tolist(), sigma, opts)
    with np.errstate(all="ignore"):
        while not es.stop():
            zs = es.ask()
            genomes = np.repeat(x[None, :], len(zs), axis=0)
            genomes[:, free_idx] = np.clip(np.asarray(zs), 0.0, 1.0)
            out = np.asarray(evaluate(genomes.copy()), dtype=float).reshape(-1)
            if out.shape != (len(zs),):
                raise OptimizerError(
                    f"evaluate must return {len(zs)} values, got shape {out.shape}", where="polish.evaluate"
                )
            nfev += len(zs)
            fit = np.where(np.isfinite(out), out, -np.inf)
            ib = int(np.argmax(fit))
            if fit[ib] > best["fitness"]:
                best["fitness"], best["x"] = float(fit[ib]), genomes[ib].copy()
            if progress is not None:
                progress(nfev, best["fitness"])
            losses = [float(loss(f)) if math.isfinite(f) else math.inf for f in fit]
            es.tell(zs, [v if math.isfinite(v) else 1e300 for v in losses])
    return ", ".join(f"{k}" for k in es.stop()) or "done", nfev
