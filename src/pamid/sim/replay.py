"""Open-loop replay of logged inputs for a whole population of candidates.

Fixed-step classical RK4 with the logged input held constant over each sample interval
(zero-order hold), ``substeps`` internal steps per sample. Two backends give the same
arithmetic (the model kernels are written once, see :mod:`pamid.models.base`):

``"numba"``
    a compiled kernel, parallel over candidates (``prange``), cached on disk.
``"numpy"``
    the same loop with every state a row over the population; slower, no compiler.

A candidate whose state leaves the physical region (the model's ``check``) or turns
non-finite is *flagged*, its error set to ``inf``, and its integration stopped; it never
raises and never touches the other candidates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from numba import njit, prange

from pamid.errors import SimulationError
from pamid.models.base import Model
from pamid.models.ops import wide_vectors

__all__ = ["ReplayResult", "replay", "rk4_step", "advance", "substeps_for", "STATUS_OK", "STATUS_INVALID",
           "STATUS_UNSTABLE", "STATUS_STOPPED"]

STATUS_OK = 0
STATUS_INVALID = 1  #: physically invalid parameters, never simulated
STATUS_UNSTABLE = 2  #: state went non-finite or non-physical during the run
STATUS_STOPPED = 3  #: stopped early: its error already exceeded the caller's limit (see ``replay(stop=)``)

Backend = Literal["numba", "numpy"]


@dataclass
class ReplayResult:
    """What a population replay returns (SI units).

    Attributes
    ----------
    sse : ndarray, shape (Y, N)
        Sum over samples of squared output errors against the measured outputs (SI units
        squared: rad^2, Pa^2 ...); ``inf`` for flagged candidates; zeros if no measurement.
    n_samples : int
        Samples compared per output (the log's length).
    status : ndarray of int8, shape (N,)
        ``STATUS_OK``, ``STATUS_INVALID``, ``STATUS_UNSTABLE`` or ``STATUS_STOPPED``.
    fail_sample : ndarray of int64, shape (N,)
        Index of the sample at which an unstable candidate was flagged or a candidate
        stopped early, -1 otherwise.
    traces : ndarray, shape (T, Y, N) or None
        Simulated outputs at the sample instants when ``record=True``; NaN after a failure.
    """

    sse: np.ndarray
    n_samples: int
    status: np.ndarray
    fail_sample: np.ndarray
    traces: np.ndarray | None


def substeps_for(dt_sample: float, step: float) -> int:
    """Number of RK4 steps per sample so that the internal step is at most ``step`` (s)."""
    if not (step > 0 and math.isfinite(step)):
        raise SimulationError(f"internal step must be a positive number of seconds, got {step}",
                              where="simulator.step_ms")
    return max(1, int(math.ceil(dt_sample / step - 1e-9)))


# --------------------------------------------------------------------------- numba

_KERNELS: dict[type, object] = {}

#: LLVM fast-math flags of the compiled kernels: contraction (FMA), reciprocal and
#: approximate-function rewrites, but never "no NaN / no inf", so that unstable candidates
#: are still detected; numba and numpy then agree to about 1e-12 relative instead of bit for
#: bit. Not reassociation: with it the SIMD kernels gave results differing in the last bits
#: (up to 1e-13 relative) between a process that compiled them and one that loaded them
#: from numba's cache, which broke "same seed, same result" and bit-identical resumes; it
#: was 10-15 % faster (docs/performance.md).
FASTMATH = frozenset({"contract", "arcp", "nsz", "afn"})


def _make_kernel(rhs, output, check, n_states: int, n_outputs: int, key: str):
    """Compile-once RK4 replay kernel for one model class.

    The closure captures only plain functions (pickled by reference) and numbers, so numba
    can cache it on disk; ``key`` (a hash of the model's source) makes edits invalidate it.
    """
    S = n_states
    Y = n_outputs
    KEY = key

    @njit(parallel=True, cache=True, nogil=True, fastmath=set(FASTMATH))
    def kernel(x0, u, c, valid, h, substeps, y_meas, record, traces, sse, status, fail):
        n = x0.shape[1]
        t_len = u.shape[0]
        if len(KEY) == 0:  # pragma: no cover - the key only keys the cache
            return
        for i in prange(n):
            if not valid[i]:
                status[i] = 1
                for j in range(Y):
                    sse[j, i] = np.inf
                continue
            ci = c[:, i].copy()
            x = x0[:, i].copy()
            xt = np.empty(S)
            k1 = np.empty(S)
            k2 = np.empty(S)
            k3 = np.empty(S)
            k4 = np.empty(S)
            y = np.empty(Y)
            acc = np.zeros(Y)
            output(x, ci, y)
            for j in range(Y):
                e = y[j] - y_meas[0, j]
                acc[j] += e * e
                if record:
                    traces[0, j, i] = y[j]
            ok = True
            for k in range(t_len - 1):
                uk = u[k]
                for _ in range(substeps):
                    rhs(x, uk, ci, k1)
                    for j in range(S):
                        xt[j] = x[j] + 0.5 * h * k1[j]
                    rhs(xt, uk, ci, k2)
                    for j in range(S):
                        xt[j] = x[j] + 0.5 * h * k2[j]
                    rhs(xt, uk, ci, k3)
                    for j in range(S):
                        xt[j] = x[j] + h * k3[j]
                    rhs(xt, uk, ci, k4)
                    for j in range(S):
                        x[j] = x[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
                if not check(x, ci):
                    ok = False
                    status[i] = 2
                    fail[i] = k + 1
                    if record:
                        for kk in range(k + 1, t_len):
                            for j in range(Y):
                                traces[kk, j, i] = np.nan
                    break
                output(x, ci, y)
                for j in range(Y):
                    e = y[j] - y_meas[k + 1, j]
                    acc[j] += e * e
                    if record:
                        traces[k + 1, j, i] = y[j]
            for j in range(Y):
                sse[j, i] = acc[j] if ok else np.inf

    return kernel


#: the most candidates per block of the lane kernel (64 lanes' states and constants fit the
#: L1 cache; 16 lanes were measured 20 % slower)
LANES = 64


def lane_blocks(n: int, threads: int) -> tuple[int, int]:
    """``(queues, width)`` of the lane kernel for ``n`` candidates on ``threads`` threads: one
    queue per thread (its lanes refill from it; two per thread were measured 10 % slower in
    the paper's GA, each queue ending in a tail), each one block of ``width`` lanes, a
    multiple of 8 up to :data:`LANES` so that small populations do not run empty lanes."""
    queues = max(1, min(n, threads))
    per_queue = -(-n // queues)
    return queues, min(LANES, 8 * -(-per_queue // 8))


def _make_lane_kernel(inputs, deriv, lane_output, lane_check, n_outputs: int, key: str):
    """RK4 replay kernel for models of 4 states and 3 inputs written for lanes (the arm):
    ``inputs(u0, u1, u2, c, w) -> (v0, v1, v2)`` turns one sample's inputs into what
    ``deriv(x0, x1, x2, x3, v0, v1, v2, c, w) -> (dx0, dx1, dx2, dx3)`` takes, once per
    sample and lane (the arm's 1/J(theta2)), and ``deriv`` reads lane ``w`` of a constant
    block ``c`` ``(K, W)`` (:func:`~pamid.models.arm.arm_dynamics`);
    ``lane_output(x0, .., x3, c, w)`` (a tuple of the outputs) and ``lane_check(x0, .., x3,
    c, w)`` are the model's ``output`` and ``check`` in that form.

    Candidates are split into ``n_queues`` contiguous queues, one block of ``width`` lanes
    each (``prange`` over the queues; :func:`lane_blocks` picks both). Each RK4 stage is one
    loop over the lanes with the derivative inlined and the constants read in place, which
    LLVM turns into SIMD code (8 lanes per AVX-512 instruction, 4 with AVX2; see
    :func:`~pamid.models.ops.wide_vectors`); the model's arithmetic is branch-free and its
    powers come from :mod:`pamid.models.vmath`. A lane whose candidate is done (the log's
    end, a state that fails ``check``, or an early stop) takes the next candidate of its
    queue, each lane at its own sample index, so that finished candidates cost nothing; once
    the queue is empty the running lanes are moved to the front and the loops narrowed to
    them (in steps of 8). A candidate's numbers do not depend on its lane, queue or the
    width (tested bit for bit). IEEE division (``error_model="numpy"``) so that a lane that
    went bad cannot raise.

    Early stop (``cut_limit`` finite): a lane stops once
    ``sum_j cut_coef[j] * sqrt(cut_prev[j, i] + sse_j) > cut_limit`` (status 3, its partial
    sums returned); the sum only grows, so the candidate's final value would exceed it too.
    """
    Y = n_outputs
    KEY = key

    @njit(parallel=True, cache=True, nogil=True, fastmath=set(FASTMATH), error_model="numpy")
    def kernel(x0, u, c, valid, h, substeps, y_meas, record, traces, sse, status, fail,
               n_queues, width, cut_coef, cut_prev, cut_limit):
        W = width
        n = x0.shape[1]
        t_len = u.shape[0]
        n_c = c.shape[0]
        if len(KEY) == 0:  # pragma: no cover - the key only keys the cache
            return
        cutting = cut_limit < np.inf
        for b in prange(n_queues):
            wide_vectors()  # AVX-512 where the CPU has it (same results)
            q1 = n * (b + 1) // n_queues
            nxt = n * b // n_queues
            if nxt >= q1:
                continue
            # every lane starts on the queue's first candidate's numbers (finite, unread)
            cc = np.empty((n_c, W))
            x = np.empty((4, W))
            for w in range(W):
                for j in range(n_c):
                    cc[j, w] = c[j, nxt]
                for j in range(4):
                    x[j, w] = x0[j, nxt]
            k = np.zeros((4, 4, W))
            xs = np.empty((4, W))
            v = np.empty((3, W))
            acc = np.zeros((Y, W))
            cp = np.zeros((Y, W))  # the lane's candidate's cut_prev
            total = np.zeros(W)
            cand = np.full(W, -1, dtype=np.int64)
            tt = np.zeros(W, dtype=np.int64)
            needs = np.ones(W, dtype=np.bool_)
            ok = np.empty(W, dtype=np.bool_)
            yv = np.empty((Y, W))
            wa = W  # lanes in use: [0, wa), shrinks once the queue is empty
            while True:
                # 1. lanes without a candidate take the queue's next valid one
                n_active = 0
                for w in range(wa):
                    while needs[w] and nxt < q1:
                        i = nxt
                        nxt += 1
                        if not valid[i]:
                            status[i] = STATUS_INVALID
                            for j in range(Y):
                                sse[j, i] = np.inf
                            continue
                        for j in range(n_c):
                            cc[j, w] = c[j, i]
                        for j in range(4):
                            x[j, w] = x0[j, i]
                            k[3, j, w] = 0.0
                        y0 = lane_output(x[0, w], x[1, w], x[2, w], x[3, w], cc, w)
                        for j in range(Y):
                            e = y0[j] - y_meas[0, j]
                            acc[j, w] = e * e
                            cp[j, w] = cut_prev[j, i]
                            if record:
                                traces[0, j, i] = y0[j]
                        if t_len == 1:  # nothing to integrate
                            for j in range(Y):
                                sse[j, i] = acc[j, w]
                            continue
                        cand[w] = i
                        tt[w] = 0
                        needs[w] = False
                    if needs[w]:
                        cand[w] = -1
                    else:
                        n_active += 1
                if n_active == 0:
                    break
                if nxt >= q1 and n_active <= wa - 8:
                    # the queue is empty: move the running lanes to the front and narrow the
                    # vector loops to them (a lane's numbers do not depend on its position)
                    dst = 0
                    for w in range(wa):
                        if needs[w]:
                            continue
                        if dst != w:
                            for j in range(n_c):
                                cc[j, dst] = cc[j, w]
                            for j in range(4):
                                x[j, dst] = x[j, w]
                                k[3, j, dst] = k[3, j, w]
                            for j in range(Y):
                                acc[j, dst] = acc[j, w]
                                cp[j, dst] = cp[j, w]
                            cand[dst] = cand[w]
                            tt[dst] = tt[w]
                            needs[dst] = False
                            needs[w] = True
                            cand[w] = -1
                        dst += 1
                    wa = 8 * ((n_active + 7) // 8)
                # 2. one sample of RK4 on every lane (idle lanes compute unread numbers)
                for w in range(wa):
                    t = tt[w]
                    v0, v1, v2 = inputs(u[t, 0], u[t, 1], u[t, 2], cc, w)
                    v[0, w] = v0
                    v[1, w] = v1
                    v[2, w] = v2
                for _ in range(substeps):
                    for st in range(4):
                        # stage st at xs = x + f k[st - 1] (f = 0 first); the derivative loop
                        # reads xs, not k, so LLVM needs no aliasing checks to vectorise it
                        f = 0.0 if st == 0 else (0.5 * h if st < 3 else h)
                        p = st - 1 if st > 0 else 3
                        for j in range(4):
                            for w in range(wa):
                                xs[j, w] = x[j, w] + f * k[p, j, w]
                        for w in range(wa):
                            d0, d1, d2, d3 = deriv(xs[0, w], xs[1, w], xs[2, w], xs[3, w],
                                                   v[0, w], v[1, w], v[2, w], cc, w)
                            k[st, 0, w] = d0
                            k[st, 1, w] = d1
                            k[st, 2, w] = d2
                            k[st, 3, w] = d3
                    for j in range(4):
                        for w in range(wa):
                            x[j, w] += (h / 6.0) * (k[0, j, w] + 2.0 * k[1, j, w] + 2.0 * k[2, j, w] + k[3, j, w])
                # 3. check and outputs of every lane (one vectorised loop), then each active
                # lane: compare with the log, finish or go on
                for w in range(wa):
                    ok[w] = lane_check(x[0, w], x[1, w], x[2, w], x[3, w], cc, w)
                    yt = lane_output(x[0, w], x[1, w], x[2, w], x[3, w], cc, w)
                    for j in range(Y):
                        yv[j, w] = yt[j]
                for w in range(wa):
                    i = cand[w]
                    if i < 0:
                        continue
                    t = tt[w] + 1
                    tt[w] = t
                    if not ok[w]:
                        status[i] = STATUS_UNSTABLE
                        fail[i] = t
                        for j in range(Y):
                            sse[j, i] = np.inf
                        if record:
                            for kk in range(t, t_len):
                                for j in range(Y):
                                    traces[kk, j, i] = np.nan
                        needs[w] = True
                        continue
                    for j in range(Y):
                        e = yv[j, w] - y_meas[t, j]
                        acc[j, w] += e * e
                        if record:
                            traces[t, j, i] = yv[j, w]
                    if t == t_len - 1:
                        for j in range(Y):
                            sse[j, i] = acc[j, w]
                        needs[w] = True
                if cutting:
                    # 4. early stop: the bound of every lane in one vectorised loop, then the
                    # lanes over the limit
                    for w in range(wa):
                        tot = 0.0
                        for j in range(Y):
                            tot += cut_coef[j] * np.sqrt(cp[j, w] + acc[j, w])
                        total[w] = tot
                    for w in range(wa):
                        i = cand[w]
                        if i < 0 or needs[w] or not total[w] > cut_limit:
                            continue
                        status[i] = STATUS_STOPPED
                        fail[i] = tt[w]
                        for j in range(Y):
                            sse[j, i] = acc[j, w]
                        needs[w] = True

    return kernel


def _is_lane(model: Model) -> bool:
    """Whether ``model`` runs on the lane kernel (it provides the lane forms)."""
    cls = type(model)
    return getattr(cls, "lane_derivatives", None) is not None and model.n_states == 4 and model.n_inputs == 3


def _kernel_for(model: Model):
    cls = type(model)
    kern = _KERNELS.get(cls)
    if kern is None:
        if _is_lane(model):
            kern = _make_lane_kernel(cls.lane_inputs, cls.lane_derivatives, cls.lane_output, cls.lane_check,
                                     model.n_outputs, model.kernel_key())
        else:
            kern = _make_kernel(cls.rhs, cls.output, cls.check, model.n_states, model.n_outputs, model.kernel_key())
        _KERNELS[cls] = kern
    return kern


# --------------------------------------------------------------------------- numpy

def _replay_numpy(model, x0, u, c, valid, h, substeps, y_meas, record, traces, sse, status, fail):
    rhs, output, check = type(model).rhs, type(model).output, type(model).check
    n = x0.shape[1]
    t_len = u.shape[0]
    S, Y = model.n_states, model.n_outputs
    status[~valid] = STATUS_INVALID
    alive = valid.copy()
    x = x0.copy()
    # park invalid candidates on a valid one's constants so no NaN is ever computed
    park = int(np.flatnonzero(valid)[0]) if valid.any() else None
    if park is None:
        sse[:] = np.inf
        return
    cc = c.copy()
    cc[:, ~valid] = c[:, [park]]
    x[:, ~valid] = x0[:, [park]]
    safe_x = x.copy()
    k1, k2, k3, k4 = (np.empty((S, n)) for _ in range(4))
    y = np.empty((Y, n))
    acc = np.zeros((Y, n))
    output(x, cc, y)
    acc += (y - y_meas[0][:, None]) ** 2
    if record:
        traces[0] = y
    with np.errstate(all="ignore"):
        for k in range(t_len - 1):
            uk = u[k]
            for _ in range(substeps):
                x = rk4_step(rhs, x, uk, cc, h, k1, k2, k3, k4)
            good = np.asarray(check(x, cc), dtype=bool)
            newly = alive & ~good
            if newly.any():
                status[newly] = STATUS_UNSTABLE
                fail[newly] = k + 1
                alive &= good
            dead = ~alive
            if dead.any():
                x[:, dead] = safe_x[:, dead]
            output(x, cc, y)
            acc += (y - y_meas[k + 1][:, None]) ** 2
            if record:
                traces[k + 1] = y
    sse[:] = np.where(alive[None, :], acc, np.inf)
    if record:
        traces[:, :, ~alive] = np.where(
            np.arange(t_len)[:, None, None] >= fail[~alive][None, None, :], np.nan, traces[:, :, ~alive])
        traces[:, :, ~valid] = np.nan


def rk4_step(rhs, x, u, c, h, k1=None, k2=None, k3=None, k4=None):
    """One classical RK4 step of ``dx/dt = rhs(x, u; c)`` on population arrays (numpy).

    ``x`` is ``(S, N)``, ``u`` ``(U,)`` or ``(U, N)``, ``c`` ``(K, N)``, ``h`` the step (s).
    The optional ``k1..k4`` are work arrays of ``x``'s shape. Returns the new state.
    """
    k1, k2, k3, k4 = (np.empty_like(x) if k is None else k for k in (k1, k2, k3, k4))
    rhs(x, u, c, k1)
    rhs(x + 0.5 * h * k1, u, c, k2)
    rhs(x + 0.5 * h * k2, u, c, k3)
    rhs(x + h * k3, u, c, k4)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def advance(model: Model, x: np.ndarray, u: np.ndarray, c: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """Integrate a population ``x`` ``(S, N)`` over one sample ``dt`` (s) with input ``u`` held.

    The numpy RK4 used by closed-loop generators such as :mod:`pamid.synth`; returns the
    new state ``(S, N)``.
    """
    rhs = type(model).rhs
    h = dt / substeps
    with np.errstate(all="ignore"):
        for _ in range(substeps):
            x = rk4_step(rhs, x, u, c, h)
    return x


# --------------------------------------------------------------------------- API

def replay(model: Model, c: np.ndarray, valid: np.ndarray, x0: np.ndarray, u: np.ndarray,
           dt_sample: float, substeps: int, y_meas: np.ndarray | None = None, *,
           record: bool = False, backend: Backend = "numba",
           stop: tuple[np.ndarray, np.ndarray, float] | None = None) -> ReplayResult:
    """Replay one log's inputs for every candidate.

    Parameters
    ----------
    model : Model
        The plant.
    c : ndarray, shape (K, N)
        Packed constants from ``model.pack`` (SI).
    valid : ndarray of bool, shape (N,)
        Validity from ``model.pack``; invalid candidates are skipped and flagged.
    x0 : ndarray, shape (S, N)
        Initial states (SI).
    u : ndarray, shape (T, U)
        Inputs at each sample (SI / normalised), held over the following interval.
    dt_sample : float
        Sample time of the log (s).
    substeps : int
        RK4 steps per sample; the internal step is ``dt_sample / substeps`` (s).
    y_meas : ndarray, shape (T, Y), optional
        Measured outputs (SI) to accumulate squared errors against.
    record : bool
        Keep the simulated outputs at every sample (memory T x Y x N).
    backend : {"numba", "numpy"}
        Which implementation runs the loop.
    stop : (coef, prev, limit), optional
        Early stop of hopeless candidates: ``coef`` ``(Y,)``, ``prev`` ``(Y, N)`` (or
        broadcastable), ``limit`` a number. A candidate stops at the first sample where
        ``sum_j coef[j] * sqrt(prev[j, i] + sse_j) > limit`` (``sse_j`` its sum so far, SI);
        it gets ``STATUS_STOPPED``, ``fail_sample`` that sample, and ``sse`` its partial sums
        (a lower bound of the full ones). Only the numba lane kernel (the arm) stops early;
        elsewhere every candidate runs to the end, which gives the same fitness ranking.

    Returns
    -------
    ReplayResult
    """
    S, Y, U = model.n_states, model.n_outputs, model.n_inputs
    x0 = np.ascontiguousarray(x0, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    c = np.ascontiguousarray(c, dtype=float)
    valid = np.ascontiguousarray(valid, dtype=np.bool_)
    n = x0.shape[1]
    t_len = u.shape[0]
    if x0.shape != (S, n) or c.shape[1] != n or valid.shape != (n,):
        raise SimulationError(f"inconsistent shapes: x0 {x0.shape}, c {c.shape}, valid {valid.shape}")
    if u.ndim != 2 or u.shape[1] != U or t_len < 1:
        raise SimulationError(f"inputs must have shape (T, {U}), got {u.shape}")
    if y_meas is None:
        y_meas = np.zeros((t_len, Y))
    y_meas = np.ascontiguousarray(y_meas, dtype=float)
    if y_meas.shape != (t_len, Y):
        raise SimulationError(f"measured outputs must have shape ({t_len}, {Y}), got {y_meas.shape}")
    if substeps < 1:
        raise SimulationError(f"substeps must be >= 1, got {substeps}")
    h = float(dt_sample) / int(substeps)
    sse = np.zeros((Y, n))
    status = np.zeros(n, dtype=np.int8)
    fail = np.full(n, -1, dtype=np.int64)
    traces = np.full((t_len, Y, n) if record else (1, Y, 1), np.nan)
    if backend == "numba":
        kern = _kernel_for(model)
        if _is_lane(model):
            if stop is None:
                coef, prev, limit = np.zeros(Y), np.zeros((Y, n)), np.inf
            else:
                coef, prev, limit = stop
                coef = np.ascontiguousarray(coef, dtype=float)
                prev = np.ascontiguousarray(np.broadcast_to(prev, (Y, n)), dtype=float)
                if coef.shape != (Y,):
                    raise SimulationError(f"stop coefficients must have shape ({Y},), got {coef.shape}")
            queues, width = lane_blocks(n, numba.get_num_threads())
            kern(x0, u, c, valid, h, int(substeps), y_meas, bool(record), traces, sse, status, fail,
                 queues, width, coef, prev, float(limit))
        else:
            kern(x0, u, c, valid, h, int(substeps), y_meas, bool(record), traces, sse, status, fail)
    elif backend == "numpy":
        _replay_numpy(model, x0, u, c, valid, h, int(substeps), y_meas, bool(record), traces, sse, status, fail)
    else:
        raise SimulationError(f"unknown backend {backend!r}", where="simulator.backend",
                              hint="use 'numba' or 'numpy'")
    return ReplayResult(sse=sse, n_samples=t_len, status=status, fail_sample=fail,
                        traces=traces if record else None)
