"""Vectorised, bounded genetic operators on genomes in the unit cube.

All operators are pure functions: they take the random generator explicitly,
never modify their inputs, and return new arrays. Every returned genome lies in
``[0, 1]`` exactly (results are clipped after the arithmetic), and genes whose
``free_mask`` entry is ``False`` are returned unchanged, bit for bit.

The operators are the ones of Deb's real-coded GA (as in NSGA-II):

* :func:`tournament_select` -- tournament selection with replacement; it only
  compares fitness values, so it is invariant to any monotone rescaling of the
  fitness (``1/RMSE``, ``-RMSE`` and ``-log RMSE`` select identically).
* :func:`sbx_crossover` -- simulated binary crossover for bounded variables
  (Deb & Agrawal 1995; Deb & Beyer 2001).
* :func:`polynomial_mutation` -- bounded polynomial mutation (Deb & Goyal 1996;
  the bounded form used by NSGA-II).

Non-finite fitness values (NaN, +inf, -inf) are treated as -inf, the worst.
"""

from __future__ import annotations

import numbers

import numpy as np

from pamid.errors import OptimizerError

__all__ = ["tournament_select", "sbx_crossover", "polynomial_mutation"]

#: Genes of two parents closer than this are not crossed (as in Deb's code):
#: the SBX spread factor is undefined for identical parents.
SBX_MIN_DIFF = 1e-14


def _fmt(value: object) -> str:
    """``repr`` of a value for messages, numpy scalars shown as Python numbers."""
    if isinstance(value, np.generic):
        value = value.item()
    return repr(value)


def _check_generator(rng: object, where: str) -> np.random.Generator:
    if not isinstance(rng, np.random.Generator):
        raise OptimizerError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__} {rng!r}",
            where=where,
            hint="pass numpy.random.default_rng(seed)",
        )
    return rng


def _check_probability(value: object, name: str, where: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not np.isfinite(float(value))
        or not 0.0 <= float(value) <= 1.0
    ):
        raise OptimizerError(f"{name} must be a probability in [0, 1], got {_fmt(value)}", where=where)
    return float(value)


def _check_eta(value: object, where: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, numbers.Real)
        or not np.isfinite(float(value))
        or float(value) < 0.0
    ):
        raise OptimizerError(
            f"distribution index eta must be a finite number >= 0, got {_fmt(value)}",
            where=where,
        )
    return float(value)


def _as_genomes(x: object, name: str, where: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2:
        raise OptimizerError(
            f"{name} must be a 2-D array of genomes (n, d), got shape {arr.shape}",
            where=where,
        )
    return arr


def _free_mask(free_mask: object, d: int, where: str) -> np.ndarray:
    if free_mask is None:
        return np.ones(d, dtype=bool)
    mask = np.asarray(free_mask)
    if mask.shape != (d,) or mask.dtype != bool:
        raise OptimizerError(
            f"free_mask must be a boolean array of shape ({d},), got dtype {mask.dtype} shape {mask.shape}",
            where=where,
        )
    return mask


def tournament_select(fitness: np.ndarray, n: int, size: int, rng: np.random.Generator) -> np.ndarray:
    """Pick ``n`` parents by tournament selection (with replacement).

    Each of the ``n`` tournaments draws ``size`` contestants uniformly at random
    (with replacement) from the population and keeps the one with the highest
    fitness; ties go to the contestant drawn first.

    Parameters
    ----------
    fitness : numpy.ndarray
        Fitness of the population, shape ``(N,)``; larger is better. Non-finite
        values count as ``-inf``.
    n : int
        Number of parents to select (``>= 0``).
    size : int
        Tournament size (``>= 1``). ``size=1`` is uniform random selection.
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    numpy.ndarray
        Indices into the population, shape ``(n,)``, dtype ``intp``.

    Raises
    ------
    OptimizerError
        If ``fitness`` is empty or not 1-D, or ``n``/``size`` are invalid.
    """
    where = "ga.tournament_select"
    rng = _check_generator(rng, where)
    f = np.asarray(fitness, dtype=float)
    if f.ndim != 1 or f.size == 0:
        raise OptimizerError(f"fitness must be a non-empty 1-D array, got shape {f.shape}", where=where)
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 0:
        raise OptimizerError(f"n must be an integer >= 0, got {_fmt(n)}", where=where)
    if isinstance(size, bool) or not isinstance(size, numbers.Integral) or size < 1:
        raise OptimizerError(f"tournament size must be an integer >= 1, got {_fmt(size)}", where=where)
    f = np.where(np.isfinite(f), f, -np.inf)
    contestants = rng.integers(0, f.size, size=(int(n), int(size)))
    winner = np.argmax(f[contestants], axis=1)
    return contestants[np.arange(int(n)), winner].astype(np.intp, copy=False)


def _sbx_betaq(u: np.ndarray, beta: np.ndarray, e1: float) -> np.ndarray:
    """Spread factor of bounded SBX for uniform draws ``u`` and bound factor ``beta``."""
    alpha = 2.0 - beta ** (-e1)
    ua = u * alpha
    inner = np.where(ua <= 1.0, ua, 1.0 / (2.0 - ua))
    return inner ** (1.0 / e1)


def sbx_crossover(
    p1: np.ndarray,
    p2: np.ndarray,
    eta: float,
    pc: float,
    rng: np.random.Generator,
    free_mask: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounded simulated binary crossover (SBX) of mating pairs.

    Pair ``i`` (rows ``p1[i]``, ``p2[i]``) is crossed with probability ``pc``.
    In a crossed pair every free gene is crossed with probability 1/2 (and only
    if the parents differ there by more than ``1e-14``); a crossed gene gets the
    two bounded-SBX children values of Deb's NSGA-II code, which are assigned to
    the two children in random order. The spread distribution is truncated so
    that children never leave ``[0, 1]``; the result is also clipped to guard
    against rounding.

    Parameters
    ----------
    p1, p2 : numpy.ndarray
        First and second parents, shape ``(m, d)``, values in ``[0, 1]``.
    eta : float
        Distribution index ``eta_c >= 0``: large values keep children close to
        their parents, small values spread them out.
    pc : float
        Probability in ``[0, 1]`` that a pair is crossed.
    rng : numpy.random.Generator
        Source of randomness.
    free_mask : numpy.ndarray, optional
        Boolean ``(d,)``; genes where it is ``False`` are never changed. Default:
        all genes free.

    Returns
    -------
    c1, c2 : numpy.ndarray
        Children, shape ``(m, d)``, in ``[0, 1]``; ``c1[i]`` descends from
        ``p1[i]`` and is an exact copy of it where the pair was not crossed.
    crossed_mask : numpy.ndarray
        Boolean ``(m,)``: ``True`` where the pair was crossed *and* at least one
        child differs from its parent (``c1[i] != p1[i]`` or ``c2[i] != p2[i]``).

    Raises
    ------
    OptimizerError
        On mismatched shapes or invalid ``eta``/``pc``.
    """
    where = "ga.sbx_crossover"
    rng = _check_generator(rng, where)
    a = _as_genomes(p1, "p1", where)
    b = _as_genomes(p2, "p2", where)
    if a.shape != b.shape:
        raise OptimizerError(
            f"p1 and p2 must have the same shape, got {a.shape} and {b.shape}",
            where=where,
        )
    eta = _check_eta(eta, where)
    pc = _check_probability(pc, "pc", where)
    m, d = map(int, a.shape)
    free = _free_mask(free_mask, d, where)

    pair_cross = rng.random(m) < pc
    gene_cross = rng.random((m, d)) < 0.5
    u = rng.random((m, d))
    swap = rng.random((m, d)) < 0.5

    sel = pair_cross[:, None] & gene_cross & free[None, :] & (np.abs(a - b) > SBX_MIN_DIFF)
    c1 = a.copy()
    c2 = b.copy()
    if sel.any():
        x1 = a[sel]
        x2 = b[sel]
        uu = u[sel]
        y1 = np.minimum(x1, x2)
        y2 = np.maximum(x1, x2)
        dy = y2 - y1
        e1 = eta + 1.0
        with np.errstate(all="ignore"):
            beta_lo = 1.0 + 2.0 * np.maximum(y1, 0.0) / dy
            beta_hi = 1.0 + 2.0 * np.maximum(1.0 - y2, 0.0) / dy
            lo = 0.5 * ((y1 + y2) - _sbx_betaq(uu, beta_lo, e1) * dy)
            hi = 0.5 * ((y1 + y2) + _sbx_betaq(uu, beta_hi, e1) * dy)
        lo = np.clip(np.nan_to_num(lo, nan=0.0), 0.0, 1.0)
        hi = np.clip(np.nan_to_num(hi, nan=1.0), 0.0, 1.0)
        sw = swap[sel]
        c1[sel] = np.where(sw, hi, lo)
        c2[sel] = np.where(sw, lo, hi)
    crossed = np.any(c1 != a, axis=1) | np.any(c2 != b, axis=1)
    return c1, c2, crossed


def polynomial_mutation(
    x: np.ndarray,
    eta: float,
    pm: float,
    gene_rate: float | None,
    rng: np.random.Generator,
    free_mask: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Bounded polynomial mutation of a batch of genomes.

    Each row is mutated with probability ``pm``. In a mutated row each free gene
    is perturbed with probability ``gene_rate`` (default ``1/d_free``); if that
    picks no gene, one free gene chosen uniformly at random is perturbed, so a
    mutated row always has at least one perturbed gene. The perturbation is
    Deb's bounded polynomial distribution: its support is exactly the interval
    ``[0, 1]`` and its spread shrinks as ``eta`` grows. Results are clipped to
    ``[0, 1]`` to guard against rounding.

    Parameters
    ----------
    x : numpy.ndarray
        Genomes, shape ``(m, d)``, values in ``[0, 1]``.
    eta : float
        Distribution index ``eta_m >= 0``.
    pm : float
        Probability in ``[0, 1]`` that a row is mutated.
    gene_rate : float or None
        Per-gene perturbation probability inside a mutated row, in ``(0, 1]``;
        ``None`` means ``1/d_free``.
    rng : numpy.random.Generator
        Source of randomness.
    free_mask : numpy.ndarray, optional
        Boolean ``(d,)``; genes where it is ``False`` are never changed. Default:
        all genes free. With no free gene nothing is mutated.

    Returns
    -------
    x_new : numpy.ndarray
        Mutated copy of ``x``, shape ``(m, d)``, in ``[0, 1]``.
    mutated_mask : numpy.ndarray
        Boolean ``(m,)``: ``True`` where ``x_new[i]`` differs from ``x[i]``.

    Raises
    ------
    OptimizerError
        On a bad shape or invalid ``eta``/``pm``/``gene_rate``.
    """
    where = "ga.polynomial_mutation"
    rng = _check_generator(rng, where)
    arr = _as_genomes(x, "x", where)
    eta = _check_eta(eta, where)
    pm = _check_probability(pm, "pm", where)
    m, d = map(int, arr.shape)
    free = _free_mask(free_mask, d, where)
    free_idx = np.flatnonzero(free)
    n_free = free_idx.size
    if gene_rate is None:
        rate = 1.0 / n_free if n_free else 1.0
    else:
        rate = _check_probability(gene_rate, "gene_rate", where)
        if rate <= 0.0:
            raise OptimizerError(f"gene_rate must be in (0, 1] or None, got {_fmt(gene_rate)}", where=where)

    row_mut = rng.random(m) < pm
    gene_mut = (rng.random((m, d)) < rate) & free[None, :] & row_mut[:, None]
    u = rng.random((m, d))
    out = arr.copy()
    if n_free == 0:
        return out, np.zeros(m, dtype=bool)
    forced = free_idx[rng.integers(0, n_free, size=m)]
    empty = np.flatnonzero(row_mut & ~gene_mut.any(axis=1))
    gene_mut[empty, forced[empty]] = True

    if gene_mut.any():
        xs = arr[gene_mut]
        uu = u[gene_mut]
        e1 = eta + 1.0
        with np.errstate(all="ignore"):
            val_lo = 2.0 * uu + (1.0 - 2.0 * uu) * np.clip(1.0 - xs, 0.0, 1.0) ** e1
            val_hi = 2.0 * (1.0 - uu) + 2.0 * (uu - 0.5) * np.clip(xs, 0.0, 1.0) ** e1
            dq = np.where(uu < 0.5, val_lo ** (1.0 / e1) - 1.0, 1.0 - val_hi ** (1.0 / e1))
        new = np.clip(np.nan_to_num(xs + dq, nan=0.5), 0.0, 1.0)
        out[gene_mut] = new
    mutated = np.any(out != arr, axis=1)
    return out, mutated
