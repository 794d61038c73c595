"""Open-loop replay of logged inputs for a whole population of candidates.

Fixed-step classical RK4 (:mod:`pamid.sim.rk4`) with the logged input held constant over
each sample interval (zero-order hold), ``substeps`` internal steps per sample, for any
model of the protocol of :mod:`pamid.models.base` (any number of states, inputs and
outputs). Two backends give the same arithmetic (the model kernels are written once):

``"numba"``
    a compiled lane kernel, parallel over queues of candidates (threads of
    :mod:`pamid.sim.parallel`), vectorised over the lanes of a block, cached on disk.
``"numpy"``
    the same loop with every state a row over the population; slower, no compiler.

A candidate whose state leaves the physical region (the model's ``check``) or turns
non-finite is *flagged*, its error set to ``inf``, and its integration stopped; it never
raises and never touches the other candidates.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Literal

import numba
import numpy as np
from numba import njit

from pamid.errors import ModelError, SimulationError
from pamid.models.base import Model
from pamid.models.ops import inlined
from pamid.sim.layout import LaidOut, host_layout, wide_vectors
from pamid.sim.parallel import NoAliasCompiler, halted, run_tasks
from pamid.sim.rk4 import make_rk4, rk4_numpy
from pamid.sim.status import Status

__all__ = [
    "ReplayResult",
    "replay",
    "advance",
    "substeps_for",
    "MAX_SUBSTEPS",
    "interruptible",
    "run_kernel",
    "lane_blocks",
    "make_kernel",
    "kernel_for",
    "Status",
    "STATUS_OK",
    "STATUS_INVALID",
    "STATUS_UNSTABLE",
    "STATUS_STOPPED",
]

#: the statuses as plain ints, for the compiled kernels
STATUS_OK = int(Status.OK)
STATUS_INVALID = int(Status.INVALID)
STATUS_UNSTABLE = int(Status.UNSTABLE)
STATUS_STOPPED = int(Status.STOPPED)

_log = logging.getLogger(__name__)

Backend = Literal["numba", "numpy"]
Precision = Literal["float64", "float32"]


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
        A :class:`~pamid.sim.status.Status` per candidate.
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


#: the most RK4 steps per sample interval: a log sampled so slowly (or a step so short) that
#: one sample needs more is refused (it would run for minutes per candidate)
MAX_SUBSTEPS = 100_000


def substeps_for(dt_sample: float, step: float, where: str = "simulator.step_ms") -> int:
    """Number of RK4 steps per sample so that the internal step is at most ``step`` (s).

    Parameters
    ----------
    dt_sample : float
        The sample interval (s).
    step : float
        The longest internal step (s).
    where : str
        What the error names (a log, the config key).

    Raises
    ------
    SimulationError
        ``step`` is not a positive number, or one sample interval would need more than
        :data:`MAX_SUBSTEPS` steps.
    """
    if not (step > 0 and math.isfinite(step)):
        raise SimulationError(
            f"internal step must be a positive number of seconds, got {step}", where="simulator.step_ms"
        )
    if not (dt_sample >= 0 and math.isfinite(dt_sample)):
        raise SimulationError(f"the sample interval must be a finite number of seconds, got {dt_sample}", where=where)
    n = dt_sample / step - 1e-9
    if n > MAX_SUBSTEPS:
        raise SimulationError(
            f"a sample interval of {dt_sample:.6g} s at an RK4 step of at most {1e3 * step:.6g} ms needs "
            f"{math.ceil(n):,} steps per sample, more than the {MAX_SUBSTEPS:,} pamid integrates",
            where=where,
            hint="check the log's time column and its unit (ms read as s?), resample the log, or raise "
            "simulator.step_ms",
        )
    return max(1, int(math.ceil(n)))


# --------------------------------------------------------------------------- numba

_KERNELS: dict[tuple[type, str], object] = {}

#: LLVM fast-math flags of the compiled kernels: contraction (FMA), reciprocal and
#: approximate-function rewrites, but never "no NaN / no inf", so that unstable candidates
#: are still detected; numba and numpy then agree to about 1e-12 relative instead of bit for
#: bit. Not reassociation: with it the SIMD kernels gave results differing in the last bits
#: (up to 1e-13 relative) between a process that compiled them and one that loaded them
#: from numba's cache, which broke "same seed, same result" and bit-identical resumes; it
#: was 10-15 % faster (docs/performance.md).
FASTMATH = frozenset({"contract", "arcp", "nsz", "afn"})


#: the most candidates per block of the lane kernel: the host's layout
#: (:func:`pamid.sim.layout.host_layout`; 64 measured best: their states and constants fit
#: the L1 cache, 16 lanes were 20 % slower with AVX-512)
LANES = host_layout().lanes


def lane_blocks(n: int, threads: int) -> tuple[int, int]:
    """``(queues, width)`` of the lane kernel for ``n`` candidates on ``threads`` threads: one
    queue per thread (its lanes refill from it; two per thread were measured 10 % slower in
    the paper's GA, each queue ending in a tail), each one block of ``width`` lanes, a
    multiple of 8 up to :data:`LANES` so that small populations do not run empty lanes."""
    queues = max(1, min(n, threads))
    per_queue = -(-n // queues)
    return queues, min(LANES, 8 * -(-per_queue // 8))


def _make_lane_kernel(  # noqa: C901, PLR0913, PLR0915 - builds the one compiled loop below
    derivative,
    output,
    check,
    prepare,
    n_states: int,
    n_inputs: int,
    n_outputs: int,
    key: str,
    dtype=np.float64,
    output_inputs: bool = False,
):
    """The RK4 replay kernel of one model class, from its lane-form kernels.

    Candidates are split into ``n_queues`` contiguous queues, one block of ``width`` lanes
    each (the queues ``[first, last)`` of one call, its last two arguments: the threads of
    :func:`~pamid.sim.parallel.run_tasks` run them; :func:`lane_blocks` picks the number
    and the width). Each sample, every
    lane takes its held inputs (the model's ``prepare`` once per sample), then the block
    advances by :func:`~pamid.sim.rk4.make_rk4`'s RK4 steps, whose stage loops over the lanes
    LLVM turns into SIMD code (the host's :func:`~pamid.sim.layout.host_layout`; see
    :func:`~pamid.sim.layout.wide_vectors`), then every lane's ``check`` and ``output`` run in
    one loop. A lane whose candidate is done (the log's end, a state that fails ``check``,
    or an early stop) takes the next candidate of its queue, each lane at its own sample
    index, so that finished candidates cost nothing; once the queue is empty the running
    lanes are moved to the front and the loops narrowed to them (in steps of 8). A
    candidate's numbers do not depend on its lane, queue or the width (tested bit for bit).
    IEEE division (``error_model="numpy"``) so that a lane that went bad cannot raise.

    ``dtype`` is the type of the states, inputs and constants in the block (``numpy.float32``
    for the screening kernel of :mod:`pamid.sim.single`, whose model functions must be its
    float32 copies); the squared errors are summed in float64 either way.

    Early stop (``cutting``, with ``cut_limit`` ``(N,)`` one limit per candidate, ``inf`` for
    none): a lane stops once ``sum_j cut_coef[j] * sqrt(cut_prev[j, i] + sse_j) > cut_limit[i]``
    (status STOPPED, its partial sums returned); the sum only grows, so the candidate's final
    value would exceed it too.

    The closure captures only module-level functions (pickled by reference), the inlined
    RK4 step and numbers, so numba can cache it on disk; ``key`` (a hash of the model's
    source) makes edits invalidate it.

    ``output_inputs``: the model's ``output(x, u, c, y, w)`` reads the inputs of the same
    sample (:attr:`~pamid.models.base.Model.output_inputs`); otherwise ``output(x, c, y, w)``.
    """
    S = n_states
    U = n_inputs
    Y = n_outputs
    KEY = key
    WMAX = LANES
    DT = dtype
    rk4 = make_rk4(derivative, S, None if dtype is np.float64 else dtype)
    out_at = _output_at(output, U, output_inputs)

    @njit(cache=True, nogil=True, fastmath=set(FASTMATH), error_model="numpy", pipeline_class=NoAliasCompiler)
    def kernel(  # noqa: C901, PLR0912, PLR0913, PLR0915 - one compiled loop: numba inlines the model into one function
        x0,
        u,
        c,
        valid,
        h,
        substeps,
        y_meas,
        record,
        traces,
        sse,
        status,
        fail,
        n_queues,
        width,
        cutting,
        cut_coef,
        cut_prev,
        cut_limit,
        halt,
        first,
        last,
    ):
        W = WMAX  # the work arrays' row length, a constant: LLVM then sees rows apart
        n = x0.shape[1]
        t_len = u.shape[0]
        n_c = c.shape[0]
        if len(KEY) == 0:  # pragma: no cover - the key only keys the cache
            return
        wide_vectors()  # the layout's register width (same results)
        for b in range(first, last):
            q1 = n * (b + 1) // n_queues
            nxt = n * b // n_queues
            if nxt >= q1:
                continue
            # every lane starts on the queue's first candidate's numbers (finite, unread)
            cc = np.empty((n_c, W), DT)
            x = np.empty((S, W), DT)
            for w in range(W):
                for j in range(n_c):
                    cc[j, w] = c[j, nxt]
                for j in range(S):
                    x[j, w] = x0[j, nxt]
            k = np.zeros((4, S, W), DT)
            xs = np.empty((S, W), DT)
            v = np.empty((U, W), DT)
            vo = np.empty((U, W), DT)  # the inputs at a sample, for outputs that read them
            acc = np.zeros((Y, W))
            cp = np.zeros((Y, W))  # the lane's candidate's cut_prev
            total = np.zeros(W)
            cand = np.full(W, -1, dtype=np.int64)
            tt = np.zeros(W, dtype=np.int64)
            needs = np.ones(W, dtype=np.bool_)
            ok = np.empty(W, dtype=np.bool_)
            yv = np.empty((Y, W), DT)
            wa = min(width, W)  # lanes in use: [0, wa), shrinks once the queue is empty
            while True:
                if halted(halt):  # type: ignore[call-arg]  # a signal reached the caller: stop within one sample
                    break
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
                        for j in range(S):
                            x[j, w] = x0[j, i]
                            k[3, j, w] = 0.0
                        out_at(x, u, 0, vo, cc, yv, w)
                        for j in range(Y):
                            e = yv[j, w] - y_meas[0, j]
                            acc[j, w] = e * e
                            cp[j, w] = cut_prev[j, i]
                            if record:
                                traces[0, j, i] = yv[j, w]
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
                            for j in range(S):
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
                    for j in range(U):
                        v[j, w] = u[t, j]
                for w in range(wa):
                    prepare(v, cc, w)
                rk4(x, v, cc, h, substeps, wa, k, xs)
                # 3. check and outputs of every lane (one vectorised loop), then each active
                # lane: compare with the log, finish or go on
                for w in range(wa):
                    ok[w] = check(x, cc, w)
                    out_at(x, u, min(tt[w] + 1, t_len - 1), vo, cc, yv, w)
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
                        if i < 0 or needs[w] or not total[w] > cut_limit[i]:
                            continue
                        status[i] = STATUS_STOPPED
                        fail[i] = tt[w]
                        for j in range(Y):
                            sse[j, i] = acc[j, w]
                        needs[w] = True

    return LaidOut(kernel)


def _output_at(output, n_inputs: int, output_inputs: bool):
    """``out_at(x, u, t, vo, c, y, w)``: lane ``w``'s outputs at sample ``t`` of the inputs
    ``u`` ``(T, U)`` (copied to the work array ``vo``), for a model whose outputs read the
    inputs; the plain ``output(x, c, y, w)`` otherwise (the same code once inlined)."""
    U = n_inputs
    if output_inputs:

        @inlined
        def out_at(x, u, t, vo, c, y, w):  # pragma: no cover - compiled
            for j in range(U):
                vo[j, w] = u[t, j]
            output(x, vo, c, y, w)

        return out_at

    @inlined
    def out_at_state(x, u, t, vo, c, y, w):  # pragma: no cover - compiled
        output(x, c, y, w)

    return out_at_state


def outputs(model_cls, x, u, c, y, w) -> None:
    """The model's outputs into ``y`` from the state ``x`` and, where they read them
    (:attr:`~pamid.models.base.Model.output_inputs`), the inputs ``u`` of the same sample."""
    if model_cls.output_inputs:
        model_cls.output(x, u, c, y, w)
    else:
        model_cls.output(x, c, y, w)


#: lane-steps (candidates x samples x RK4 steps per sample) above which a kernel call runs in
#: a helper thread, so that a signal reaches the main thread while it runs (about 0.1 s)
OFFLOAD_WORK = 2_000_000


def run_kernel(kern, args: tuple, n_tasks: int, threads: int, halt: np.ndarray, work: int) -> None:
    """Run a compiled kernel that takes its task range last, ``kern(*args, first, last)``,
    over the tasks ``[0, n_tasks)`` on ``threads`` threads (:func:`~pamid.sim.parallel.run_tasks`),
    :func:`interruptible` by its ``halt`` flag; ``work`` is its lane-steps."""
    interruptible(lambda: run_tasks(lambda first, last: kern(*args, first, last), n_tasks, threads), halt, work)


def interruptible(call, halt: np.ndarray, work: int = OFFLOAD_WORK):
    """Run a compiled kernel ``call()`` so that Ctrl-C, SIGTERM or SIGHUP stop it within one
    sample: in a helper thread while the main thread waits, and on a signal's exception the
    kernel's ``halt`` flag ``(1,)`` is set, the kernel returns at its next sample, and the
    exception is raised. A short call (``work`` under :data:`OFFLOAD_WORK`) or one outside the
    main thread (where no signal is handled) runs directly. The numbers do not depend on the
    thread: the kernel is the same."""
    import threading

    if work < OFFLOAD_WORK or threading.current_thread() is not threading.main_thread():
        return call()
    box: dict = {}

    def target():
        try:
            box["value"] = call()
        except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = exc

    helper = threading.Thread(target=target, name="pamid-kernel", daemon=True)
    helper.start()
    try:
        while helper.is_alive():
            helper.join(0.05)
    except BaseException:
        halt[0] = 1
        helper.join()
        raise
    if "error" in box:
        raise box["error"]
    return box.get("value")


def make_kernel(model: Model, key_suffix: str = "", precision: Precision = "float64") -> LaidOut:
    """A new replay kernel of ``model``'s class (not the process's shared one: benchmarks
    and tests that compile variants); ``key_suffix`` keeps its on-disk cache entry apart.
    ``precision="float32"``: the kernel of the model's float32 copies
    (:func:`pamid.sim.single.single_precision`; raises :class:`~pamid.errors.ModelError`
    where they cannot be made)."""
    cls = type(model)
    fns: tuple = (cls.derivative, cls.output, cls.check, cls.prepare)
    dtype: type = np.float64
    if precision == "float32":
        from pamid.sim.single import single_precision

        memo: dict = {}
        fns = tuple(single_precision(f, memo) for f in fns)
        dtype = np.float32
        key_suffix += "-float32"
    return _make_lane_kernel(
        fns[0],
        fns[1],
        fns[2],
        fns[3],
        model.n_states,
        model.n_inputs,
        model.n_outputs,
        model.kernel_key() + _integrator_key() + host_layout().key + key_suffix,
        dtype,
        bool(type(model).output_inputs),
    )


def _integrator_key() -> str:
    """A hash of the integrator's source (:mod:`pamid.sim.rk4`), part of a kernel's cache key."""
    import hashlib
    import inspect

    from pamid.sim import rk4

    return hashlib.sha256(inspect.getsource(rk4).encode()).hexdigest()[:8]


def kernel_for(model: Model, precision: Precision = "float64"):
    """The compiled replay kernel of ``model``'s class (built once per process, cached on
    disk); ``precision="float32"`` gives its screening kernel, or None where the model's
    kernels have no float32 copy (then float64 is used; logged once)."""
    cls = type(model)
    slot = (cls, precision)
    if slot in _KERNELS:
        return _KERNELS[slot]
    if precision == "float32":
        try:
            kern = make_kernel(model, precision="float32")
        except ModelError as exc:
            _log.warning("no float32 screening kernel for %s (%s): screening in float64", cls.__name__, exc)
            kern = None
    else:
        kern = make_kernel(model)
    _KERNELS[slot] = kern
    return kern


#: the former private name, kept for scripts that inspect the kernel's cache statistics
_kernel_for = kernel_for


# --------------------------------------------------------------------------- numpy


def _replay_numpy(  # noqa: PLR0913 - the compiled kernel's arguments, for its numpy twin
    model, x0, u, c, valid, h, substeps, y_meas, record, traces, sse, status, fail, stop=None
):
    cls = type(model)
    every = slice(None)
    n = x0.shape[1]
    t_len = u.shape[0]
    Y = model.n_outputs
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
    y = np.empty((Y, n))
    acc = np.zeros((Y, n))
    outputs(cls, x, np.repeat(u[0][:, None], n, axis=1), cc, y, every)
    acc += (y - y_meas[0][:, None]) ** 2
    if record:
        traces[0] = y
    stopped = np.zeros(n, dtype=bool)
    frozen = np.zeros((Y, n))  # the partial sums of stopped candidates
    with np.errstate(all="ignore"):
        for k in range(t_len - 1):
            uk = np.repeat(u[k][:, None], n, axis=1)
            cls.prepare(uk, cc, every)
            x = rk4_numpy(cls.derivative, x, uk, cc, h, substeps)
            good = np.asarray(cls.check(x, cc, every), dtype=bool)
            newly = alive & ~good
            if newly.any():
                status[newly] = STATUS_UNSTABLE
                fail[newly] = k + 1
                alive &= good
            dead = ~alive
            if dead.any():
                x[:, dead] = safe_x[:, dead]
            outputs(cls, x, np.repeat(u[k + 1][:, None], n, axis=1), cc, y, every)
            acc += (y - y_meas[k + 1][:, None]) ** 2
            if record:
                traces[k + 1] = y
            if stop is not None and k + 1 < t_len - 1:
                # the numba kernel's early stop, the same bound summed in the same order
                coef, prev, limit = stop
                total = np.zeros(n)
                for j in range(Y):
                    total += coef[j] * np.sqrt(prev[j] + acc[j])
                newly = alive & (total > limit)
                if newly.any():
                    status[newly] = STATUS_STOPPED
                    fail[newly] = k + 1
                    frozen[:, newly] = acc[:, newly]
                    stopped |= newly
                    alive &= ~newly
                    x[:, newly] = safe_x[:, newly]
    sse[:] = np.where(alive[None, :], acc, np.where(stopped[None, :], frozen, np.inf))
    if record:
        bad = ~alive & ~stopped  # unstable: nothing from the failing sample on
        traces[:, :, bad] = np.where(
            np.arange(t_len)[:, None, None] >= fail[bad][None, None, :], np.nan, traces[:, :, bad]
        )
        # stopped: the sample at which it stopped is the last one recorded
        traces[:, :, stopped] = np.where(
            np.arange(t_len)[:, None, None] > fail[stopped][None, None, :], np.nan, traces[:, :, stopped]
        )
        traces[:, :, ~valid] = np.nan


def advance(model: Model, x: np.ndarray, u: np.ndarray, c: np.ndarray, dt: float, substeps: int) -> np.ndarray:
    """Integrate a population ``x`` ``(S, N)`` over one sample ``dt`` (s) with input ``u`` held.

    ``u`` is ``(U,)`` (the same for every candidate) or ``(U, N)``. The numpy RK4 used by
    closed-loop generators such as :mod:`pamid.synthesis`; returns the new state ``(S, N)``.
    """
    cls = type(model)
    n = x.shape[1]
    uu = np.array(np.broadcast_to(np.asarray(u, dtype=float).reshape(model.n_inputs, -1), (model.n_inputs, n)))
    with np.errstate(all="ignore"):
        cls.prepare(uu, c, slice(None))
        x = rk4_numpy(cls.derivative, x, uu, c, dt / substeps, substeps)
    return x


# --------------------------------------------------------------------------- API


def replay(
    model: Model,
    c: np.ndarray,
    valid: np.ndarray,
    x0: np.ndarray,
    u: np.ndarray,
    dt_sample: float,
    substeps: int,
    y_meas: np.ndarray | None = None,
    *,
    record: bool = False,
    backend: Backend = "numba",
    stop: tuple[np.ndarray, np.ndarray, float | np.ndarray] | None = None,
    precision: Precision = "float64",
) -> ReplayResult:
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
        broadcastable), ``limit`` a number or one per candidate ``(N,)`` (``inf``: never
        stop). A candidate stops at the first integrated sample where
        ``sum_j coef[j] * sqrt(prev[j, i] + sse_j) > limit[i]`` (``sse_j`` its sum so far, SI);
        it gets ``Status.STOPPED``, ``fail_sample`` that sample, and ``sse`` its partial sums
        (a lower bound of the full ones). Both backends stop at the same sample.
    precision : {"float64", "float32"}
        ``"float32"``: the numba backend integrates in single precision
        (:mod:`pamid.sim.single`; twice the SIMD lanes), for screening only: the squared errors
        are summed in float64 but the trajectories carry float32 rounding (about 4e-4
        relative in the RMSEs of the shipped sample). A model without float32 kernels, and
        the numpy backend, run float64.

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
    if stop is None:
        coef, prev, limit = np.zeros(Y), np.zeros((Y, n)), np.full(n, np.inf)
    else:
        coef, prev, given = stop
        coef = np.ascontiguousarray(coef, dtype=float)
        prev = np.ascontiguousarray(np.broadcast_to(prev, (Y, n)), dtype=float)
        limit = np.ascontiguousarray(np.broadcast_to(np.asarray(given, dtype=float), (n,)))
        if coef.shape != (Y,):
            raise SimulationError(f"stop coefficients must have shape ({Y},), got {coef.shape}")
        limit = np.where(np.isnan(limit), np.inf, limit)
    cutting = bool(np.any(limit < np.inf))
    if backend == "numba":
        kern = kernel_for(model, precision) if precision == "float32" else None
        threads = numba.get_num_threads()
        queues, width = lane_blocks(n, threads)
        halt = np.zeros(1, dtype=np.int64)
        rest = (
            int(substeps),
            y_meas,
            bool(record),
            traces,
            sse,
            status,
            fail,
            queues,
            width,
            cutting,
            coef,
            prev,
            limit,
            halt,
        )
        work = n * t_len * int(substeps)
        if kern is not None:  # the float32 kernel's blocks: states, inputs, constants and step
            f32 = np.float32
            try:
                blocks = (x0.astype(f32), u.astype(f32), c.astype(f32), valid, f32(h))
                run_kernel(kern, (*blocks, *rest), queues, threads, halt, work)
            except numba.core.errors.NumbaError as exc:  # its float32 copies do not compile
                _log.warning(
                    "the float32 kernels of %s do not compile: screening in float64 (%s)", type(model).__name__, exc
                )
                _KERNELS[(type(model), "float32")] = kern = None
        if kern is None:
            try:
                kern64 = kernel_for(model)
                run_kernel(kern64, (x0, u, c, valid, h, *rest), queues, threads, halt, work)
            except numba.core.errors.NumbaError as exc:  # the model's kernels do not compile
                from pamid.models.registry import compile_error

                raise compile_error(exc, model) from None
    elif backend == "numpy":
        _replay_numpy(
            model,
            x0,
            u,
            c,
            valid,
            h,
            int(substeps),
            y_meas,
            bool(record),
            traces,
            sse,
            status,
            fail,
            (coef, prev, limit) if cutting else None,
        )
    else:
        raise SimulationError(f"unknown backend {backend!r}", where="simulator.backend", hint="use 'numba' or 'numpy'")
    return ReplayResult(sse=sse, n_samples=t_len, status=status, fail_sample=fail, traces=traces if record else None)
