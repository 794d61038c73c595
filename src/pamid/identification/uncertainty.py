"""How well a fit determines its parameters: covariance, undetermined directions, profiles.

At an optimum (the GA's result, user units) the residuals of every log, simulated minus
measured in the fitness's report units, are differentiated in the scaled parameter space
(the GA's unit cube: each free parameter's search range mapped onto [0, 1]): the exact
invariances are found by replaying the residuals (:func:`_invariances`: a parameter that
does not enter, a pair of which only the product or ratio enters) and taken out; central
differences give a first Jacobian, which secants over one standard deviation along its
principal directions replace (:func:`_secant_jacobian`). Each stencil is one population,
replayed in one call per log.

Noise model: the residuals of signal ``s`` are independent with a variance ``sigma_s^2``
estimated from the residuals at the optimum (their mean square, with the degrees of freedom
of the free parameters taken out). The eq. 20 fitness ``1 / sum_s k_s sqrt(SSE_s)`` is, at its
optimum, a weighted least-squares estimator with weights ``lambda_s = k_s / (2 sqrt(SSE_s))``,
so its covariance is the sandwich ``A^-1 B A^-1`` with ``A = sum_s lambda_s J_s^T J_s`` and
``B = sum_s lambda_s^2 sigma_s^2 J_s^T J_s`` (the usual ``(J^T W J)^-1`` when the weights are
``1 / sigma_s^2``).

The directions the data do not determine are the invariances, the flat directions of ``A``
and the covariance's principal axes with a standard deviation above :data:`UNDETERMINED_STD`
(unit-cube units). The profile likelihood of a
parameter is ``sum_s SSE_s / sigma_s^2`` minimised over the other free parameters at each
grid value (a few Levenberg-Marquardt steps, all grid points of all parameters as one
population); its 95 % interval is where it stays within ``chi2_1(0.95) = 3.84`` of the minimum.

Everything is returned in the parameters' user (config) units.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from pamid.identification.problem import IdentificationProblem

__all__ = ["Assessment", "assess", "refine", "CHI2_95", "Z95"]

#: the 95 % quantile of chi-square with one degree of freedom (profile threshold)
CHI2_95 = 3.841458820694124
#: rounds in which a profile that stays below the threshold is followed outwards (twice as far each)
EXTEND_ROUNDS = 4
#: the 97.5 % quantile of the standard normal (95 % two-sided Wald interval)
Z95 = 1.959963984540054
#: largest std (unit-cube units) of a direction still called determined: its 95 % interval
#: spans at most the whole search range
UNDETERMINED_STD = 0.5
#: a determined parameter whose 95 % half-width exceeds this fraction of its value is "weakly determined"
WEAK_RELATIVE = 0.25
#: a parameter within this fraction of its search range from a bound is flagged ``at_bound``
AT_BOUND = 1e-3
#: flat directions: singular values below this fraction of the largest carry no information
_FLAT = 1e-14
#: most residual values (samples x outputs x candidates) held at once
_MAX_CELLS = 2.5e7
#: relative change of the parameters in the invariance probe (a single one: fraction of its range)
_PROBE = 1e-3
#: residuals that move by less than this fraction of their signal's magnitude are unchanged
_SAME = 1e-9
#: rounds of directional secants, and their longest step (unit-cube units)
_SECANT_ROUNDS = 2
_SECANT_MAX = 0.25


@dataclass
class Assessment:
    """The uncertainty of one parameter set (user units unless stated).

    Attributes
    ----------
    names : tuple of str
        The free parameters, in the model's order.
    values, std : ndarray, shape (p,)
        Estimate and its standard deviation (``inf`` along an undetermined direction).
    ci95 : ndarray, shape (p, 2)
        ``value -+ 1.96 std``, clipped to the search range.
    profile_ci95 : ndarray, shape (p, 2)
        The profile-likelihood 95 % interval (NaN where no profile was run or it stays flat
        over the whole range; a side that does not cross the threshold ends at the bound).
    determined, weak, at_bound : ndarray of bool, shape (p,)
        Determined (finite std, 95 % interval narrower than the search range, not part of an
        undetermined direction); determined but with a 95 % half-width above 25 % of the value;
        within 0.1 % of the search range from a bound.
    correlation : ndarray, shape (p, p)
        Correlation matrix of the estimate (from a lightly regularised covariance, so that a
        flat pair shows as -+1).
    undetermined : list of dict
        ``{"parameters": [...], "description": "..."}`` per undetermined direction.
    sigma : dict
        Noise level of each fitted signal (report units).
    profiles : dict
        ``{name: {"values": [...], "delta": [...]}}``: grid (user units) and the profile's rise
        above the minimum (chi-square units).
    elapsed_s : float
        Wall-clock time of the assessment (s).
    evaluations : int
        Candidates replayed.
    lower, upper : ndarray, shape (p,)
        Search range of the free parameters.
    units : tuple of str
        User unit of each free parameter.
    search_s : float or None
        The search's time (s), when the assessment ran after identify.
    irregular : dict
        ``{name: reason}`` of the parameters in which the model is not smooth
        (:attr:`~pamid.models.base.Model.irregular`): never reported determined, their
        intervals are approximate.
    """

    names: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    ci95: np.ndarray
    profile_ci95: np.ndarray
    determined: np.ndarray
    weak: np.ndarray
    at_bound: np.ndarray
    correlation: np.ndarray
    undetermined: list[dict]
    sigma: dict
    profiles: dict = field(default_factory=dict)
    elapsed_s: float = 0.0
    evaluations: int = 0
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    units: tuple[str, ...] = ()
    search_s: float | None = None
    #: the profile's 95 % threshold (chi-square, 1 degree of freedom)
    threshold: ClassVar[float] = CHI2_95
    irregular: dict = field(default_factory=dict)

    def status(self, i: int) -> str:
        """How parameter ``i`` is determined, as the reports write it: ``yes``, ``weakly``,
        ``no`` or ``irregular`` (a parameter in which the model is not smooth)."""
        if self.names[i] in self.irregular:
            return "irregular"
        return ("weakly" if self.weak[i] else "yes") if self.determined[i] else "no"

    def document(self) -> dict:
        """The ``uncertainty.json`` content (user units; JSON ``null`` for non-finite values)."""

        def num(v):
            v = float(v)
            return v if math.isfinite(v) else None

        params = {}
        for i, n in enumerate(self.names):
            pci = self.profile_ci95[i]
            params[n] = {
                "value": num(self.values[i]),
                "std": num(self.std[i]),
                "ci95": [num(self.ci95[i, 0]), num(self.ci95[i, 1])],
                "profile_ci95": [num(pci[0]), num(pci[1])] if np.all(np.isfinite(pci)) else None,
                "determined": bool(self.determined[i]),
                "regular": n not in self.irregular,
                "at_bound": bool(self.at_bound[i]),
            }
        return {
            "parameters": params,
            "correlation": {"names": list(self.names), "matrix": [[num(x) for x in row] for row in self.correlation]},
            "undetermined": [dict(u) for u in self.undetermined],
        }

    def notes(self) -> list[str]:
        """One sentence per finding: undetermined directions, weakly determined parameters, bounds."""
        out = [u["description"] for u in self.undetermined]
        out += [f"{n}: {why}" for n, why in self.irregular.items() if n in self.names]
        for i, n in enumerate(self.names):
            if self.weak[i]:
                rel = Z95 * self.std[i] / abs(self.values[i])
                out.append(f"{n} is weakly determined (95 % interval +-{100 * rel:.0f} % of its value)")
            if self.at_bound[i]:
                out.append(f"{n} is at a bound of its search range ({self.values[i]:.6g})")
        return out


# ---------------------------------------------------------------- residuals and Jacobians


class _Residuals:
    """Weighted residual vectors of a population: the pooled residuals of each fitted signal."""

    def __init__(self, problem: IdentificationProblem):
        self.problem = problem
        self.free = np.array(
            [i for i, n in enumerate(problem.names) if n not in problem.fixed and problem.upper[i] > problem.lower[i]],
            dtype=int,
        )
        self.signals = [j for j in range(problem.model.n_outputs) if problem._used[j]]
        self.n = {j: int(problem._n_total[j]) for j in self.signals}
        self.cells = sum(e.measured.shape[0] * e.measured.shape[1] for e in problem.experiments)
        self.evaluations = 0

    def __call__(self, genomes: np.ndarray) -> tuple[dict[int, np.ndarray], np.ndarray]:
        """Per fitted signal ``j``: residuals ``(n_j, N)`` (report units); and ``ok`` ``(N,)``."""
        p = self.problem
        chunk = max(1, int(_MAX_CELLS // max(self.cells, 1)))
        parts: dict[int, list] = {j: [] for j in self.signals}
        oks = []
        for a in range(0, genomes.shape[0], chunk):
            res, status = p.residuals(p.decode(genomes[a : a + chunk]))
            self.evaluations += min(chunk, genomes.shape[0] - a)
            for j in self.signals:
                parts[j].append(
                    np.concatenate([r[:, j, :] for e, r in zip(p.experiments, res, strict=True) if e.used[j]], axis=0)
                )
            ok = status == 0
            for r in res:
                ok &= np.all(np.isfinite(r), axis=(0, 1))
            oks.append(ok)
        return {j: np.concatenate(v, axis=1) for j, v in parts.items()}, np.concatenate(oks)


def _steps(x: np.ndarray, cols: np.ndarray, h: float) -> np.ndarray:
    """Forward steps ``(m, len(cols))`` in unit-cube units, backward where the forward one leaves the box."""
    return np.where(x[:, cols] + h <= 1.0, h, -h)


def _normal_equations(fun: _Residuals, x: np.ndarray, weights: dict[int, float], h: float = 1e-4):
    """Cost ``sum_j w_j |r_j|^2``, gradient / 2 ``J^T W r`` and Gauss-Newton matrix ``J^T W J``
    over the free columns, by forward differences, for points ``x`` ``(m, d)`` (unit cube)."""
    cols = fun.free
    m, q = x.shape[0], cols.size
    step = _steps(x, cols, h)
    pop = np.repeat(x[None], q + 1, axis=0)  # (q + 1, m, d)
    for k, c in enumerate(cols):
        pop[k + 1, :, c] += step[:, k]
    res, ok_each = fun(pop.reshape(-1, x.shape[1]))
    ok = ok_each.reshape(q + 1, m).all(axis=0)
    cost = np.zeros(m)
    g = np.zeros((m, q))
    H = np.zeros((m, q, q))
    for j, r in res.items():
        r = r.reshape(r.shape[0], q + 1, m)
        r0 = np.nan_to_num(r[:, 0, :])
        J = np.nan_to_num((r[:, 1:, :] - r0[:, None, :]) / step.T[None])  # (n, q, m)
        w = weights[j]
        cost += w * np.einsum("nm,nm->m", r0, r0)
        g += w * np.einsum("nqm,nm->mq", J, r0)
        H += w * np.einsum("nqm,npm->mqp", J, J)
    cost[~ok] = np.inf
    return cost, g, H, ok


def _central_jacobian(fun: _Residuals, x: np.ndarray, h: float = 1e-4):
    """Residuals and their central-difference Jacobian at one point ``x`` ``(d,)``:
    ``{j: (r (n_j,), J (n_j, q))}``; one-sided at a bound."""
    cols = fun.free
    q = cols.size
    up = np.minimum(x[cols] + h, 1.0)
    dn = np.maximum(x[cols] - h, 0.0)
    pop = np.repeat(x[None], 2 * q + 1, axis=0)
    for k, c in enumerate(cols):
        pop[1 + k, c] = up[k]
        pop[1 + q + k, c] = dn[k]
    res, ok = fun(pop)
    out = {}
    for j, r in res.items():
        J = (r[:, 1 : q + 1] - r[:, q + 1 :]) / (up - dn)[None]
        out[j] = (r[:, 0], np.nan_to_num(J))
    return out, bool(ok[0])


def _lm(
    fun: _Residuals,
    x: np.ndarray,
    weights: dict[int, float],
    hold: np.ndarray,
    iterations: int,
    mu: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A few batched Levenberg-Marquardt steps of ``m`` points ``(m, d)`` (unit cube) in the free
    columns not held (``hold`` ``(m, q)`` bool); the box is kept by projection. Returns
    ``(x, cost, mu)`` (``mu`` the damping to continue with)."""
    x = x.copy()
    cost, g, H, ok = _normal_equations(fun, x, weights)
    m, q = g.shape
    mu = np.full(m, 1e-3) if mu is None else mu.copy()
    eye = np.eye(q)
    cols = fun.free
    for _ in range(iterations):
        keep = ~hold
        Hm = H * keep[:, :, None] * keep[:, None, :]
        diag = np.einsum("mqq->mq", Hm)
        A = Hm + (mu[:, None] * np.maximum(diag, 1e-12 * diag.max(axis=1, keepdims=True) + 1e-300))[:, :, None] * eye
        A = A + hold[:, :, None] * eye  # held columns: a zero step
        delta = -np.linalg.solve(A, (g * keep)[:, :, None])[:, :, 0]
        xt = x.copy()
        xt[:, cols] = np.clip(x[:, cols] + delta, 0.0, 1.0)
        ct, gt, Ht, okt = _normal_equations(fun, xt, weights)
        better = okt & (ct < cost)
        x[better], cost[better], g[better], H[better] = xt[better], ct[better], gt[better], Ht[better]
        mu = np.where(better, mu / 10.0, mu * 10.0)
    return x, cost, mu


def refine(
    problem: IdentificationProblem, values: np.ndarray, iterations: int = 10, weights: str = "fitness", h: float = 1e-4
) -> np.ndarray:
    """Gauss-Newton steps from ``values`` (user units) on the free parameters, on the Jacobian of
    :func:`assess` (central differences, exact invariances taken out, secants over the
    uncertainty's scale); each step is the best of four dampings times four fractions of the
    step (1, 0.3, 0.1, 0.03: a narrow curved valley leaves the quadratic model within one step),
    replayed as one population; a step is taken only when it improves the objective, and the
    iteration stops when none does.

    ``weights="fitness"`` re-weights each signal at every step as the eq. 20 fitness does at its
    optimum, and a step must improve the fitness (so a fixed point is a stationary point of the
    fitness); ``"likelihood"`` weights by ``1 / sigma_s^2`` of the residuals and a step must
    lower ``sum_s SSE_s / sigma_s^2``. Returns the refined values (user units).
    """
    fun = _Residuals(problem)
    cols = fun.free
    q = cols.size
    x = problem.encode(np.asarray(values, dtype=float).reshape(-1))[0]
    if q == 0:
        return problem.decode(x[None])[0]
    names = [problem.names[i] for i in cols]
    _, Q = _null_basis([d["tangent"] for d in _invariances(fun, problem, x, names)], q)
    damping = np.array([1e-6, 1e-3, 1.0, 1e2])
    fractions = np.array([1.0, 0.3, 0.1, 0.03])
    for _ in range(iterations):
        jac, ok, sigma2 = _jacobian_at(fun, x, Q, h)
        if not ok:
            break
        r = {j: rj for j, (rj, _) in jac.items()}
        w = _weights(problem, fun, r, weights)
        g = sum(w[j] * J.T @ r[j] for j, (_, J) in jac.items())
        H = sum(w[j] * J.T @ J for j, (_, J) in jac.items())
        Hc, gc = Q.T @ H @ Q, Q.T @ g
        dg = np.maximum(np.diag(Hc), 1e-12 * max(float(np.max(np.diag(Hc))), 1e-300))
        trials = np.repeat(x[None], damping.size * fractions.size, axis=0)
        for k, mu in enumerate(damping):
            step = -Q @ np.linalg.solve(Hc + mu * np.diag(dg), gc)
            for m, frac in enumerate(fractions):
                trials[k * fractions.size + m, cols] = np.clip(x[cols] + frac * step, 0.0, 1.0)
        res, okt = fun(np.vstack([x[None], trials]))
        loss = _objective(problem, fun, res, weights, sigma2)
        loss[~okt] = np.inf
        best = int(np.argmin(loss[1:])) + 1
        if not loss[best] < loss[0]:
            break
        x = trials[best - 1]
    return problem.decode(x[None])[0]


def _objective(
    problem: IdentificationProblem, fun: _Residuals, res: dict[int, np.ndarray], kind: str, sigma2: dict[int, float]
) -> np.ndarray:
    """Per candidate (columns of ``res``): the eq. 20 fitness's denominator ``sum_s k_s sqrt(SSE_s)``
    (``kind="fitness"``, lower is better) or ``sum_s SSE_s / sigma_s^2``."""
    out = 0.0
    for j, r in res.items():
        sse = np.sum(np.nan_to_num(r, nan=np.inf) ** 2, axis=0)
        if kind == "likelihood":
            out = out + sse / sigma2[j]
        else:
            k = problem.fitness_spec.weights[j] / math.sqrt(fun.n[j])
            if problem.fitness_spec.variant != "rmse":
                k /= problem._norm[j]
            out = out + k * np.sqrt(sse)
    return np.asarray(out, dtype=float)


def _weights(problem: IdentificationProblem, fun: _Residuals, r: dict[int, np.ndarray], kind: str) -> dict[int, float]:
    """Weight of each signal's sum of squares: the fitness's local weights or ``1 / sigma^2``."""
    out = {}
    for j, rj in r.items():
        sse = float(np.dot(rj, rj))
        if kind == "likelihood":
            out[j] = 1.0 / max(sse / rj.size, 1e-300)
        else:
            k = problem.fitness_spec.weights[j] / math.sqrt(fun.n[j])
            if problem.fitness_spec.variant != "rmse":
                k /= problem._norm[j]
            out[j] = k / (2.0 * math.sqrt(max(sse, 1e-300)))
    return out


# ---------------------------------------------------------------- the assessment


def _signal_scales(problem: IdentificationProblem, fun: _Residuals) -> dict[int, float]:
    """Magnitude of each fitted signal (report units): the largest measured value, at least 1e-300."""
    out = {}
    for j in fun.signals:
        m = [np.nanmax(np.abs(e.measured[:, j])) for e in problem.experiments if e.used[j]]
        out[j] = max(float(max(m, default=0.0)) * float(problem.fitness_spec.scales[j]), 1e-300)
    return out


def _invariances(fun: _Residuals, problem: IdentificationProblem, x0: np.ndarray, names: list[str]) -> list[dict]:
    """The exact structural invariances of the residuals at ``x0`` (unit cube), found by replaying
    them, not from the Jacobian: a free parameter that does not enter the residuals at all, and
    a pair of which only the product or only the ratio enters (``Cf`` and ``Gain`` of the arm
    while the valve does not saturate). Each parameter is changed by 0.1 % of its value (a
    single one by 0.1 % of its search range), each pair by the factor 1.001 on one and 1.001
    or 1 / 1.001 on the other; the residuals are unchanged when no signal moves by more than
    1e-9 of its magnitude (float rounding). Returns ``{"tangent": (q,) unit-cube direction,
    "parameters": [...], "description": ...}`` per invariance."""
    cols = fun.free
    q = cols.size
    lo, hi = problem.lower[cols], problem.upper[cols]
    width = hi - lo
    full = problem.decode(x0[None])[0]
    theta = full[cols]
    pop: list[np.ndarray] = [x0.copy()]
    what: list[tuple[np.ndarray, list[str], str] | None] = [None]
    for i in range(q):
        x = x0.copy()
        x[cols[i]] += _PROBE if x0[cols[i]] + _PROBE <= 1.0 else -_PROBE
        pop.append(x)
        t = np.zeros(q)
        t[i] = 1.0
        what.append((t, [names[i]], f"{names[i]} is not determined by these logs (it does not change the residuals)"))
    f = 1.0 + _PROBE
    for i in range(q):
        for k in range(i + 1, q):
            if theta[i] == 0 or theta[k] == 0:
                continue
            for sign, word in ((-1, "x"), (1, "/")):
                for fi in (f, 1.0 / f):
                    th = theta.copy()
                    th[i] *= fi
                    th[k] *= fi**sign
                    if np.all((th >= lo) & (th <= hi)):
                        break
                else:
                    continue
                v = full.copy()
                v[cols] = th
                pop.append(problem.encode(v)[0])
                t = np.zeros(q)
                t[i], t[k] = theta[i] / width[i], sign * theta[k] / width[k]
                what.append(
                    (
                        t / np.linalg.norm(t),
                        [names[i], names[k]],
                        f"only {names[i]} {word} {names[k]} is determined, not {names[i]} and {names[k]} apart",
                    )
                )
    res, ok = fun(np.array(pop))
    scale = _signal_scales(problem, fun)
    same = ok.copy()
    for j, r in res.items():
        same &= np.max(np.abs(np.nan_to_num(r - r[:, :1], nan=np.inf)), axis=0) <= _SAME * scale[j]
    if not same[0]:
        return []  # the optimum itself is invalid: nothing to compare with
    out, single = [], set()
    for s, w in zip(same[1:], what[1:], strict=True):
        if not s or w is None:
            continue
        t, involved, text = w
        if len(involved) == 1:
            single.add(involved[0])
        elif single & set(involved):
            continue  # implied by a parameter that does not enter at all
        out.append({"tangent": t, "parameters": involved, "description": text})
    return out


def _null_basis(tangents: list[np.ndarray], q: int) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases ``(N (q, m), Q (q, q - m))`` of the span of the invariances' tangents and
    of its orthogonal complement."""
    if not tangents:
        return np.zeros((q, 0)), np.eye(q)
    u, s, _ = np.linalg.svd(np.array(tangents).T, full_matrices=True)
    m = int(np.sum(s > 1e-10 * s.max()))
    return u[:, :m], u[:, m:]


def _span(x: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """How far ``x + t v`` (unit cube) may go forward and back, ``(t_plus, t_minus)``, inside the box."""
    with np.errstate(divide="ignore", invalid="ignore"):
        tp = np.where(v > 0, (1.0 - x) / v, np.where(v < 0, -x / v, np.inf))
        tm = np.where(v > 0, x / v, np.where(v < 0, (x - 1.0) / v, np.inf))
    return float(max(tp.min(), 0.0)), float(max(tm.min(), 0.0))


def _secant_jacobian(
    fun: _Residuals, x0: np.ndarray, jac: dict[int, np.ndarray], sigma2: dict[int, float], Q: np.ndarray, h: float
) -> dict[int, np.ndarray]:
    """The Jacobian over the scale of the uncertainty: along each principal direction ``v_k`` of
    the information matrix ``sum_s J_s^T J_s / sigma_s^2`` (restricted to the complement ``Q`` of
    the invariances), the residuals' secant over ``+-s_k v_k``, ``s_k`` the direction's standard
    deviation clipped to ``[h, 0.25]`` and to the box (one-sided at a bound; 1/8 and 1/64 of it
    where the longer step leaves the valid region). ``J = sum_k d_k v_k^T``; two rounds, each
    from the previous one's directions.

    The residuals of a fixed-step simulation with a switch in its right-hand side (the arm's
    choked / subsonic flow) jump by small amounts wherever a parameter change moves a switch
    across a Runge-Kutta stage; a central difference over 1e-4 of the range measures those
    jumps, not the trend, in the directions the data hardly determine (and makes them look
    determined). Over one standard deviation the jumps average out."""
    cols = fun.free
    J = {j: Jj @ (Q @ Q.T) for j, Jj in jac.items()}
    if Q.shape[1] == 0:
        return J
    levels = (1.0, 1.0 / 8.0, 1.0 / 64.0)
    for _ in range(_SECANT_ROUNDS):
        Hc = sum(Q.T @ (Jj.T @ Jj) @ Q / sigma2[j] for j, Jj in J.items())
        lam, Vc = np.linalg.eigh(Hc)
        V = Q @ Vc
        pop, plan = [], []  # type: list[np.ndarray], list[tuple[int, int, float, float]]
        for k in range(V.shape[1]):
            v = V[:, k]
            std = 1.0 / math.sqrt(lam[k]) if lam[k] > 0 else math.inf
            s = min(max(std, h), _SECANT_MAX)
            tp, tm = _span(x0[cols], v)
            for lev in levels:
                sl = s * lev
                sp, sm = (sl, sl) if min(tp, tm) >= sl else (min(sl, tp), min(sl, tm))
                if sp + sm < h or sl < h / 2:
                    continue
                a = len(pop)
                xp = x0.copy()
                xp[cols] += sp * v
                xm = x0.copy()
                xm[cols] -= sm * v
                pop += [xp, xm]
                plan.append((k, a, sp, sm))
        if not pop:
            break
        res, ok = fun(np.array(pop))
        D = {j: Jj @ V for j, Jj in J.items()}  # fall back to the previous directional derivative
        done = set()
        for k, a, sp, sm in plan:  # largest valid step first
            if k in done or not (ok[a] and ok[a + 1]):
                continue
            done.add(k)
            for j, r in res.items():
                D[j][:, k] = (r[:, a] - r[:, a + 1]) / (sp + sm)  # x0 itself on a side of zero length
        J = {j: D[j] @ V.T for j in D}
    return J


def _jacobian_at(fun: _Residuals, x0: np.ndarray, Q: np.ndarray, h: float):
    """Residuals and the Jacobian of :func:`assess` at ``x0`` (unit cube): ``({j: (r, J)}, ok,
    sigma2)``, ``sigma2`` each signal's noise variance (its residuals' mean square with the degrees
    of freedom of the free parameters taken out)."""
    jac, ok = _central_jacobian(fun, x0, h)
    n_tot = sum(fun.n.values())
    dof = max(n_tot - fun.free.size, 1)
    sigma2 = {j: max(float(np.dot(r, r)) / r.size * n_tot / dof, 1e-300) for j, (r, _) in jac.items()}
    Js = _secant_jacobian(fun, x0, {j: J for j, (_, J) in jac.items()}, sigma2, Q, h)
    return {j: (r, Js[j]) for j, (r, _) in jac.items()}, ok, sigma2


def _score_covariance(problem, jac, lam, inflate):
    """The covariance ``B`` of the fitness's score ``sum_s lambda_s J_s^T r_s``, robust to residuals
    that are correlated in time and across signals: per log, the scores are summed over blocks
    as long as the residuals' correlation length (non-overlapping batch means; blocks of one
    sample for white residuals). Returns ``(B, block lengths)``."""
    q = next(iter(jac.values()))[1].shape[1]
    B = np.zeros((q, q))
    blocks = []
    offset = {j: 0 for j in jac}
    for e in problem.experiments:
        T = e.measured.shape[0]
        score = np.zeros((T, q))
        length = 1
        for j, (r, J) in jac.items():
            if not e.used[j]:
                continue
            a = offset[j]
            rj, Jj = r[a : a + T], J[a : a + T]
            offset[j] += T
            score += lam[j] * Jj * rj[:, None]
            length = max(length, correlation_length(rj))
        nb = T // length
        S = score[: nb * length].reshape(nb, length, q).sum(axis=1)
        rest = score[nb * length :].sum(axis=0)
        B += S.T @ S + np.outer(rest, rest)
        blocks.append(length)
    return B * inflate, blocks


def correlation_length(r: np.ndarray) -> int:
    """The first lag at which the autocorrelation of ``r`` falls below its 99 % band of a white
    sequence (``2.576 / sqrt(T)``), at most ``T // 10``; 1 for white residuals."""
    r = np.asarray(r, dtype=float) - np.mean(r)
    T = r.size
    if T < 20 or not np.any(r):
        return 1
    rho = autocorrelation(r, T // 10)
    below = np.flatnonzero(np.abs(rho[1:]) < 2.576 / math.sqrt(T))
    return int(below[0] + 1) if below.size else max(T // 10, 1)


def autocorrelation(r: np.ndarray, lags: int) -> np.ndarray:
    """Sample autocorrelation ``rho_0..rho_lags`` of a sequence (biased estimator, by FFT)."""
    x = np.asarray(r, dtype=float) - np.mean(r)
    n = x.size
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[: lags + 1]
    return ac / ac[0] if ac[0] > 0 else np.zeros(lags + 1)


def _direction_text(
    v: np.ndarray, names: list[str], vals: np.ndarray, width: np.ndarray, sd: float = math.inf
) -> tuple[list[str], str]:
    """The parameters of an undetermined direction ``v`` (unit-cube units) of standard deviation
    ``sd`` and a sentence; ``vals`` the values (user units), ``width`` the search ranges. A
    parameter is involved when one standard deviation along ``v`` moves it by more than
    :data:`UNDETERMINED_STD` of its range (for a flat direction, or when none is: the loadings
    of at least a fifth of the largest)."""
    a = np.abs(v)
    idx = [int(i) for i in np.argsort(-a) if math.isfinite(sd) and sd * a[i] > UNDETERMINED_STD]
    if not idx:
        idx = [int(i) for i in np.argsort(-a) if a[i] >= 0.2 * a.max()]
    involved = [names[i] for i in idx]
    if len(idx) == 1:
        return involved, f"{involved[0]} is not determined by these logs"
    if len(idx) == 2:
        i, k = idx
        # log-space loadings d ln(theta) along v: opposite for a product, equal for a ratio
        li = v[i] * width[i] / vals[i] if vals[i] else np.inf
        lk = v[k] * width[k] / vals[k] if vals[k] else np.inf
        if np.isfinite(li) and np.isfinite(lk) and li != 0 and lk != 0:
            ratio = li / lk
            if abs(ratio + 1) < 0.2:
                return involved, f"only {names[i]} x {names[k]} is determined, not {names[i]} and {names[k]} apart"
            if abs(ratio - 1) < 0.2:
                return involved, f"only {names[i]} / {names[k]} is determined, not {names[i]} and {names[k]} apart"
        return involved, (
            f"only one combination of {names[i]} and {names[k]} is determined ({names[i]} and {names[k]} trade off)"
        )
    return involved, "the combination of " + ", ".join(involved[:-1]) + f" and {involved[-1]} is not determined"


def assess(
    problem: IdentificationProblem,
    values,
    *,
    profiles: bool = True,
    grid: int = 6,
    iterations: int = 3,
    h: float = 1e-4,
) -> Assessment:
    """The uncertainty of the parameter set ``values`` (user units, ``(d,)``) of ``problem``.

    Parameters
    ----------
    problem : IdentificationProblem
        The fit's problem (its logs, fitness and search range).
    values : array_like, shape (d,)
        The optimum (user units), e.g. ``problem.spec.from_dict(result.params)``.
    profiles : bool
        Also compute the 1-D profile likelihoods (``grid`` points per parameter, the other
        free parameters re-optimised with ``iterations`` Levenberg-Marquardt steps).
    grid : int
        Profile points per parameter (half on each side of the optimum).
    h : float
        Finite-difference step in unit-cube units.

    Returns
    -------
    Assessment
    """
    t0 = time.perf_counter()
    vals = np.asarray(values, dtype=float).reshape(-1)
    fun = _Residuals(problem)
    cols = fun.free
    q = cols.size
    width = (problem.upper - problem.lower)[cols]
    names = [problem.names[i] for i in cols]
    x0 = problem.encode(vals)[0]
    n_tot = sum(fun.n.values())
    dof = max(n_tot - q, 1)
    # exact invariances (replayed), then the Jacobian over the uncertainty's scale in the rest
    inv = _invariances(fun, problem, x0, names) if q else []
    N, Q = _null_basis([d["tangent"] for d in inv], q)
    jac, ok, sigma2 = _jacobian_at(fun, x0, Q, h)
    lam = _weights(problem, fun, {j: r for j, (r, _) in jac.items()}, "fitness")
    A = sum(lam[j] * J.T @ J for j, (_, J) in jac.items())
    B, blocks = _score_covariance(problem, jac, lam, n_tot / dof)
    # the covariance in the complement of the invariances (where the information is)
    Ac = Q.T @ A @ Q
    ew, evc = np.linalg.eigh(Ac)
    ev = Q @ evc
    top = max(float(np.linalg.eigvalsh(A).max()) if q else 0.0, 1e-300)
    keep = ew > _FLAT * top
    Ainv = (ev[:, keep] / ew[keep]) @ ev[:, keep].T
    cov = Ainv @ B @ Ainv
    # directions: the covariance's principal axes, and the flat directions of A (infinite std)
    cw, cv = np.linalg.eigh(Q.T @ cov @ Q)
    cv = Q @ cv
    dirs = [(math.sqrt(max(w, 0.0)), cv[:, k]) for k, w in enumerate(cw) if w > 0]
    dirs += [(math.inf, ev[:, k]) for k in np.flatnonzero(~keep)]
    std_g = np.sqrt(np.maximum(np.diag(cov), 0.0))
    for k in np.flatnonzero(~keep):
        std_g[np.abs(ev[:, k]) > 0.05] = np.inf
    for one in inv:
        std_g[np.isin(np.array(names), one["parameters"])] = np.inf
    # correlation: lightly regularised, and dominated along the flat directions (the invariances'
    # tangents and the flat directions of A), so that a flat pair reads -+1
    reg_inv = np.linalg.inv(A + 1e-10 * top * np.eye(q))
    cr = reg_inv @ B @ reg_inv
    flat = np.concatenate([N, ev[:, ~keep]], axis=1)
    if flat.shape[1]:
        cr += 1e6 * max(float(np.max(np.diag(cr))), 1e-300) * (flat @ flat.T)
    cr = 0.5 * (cr + cr.T)
    dg = np.sqrt(np.maximum(np.diag(cr), 1e-300))
    corr = np.clip(cr / dg[:, None] / dg[None, :], -1.0, 1.0)
    undetermined = [{"parameters": list(one["parameters"]), "description": one["description"]} for one in inv]
    in_undet = np.isin(np.array(names), [n for one in inv for n in one["parameters"]])
    for sd, v in sorted(dirs, key=lambda t: -t[0]):
        if not sd > UNDETERMINED_STD:
            continue
        involved, text = _direction_text(v, names, vals[cols], width, sd)
        in_undet |= np.isin(np.array(names), involved)
        undetermined.append({"parameters": involved, "description": text})
    value = vals[cols]
    std = std_g * width
    ci = np.stack(
        [np.maximum(value - Z95 * std, problem.lower[cols]), np.minimum(value + Z95 * std, problem.upper[cols])], axis=1
    )
    ci[~np.isfinite(std)] = np.stack([problem.lower[cols], problem.upper[cols]], axis=1)[~np.isfinite(std)]
    irregular = {n: why for n, why in getattr(problem.model, "irregular", {}).items() if n in names}
    determined = np.isfinite(std_g) & (Z95 * std_g < 1.0) & ~in_undet & ~np.isin(np.array(names), list(irregular))
    with np.errstate(divide="ignore", invalid="ignore"):
        weak = determined & (Z95 * std / np.abs(value) > WEAK_RELATIVE)
    xg = x0[cols]
    at_bound = (xg <= AT_BOUND) | (xg >= 1 - AT_BOUND)
    pci = np.full((q, 2), np.nan)
    prof: dict = {}
    if profiles and q:
        base_cost = sum(lam[j] * float(np.dot(r, r)) for j, (r, _) in jac.items())
        # the fitness's local objective rises by (dx_i)^2 / Ainv_ii; the estimate's variance is cov_ii
        with np.errstate(divide="ignore", invalid="ignore"):
            factor = np.where(np.diag(Ainv) > 0, np.diag(cov) / np.diag(Ainv), 1.0)
        pci, prof = _profiles(
            fun,
            x0,
            problem,
            names,
            lam,
            A,
            std_g,
            base_cost,
            grid,
            iterations,
            np.where(np.isfinite(factor) & (factor > 0), factor, 1.0),
        )
    return Assessment(
        names=tuple(names),
        values=value,
        std=std,
        ci95=ci,
        profile_ci95=pci,
        determined=determined,
        weak=weak,
        at_bound=at_bound,
        correlation=corr,
        undetermined=undetermined,
        sigma={problem.fitness_spec.signals[j]: math.sqrt(v) for j, v in sigma2.items()},
        profiles=prof,
        elapsed_s=time.perf_counter() - t0,
        evaluations=fun.evaluations,
        lower=problem.lower[cols].copy(),
        upper=problem.upper[cols].copy(),
        units=tuple(problem.unit_of(n) for n in names),
        irregular=irregular,
    )


def _profiles(fun, x0, problem, names, wl, H0, std_g, base_cost, grid, iterations, factor):
    """All profile points of all free parameters as one population (see :func:`assess`); the
    rise of parameter ``i``'s profile is divided by ``factor[i]`` to read in chi-square units."""
    cols = fun.free
    q = cols.size
    half = max(1, grid // 2)
    steps = np.geomspace(1.0, 3.5, half) if half > 1 else np.array([2.0])  # 1 to 3.5 std on each side
    ks = np.concatenate([-steps[::-1], steps])

    def point(i: int, xi: float) -> np.ndarray:
        """Parameter ``i`` at ``xi``, the others at their conditional optimum of the quadratic
        model at the optimum (a warm start)."""
        x = x0.copy()
        x[cols[i]] = xi
        dxi = xi - x0[cols[i]]
        o = [r for r in range(q) if r != i]
        if o:
            Hoo = H0[np.ix_(o, o)] + 1e-9 * np.trace(H0) / q * np.eye(len(o))
            x[cols[o]] = np.clip(x0[cols[o]] - np.linalg.solve(Hoo, H0[o, i] * dxi), 0.0, 1.0)
        return x

    def run(wanted: list[tuple[int, float]], X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        hold = np.zeros((len(wanted), q), bool)
        hold[np.arange(len(wanted)), [i for i, _ in wanted]] = True
        xs, cost, _ = _lm(fun, X, wl, hold, iterations)
        return xs, cost

    wanted: list[tuple[int, float]] = []
    for i in range(q):
        span = min(std_g[i] if np.isfinite(std_g[i]) else 1.0, 0.5)
        wanted += [(i, float(np.clip(x0[cols[i]] + k * span, 0.0, 1.0))) for k in ks]
    xs, cost = run(wanted, np.array([point(i, xi) for i, xi in wanted]))
    # a side whose profile stays below the threshold up to its last point, short of the bound,
    # is followed outwards (twice as far each round, to the bound at most): a cost that is not
    # quadratic (a plateau, a step) is found where the curvature at the optimum does not reach
    for _ in range(EXTEND_ROUNDS):
        ref = min(base_cost, float(np.min(cost[np.isfinite(cost)], initial=np.inf)))
        more: list[tuple[int, float]] = []
        starts: list[np.ndarray] = []
        for i in range(q):
            own = np.array([k for k, (o, _) in enumerate(wanted) if o == i])
            offs = np.array([wanted[k][1] for k in own]) - x0[cols[i]]
            for side in (-1.0, 1.0):
                on = own[side * offs > 0]
                if on.size == 0:
                    continue
                far = on[np.argmax(np.abs(offs[side * offs > 0]))]
                reach = wanted[far][1] - x0[cols[i]]
                below = np.all((cost[on] - ref) / factor[i] < CHI2_95)
                at_bound = wanted[far][1] <= 1e-12 or wanted[far][1] >= 1 - 1e-12
                if below and not at_bound:
                    xi = float(np.clip(x0[cols[i]] + 2.0 * reach, 0.0, 1.0))
                    more.append((i, xi))
                    start = xs[far].copy()  # warm start: the others' optimum at the last point
                    start[cols[i]] = xi
                    starts.append(start)
        if not more:
            break
        wanted += more
        xm, cm = run(more, np.array(starts))
        xs, cost = np.concatenate([xs, xm]), np.concatenate([cost, cm])
    owner = np.array([i for i, _ in wanted])
    offs = np.array([xi for _, xi in wanted])
    ref = min(base_cost, float(np.min(cost[np.isfinite(cost)], initial=np.inf)))
    pci = np.full((q, 2), np.nan)
    prof = {}
    lo_b, hi_b = problem.lower[cols], problem.upper[cols]
    width = hi_b - lo_b
    for i in range(q):
        sel = owner == i
        g = np.concatenate([offs[sel], [x0[cols[i]]]])
        c = (np.concatenate([cost[sel], [base_cost]]) - ref) / factor[i]
        order = np.argsort(g, kind="stable")
        g, c = g[order], c[order]
        user = lo_b[i] + g * width[i]
        prof[names[i]] = {"values": user.tolist(), "delta": [float(v) if np.isfinite(v) else None for v in c]}
        c = np.where(np.isfinite(c), c, np.inf)
        centre = int(np.argmin(np.abs(g - x0[cols[i]])))
        sides = []
        for step in (-1, 1):
            k = centre
            edge = None
            while 0 <= k + step < len(g):
                a, b = c[k], c[k + step]
                if b >= CHI2_95 > a:
                    t = (CHI2_95 - a) / (b - a) if np.isfinite(b) else 0.0
                    edge = user[k] + t * (user[k + step] - user[k])
                    break
                k += step
            sides.append(edge)
        if np.all(c < CHI2_95):
            continue  # flat over the points reached: no interval
        lo = sides[0] if sides[0] is not None else (lo_b[i] if g.min() <= 1e-12 else np.nan)
        hi = sides[1] if sides[1] is not None else (hi_b[i] if g.max() >= 1 - 1e-12 else np.nan)
        pci[i] = [lo, hi]
    return pci, prof


def profile_candidates(problem: IdentificationProblem, grid: int = 6, iterations: int = 3) -> int:
    """Candidates the profiles of :func:`assess` replay (to predict their cost)."""
    q = sum(1 for i, n in enumerate(problem.names) if n not in problem.fixed and problem.upper[i] > problem.lower[i])
    points = q * 2 * max(1, grid // 2) + q * 2 * EXTEND_ROUNDS  # the grid and at most every extension
    return points * (q + 1) * (iterations + 1)
