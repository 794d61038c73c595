"""The closed-loop simulator: a population of controller gain sets on any controllable plant.

The controller runs at the sample time ``ts`` with zero-order hold; the plant is integrated
with ``substeps`` RK4 steps per sample (:func:`pamid.sim.rk4.make_rk4`, the replay's
integrator). What is plant-specific (which state is tracked, the sensors the law sees, how
its command becomes the plant's inputs, extra metrics and recorded rows) comes from the
plant's :class:`~pamid.control.adapter.ClosedLoopAdapter`, whose lane kernels are compiled
into the loop kernel: one kernel per (control law, adapter, plant model class).

The candidates run in blocks of :data:`LANES`, the blocks on threads
(:func:`pamid.sim.parallel.run_tasks`: one compiled call runs the blocks ``[first, last)``);
metrics are accumulated online so that a tuning run keeps no traces. SI units inside.

Each sample k, for each live candidate: the tracked error from the true state (metrics
rows 0 and 1) and the adapter's ``measure``; the adapter's ``sense`` makes ``y``; the law
computes the command from ``y`` and the reference jet; a non-finite command stops the
candidate (unstable); the command is clipped to the scenario's command range (a sample at
or beyond either end counts as saturated) and its square added to the effort; the adapter's
``actuate`` turns it into the plant's inputs, held over the sample; with ``record`` the
adapter's ``trace`` writes its rows. Then the plant block advances and the model's
``check`` stops candidates whose state left the physical region.

The law receives the controller's constants ``ch``: the scenario's ``c_ctrl`` followed by
three numbers the loop appends, the command range's ends and the holding command
(:func:`pamid.control.laws.command_limits`).
"""

from __future__ import annotations

import functools
import hashlib
import inspect
from dataclasses import dataclass, replace

import numba
import numpy as np
from numba import njit
from numba.extending import register_jitable

from pamid.errors import SimulationError
from pamid.models.ops import Inlined
from pamid.sim.layout import LaidOut, host_layout, wide_vectors
from pamid.sim.parallel import NoAliasCompiler, halted
from pamid.sim.replay import FASTMATH, STATUS_OK, STATUS_UNSTABLE, run_kernel
from pamid.sim.rk4 import make_rk4

#: candidates per block of the closed-loop kernel (one block per task of its threads): the host
#: layout's (:func:`pamid.sim.layout.host_layout`); 64 with AVX-512 is 10 % faster than 32 at
#: N = 500; a population of 40 then runs one block (one thread), 9 % slower than with 32
#: (tune-quick 3.67 vs 3.37 s)
LANES = host_layout().lanes

__all__ = ["PlantInputs", "LoopResult", "run_loop", "kernel_for", "make_plant_block"]

_KERNELS: dict = {}


@dataclass
class PlantInputs:
    """Everything but the gains of one closed-loop scenario, for any plant (SI units).

    Attributes
    ----------
    adapter : ClosedLoopAdapter
        The plant's closed-loop adapter.
    model_class : type
        The plant model class integrated (its derivative, prepare and check).
    ref : ndarray, shape (T, 4)
        Reference jet of the tracked state (rad, rad/s, rad/s^2, rad/s^3).
    x0 : ndarray, shape (S,)
        Initial plant state.
    c_plant : ndarray, shape (K,)
        The plant's packed constants.
    c_ctrl : ndarray, shape (K',)
        The controller's own constants (a law that uses a model reads them).
    ts : float
        Controller sample time (s).
    substeps : int
        RK4 steps per sample.
    signals : ndarray, shape (T, n)
        Per-sample signals of the adapter (noise sequences, loads, other references).
    params : ndarray, shape (m,)
        The adapter's scenario parameters (sensor settings, actuator constants).
    command_range : tuple of float
        The law's command is clipped to ``[lo, hi]``; reaching either end is saturation.
    hold : float
        The command that holds the initial state (laws with an integral start from it).
    """

    adapter: object
    model_class: type
    ref: np.ndarray
    x0: np.ndarray
    c_plant: np.ndarray
    c_ctrl: np.ndarray
    ts: float
    substeps: int
    signals: np.ndarray
    params: np.ndarray
    command_range: tuple[float, float] = (-1.0, 1.0)
    hold: float = 0.0

    def plant_inputs(self) -> PlantInputs:
        return self


@dataclass
class LoopResult:
    """Per-candidate metrics (SI) and optional traces.

    Attributes
    ----------
    metrics : ndarray, shape (M, N)
        Rows named by ``names`` (the adapter's :attr:`~ClosedLoopAdapter.metrics`): the
        tracked error's sum of squares and maximum |e| (rad), the adapter's extra rows, the
        control effort sum(u^2) and the number of saturated samples.
    n_samples : int
    status : ndarray of int8, shape (N,)
        :class:`~pamid.sim.status.Status`: OK, or UNSTABLE (the plant state left the
        physical region, or the control law returned a non-finite command).
    traces : ndarray, shape (T, R, N) or None
        The adapter's ``trace_rows`` at each sample (SI).
    names : tuple of str
        Names of the metric rows.
    """

    metrics: np.ndarray
    n_samples: int
    status: np.ndarray
    traces: np.ndarray | None
    names: tuple[str, ...] = ("sse1", "max1", "sse2", "max2", "sse_contour", "max_contour", "effort", "saturated")

    def row(self, name: str) -> np.ndarray:
        """The metric row ``name``."""
        return self.metrics[self.names.index(name)]

    def rmse(self, row: str | None = None) -> np.ndarray:
        """RMSE (SI) of a sum-of-squares row (default: the tracked error's); inf where unstable."""
        v = np.sqrt((self.metrics[0] if row is None else self.row(row)) / self.n_samples)
        return np.where(self.status == STATUS_OK, v, np.inf)

    @property
    def saturation_fraction(self) -> np.ndarray:
        return self.metrics[-1] / self.n_samples

    @property
    def effort(self) -> np.ndarray:
        """Mean of the clipped command squared."""
        return self.metrics[-2] / self.n_samples


def _source_key(modules, extra: str = "") -> str:
    h = hashlib.sha256()
    for mod in sorted({m for m in modules if m is not None}, key=lambda m: m.__name__):
        try:
            h.update(inspect.getsource(mod).encode())
        except (OSError, TypeError):  # no source (a model built in a notebook cell)
            h.update(mod.__name__.encode())
    h.update(extra.encode())
    return h.hexdigest()[:16]


def _model_modules(model_cls):
    from pamid.models import ops, vmath
    from pamid.sim import rk4

    fns = (model_cls.derivative, model_cls.check, model_cls.prepare, model_cls.output)
    return {inspect.getmodule(f) for f in fns} | {inspect.getmodule(model_cls), ops, vmath, rk4}


def make_plant_block(plant_cls, n_states: int | None = None, n_inputs: int | None = None):
    """The plant step of one plant class for one block of :data:`LANES` lanes:
    ``plant_block(x_io, uu_io, cc, h, substeps)`` advances states ``x_io`` (S, W) in place
    by ``substeps`` RK4 steps of ``h`` seconds (:func:`pamid.sim.rk4.make_rk4`, the replay's
    integrator) with held inputs ``uu_io`` (U, W) and constants ``cc`` (K, W), the block's
    own, filled once per block by the caller and only read here. A numba function compiled
    into each loop kernel that calls it (as its own function, with the kernels' fast-math
    flags).

    The state, the inputs (which the model's ``prepare`` rewrites) and the RK4 stages are
    local arrays of constant shape, so that LLVM sees they do not alias, and each stage is
    one loop over the lanes with the plant's derivative inlined: it vectorises. (With the
    kernel's arrays passed in their place the closed loop ran 4.4x slower; the constants,
    only read, cost nothing as they are, and copying them each sample cost 3 %.)
    """
    S = int(len(plant_cls.states) if n_states is None else n_states)
    U = int(len(plant_cls.inputs) if n_inputs is None else n_inputs)
    W = LANES
    rk4 = make_rk4(plant_cls.derivative, S)
    prepare = plant_cls.prepare

    def plant_block(x_io, uu_io, cc, h, substeps):  # pragma: no cover - compiled
        wide_vectors()  # the layout's register width (same results): this is its own function
        x = np.empty((S, W))
        uu = np.empty((U, W))
        for j in range(S):
            for w in range(W):
                x[j, w] = x_io[j, w]
        for j in range(U):
            for w in range(W):
                uu[j, w] = uu_io[j, w]
        for w in range(W):
            prepare(uu, cc, w)
        k = np.zeros((4, S, W))
        xs = np.empty((S, W))
        rk4(x, uu, cc, h, substeps, W, k, xs)
        for j in range(S):
            for w in range(W):
                x_io[j, w] = x[j, w]

    return register_jitable(fastmath=set(FASTMATH), error_model="numpy", nogil=True)(plant_block)


def is_lane_law(law) -> bool:
    """True where ``law`` is written in lane form (:mod:`pamid.control.laws`): an
    :func:`~pamid.models.ops.inlined` function whose last, seventh argument is the lane ``w``."""
    if not isinstance(law, Inlined):
        return False
    return len(inspect.signature(law.py_func).parameters) == 7


def make_law_block(law, n_sensors: int):
    """The control law of one block of :data:`LANES` candidates for one sample:
    ``law_block(ys, ref_k, st, gs, ch, ts, m, alive, raws)`` writes each lane's raw command
    to ``raws`` from its sensors ``ys`` (Y, W), law state ``st`` (8, W, updated in place) and
    gains ``gs`` (G, W), the reference jet ``ref_k`` of the sample and the controller's
    constants ``ch``. The law reads and writes the block's own arrays: nothing is allocated
    or copied per sample (the gains, filled once per block, are only read).

    A lane-form law (:func:`is_lane_law`) runs on every lane in one loop, which LLVM
    vectorises; lanes not alive (and spare lanes ``m`` to ``W``) compute numbers nobody reads.
    Any other law runs lane by lane on the lane's columns (``ys[:, w]``, ``st[:, w]``,
    ``gs[:, w]``: views, not copies), the alive lanes only. Either way the block is a function
    of its own compiled with IEEE arithmetic (no fast-math flags), as the laws always were: a
    lane-form law gives the same numbers as its scalar form. ``n_sensors`` is the length Y of
    the sensor vector.
    """
    W = LANES

    if is_lane_law(law):

        def law_block(ys, ref_k, st, gs, ch, ts, m, alive, raws):  # pragma: no cover - compiled
            wide_vectors()
            for w in range(W):
                raws[w] = law(ys, ref_k, st, gs, ch, ts, w)

    else:

        def law_block(ys, ref_k, st, gs, ch, ts, m, alive, raws):  # pragma: no cover - compiled
            for w in range(m):
                if alive[w]:
                    raws[w] = law(ys[:, w], ref_k, st[:, w], gs[:, w], ch, ts)

    # fastmath=False is set, not left out: left out, the kernel's fast-math flags are inherited
    return register_jitable(fastmath=False, error_model="numpy", nogil=True)(law_block)


def make_adapter_blocks(adapter):
    """The adapter's two per-sample steps over the alive lanes ``[0, m)`` of one block, each a
    numba function of its own (compiled into the kernels that call it, with their fast-math
    flags), made once per adapter so that every law's kernel on the plant shares them:

    - ``sense_block(x, c, ref_k, kk, sig, prm, mem, y, ys, acc, m, alive, ts)``: the metrics
      of the true tracked state at the sample instant and the adapter's ``measure``, then its
      sensors into column ``w`` of ``ys`` (Y, W);
    - ``actuate_block(raws, lo, hi, x, c, kk, sig, prm, mem, scr, uu, ts, y, ys, acc, status,
      record, traces, o, m, alive) -> n_alive``: each alive lane's raw command clipped to
      ``[lo, hi]`` (a saturation counted, the effort summed; a non-finite command fails the
      lane), handed to the adapter's ``actuate`` (and ``trace``, when ``record``).
    """
    Y = int(adapter.n_sensors)
    NM = len(adapter.metrics)
    EFF = NM - 2
    SAT = NM - 1
    TR = int(adapter.tracked_state)
    _, measure, sense, actuate, trace = adapter.kernels()

    def sense_block(x, c, ref_k, kk, sig, prm, mem, y, ys, acc, m, alive, ts):  # noqa: PLR0913  # pragma: no cover - compiled
        for w in range(m):
            if not alive[w]:
                continue
            e1 = x[TR, w] - ref_k[0]
            acc[0, w] += e1 * e1
            acc[1, w] = max(acc[1, w], abs(e1))
            measure(x, c, w, kk, sig, prm, acc)
            sense(x, c, w, kk, sig, prm, mem, y, ts)
            for j in range(Y):
                ys[j, w] = y[j]

    def actuate_block(  # noqa: PLR0913 - the kernel's arrays
        raws, lo, hi, x, c, kk, sig, prm, mem, scr, uu, ts, y, ys, acc, status, record, traces, o, m, alive
    ):  # pragma: no cover - compiled
        n_alive = 0
        for w in range(m):
            if not alive[w]:
                continue
            i = o + w
            raw = raws[w]
            for j in range(Y):
                y[j] = ys[j, w]
            if not np.isfinite(raw):  # the law cannot act (e.g. p(x) = 0 in its model): a failed run
                alive[w] = False
                status[i] = STATUS_UNSTABLE
                continue
            ucmd = min(max(raw, lo), hi)
            if raw <= lo or raw >= hi:
                acc[SAT, w] += 1.0
            acc[EFF, w] += ucmd * ucmd
            actuate(ucmd, y, x, c, w, kk, sig, prm, mem, scr, uu, ts)
            if record:
                trace(ucmd, x, c, w, kk, sig, prm, uu, traces, i)
            n_alive += 1
        return n_alive

    # forceinline: LLVM inlines them into each kernel (marked alwaysinline), where the kernel's
    # noalias arrays let it optimise them as before; numba types and lowers them once
    jit = register_jitable(fastmath=set(FASTMATH), error_model="numpy", nogil=True, forceinline=True)
    return jit(sense_block), jit(actuate_block)


#: the blocks of a plant class, a law and sensor count, an adapter: made once per process, as
#: numba compiles a block once per function object, so that the kernels using one share it
_plant_block_for = functools.cache(make_plant_block)
_law_block_for = functools.cache(make_law_block)
_adapter_blocks_for = functools.cache(make_adapter_blocks)


def _make_kernel(law, adapter, plant_cls, key: str):  # noqa: C901, PLR0915 - builds the one compiled loop below
    """The closed-loop kernel of one law on one plant, candidates in blocks of :data:`LANES`.

    Per sample, each lane's sensors and control law run as scalar code (the laws branch);
    the plant's RK4 steps then run vectorised over the block's lanes (:func:`make_plant_block`).
    Spare lanes of the last block repeat its first candidate and are never read.
    """
    KEY = key
    S = len(plant_cls.states)
    U = len(plant_cls.inputs)
    W = LANES
    Y = int(adapter.n_sensors)
    NM = len(adapter.metrics)
    NERR = NM - 2
    NMEM = max(int(adapter.n_memory), 1)
    NSCR = max(int(adapter.n_scratch), 1)
    plant_block = _plant_block_for(plant_cls)
    law_block = _law_block_for(law, Y)
    sense_block, actuate_block = _adapter_blocks_for(adapter)
    check = plant_cls.check
    start = adapter.kernels()[0]

    @njit(cache=True, nogil=True, fastmath=set(FASTMATH), error_model="numpy", pipeline_class=NoAliasCompiler)
    def kernel(  # noqa: C901, PLR0912, PLR0913, PLR0915 - one compiled loop: numba inlines the model into one function
        gains, ref, x0, c, ch, ts, substeps, sig, prm, record, metrics, status, traces, halt, first, last
    ):
        n = gains.shape[1]
        n_g = gains.shape[0]
        t_len = ref.shape[0]
        n_c = c.shape[0]
        if len(KEY) == 0:  # pragma: no cover - keys the cache only
            return
        h = ts / substeps
        lo = ch[ch.shape[0] - 3]
        hi = ch[ch.shape[0] - 2]
        wide_vectors()  # the layout's register width (same results)
        for b in range(first, last):
            o = b * W
            m = min(W, n - o)
            cc = np.empty((n_c, W))  # the plant's constants, the same in every lane
            x = np.empty((S, W))
            for w in range(W):
                for j in range(n_c):
                    cc[j, w] = c[j]
                for j in range(S):
                    x[j, w] = x0[j]
            uu = np.zeros((U, W))
            gs = np.empty((n_g, W))
            for w in range(W):
                for j in range(n_g):
                    gs[j, w] = gains[j, o + w if w < m else o]
            st = np.zeros((8, W))
            mem = np.zeros((NMEM, W))
            for w in range(W):
                start(mem, prm, w)
            acc = np.zeros((NM, W))
            alive = np.zeros(W, dtype=np.bool_)
            for w in range(m):
                alive[w] = True
            scr = np.empty(NSCR)
            y = np.zeros(Y)
            ys = np.zeros((Y, W))  # each lane's sensors
            raws = np.zeros(W)  # each lane's command before clipping
            for kk in range(t_len):
                if halted(halt):  # type: ignore[call-arg]  # a signal reached the caller: stop within one sample
                    break
                # 1. metrics and sensors, lane by lane
                sense_block(x, c, ref[kk], kk, sig, prm, mem, y, ys, acc, m, alive, ts)
                # 2. the law on the block (vectorised for a lane-form law)
                law_block(ys, ref[kk], st, gs, ch, ts, m, alive, raws)
                # 3. clip, count, actuate, lane by lane
                n_alive = actuate_block(
                    raws, lo, hi, x, c, kk, sig, prm, mem, scr, uu, ts, y, ys, acc, status, record, traces, o, m, alive
                )
                if kk + 1 == t_len or n_alive == 0:
                    break
                plant_block(x, uu, cc, h, substeps)
                for w in range(m):
                    if alive[w] and not check(x, cc, w):
                        alive[w] = False
                        status[o + w] = STATUS_UNSTABLE
            for w in range(m):
                i = o + w
                for r in range(NM):
                    metrics[r, i] = acc[r, w]
                if status[i] != STATUS_OK:
                    for r in range(NERR):
                        metrics[r, i] = np.inf

    return LaidOut(kernel, loop_layout())


#: the closed loop's interleave count and machine scheduler measured per instruction set:
#: ``isa -> (vector_interleave, machine_scheduler)`` (:class:`pamid.sim.layout.Layout`).
#: avx2: 2-core AMD EPYC (znver2) VM, tune-quick's two scenarios at N = 500 on one thread,
#: best of 3, closed over open loop: 1.52-1.59x with LLVM's choices (factor 4, no
#: interleaving), 1.15-1.19x interleaving 4 without the scheduler. Measured on the plant
#: block alone: interleaving 2 1.38-1.44x, 4 with the scheduler 1.46x, 2 without it 1.33x,
#: 8 without it 1.63x, 4 without it 1.21-1.25x. An instruction set not listed keeps LLVM's
#: choices.
LOOP_MEASURED: dict[str, tuple[int, bool]] = {"avx2": (4, False)}


def loop_layout():
    """The closed loop's layout: the host's block width and register preference, with LLVM's
    own vectorisation factor (no forced factor), and the interleave count and machine
    scheduler of :data:`LOOP_MEASURED` for the host's instruction set.

    The two-axis plant's RK4 gave results that differ in the last bits (up to 1.2e-9 absolute
    in its traces) between factors 4 and 8, while LLVM's choices gave the same numbers on AVX2
    (factor 4) and AVX-512 (factor 8 in 512-bit registers): with a factor of 8 in 256-bit
    registers LLVM fuses the other of two products into an FMA (in the arm's
    ``r (f_b - f_a) - B omega``, for one). Interleaved copies of the factor-4 vector
    operations keep each lane's operations and give the out-of-order core the independent
    chains that a factor of 8 gives the replay.
    """
    host = host_layout()
    interleave, scheduler = LOOP_MEASURED.get(host.isa, (0, True))
    return replace(host, vector_lanes=0, vector_interleave=interleave, machine_scheduler=scheduler)


def kernel_for(law, adapter, plant_cls):
    """The compiled closed-loop kernel of one control law on one plant (cached on disk,
    keyed by the sources of the law, the adapter, the plant model and this module)."""
    key = (law, adapter, plant_cls)
    kern = _KERNELS.get(key)
    if kern is None:
        import pamid.control.laws as laws_mod

        modules = _model_modules(plant_cls) | {laws_mod, inspect.getmodule(law)}
        modules |= {inspect.getmodule(f) for f in adapter.kernels()}
        extra = inspect.getsource(_make_kernel) + inspect.getsource(make_plant_block)
        extra += inspect.getsource(make_law_block) + inspect.getsource(make_adapter_blocks) + loop_layout().key
        try:  # a law defined outside pamid.control.laws: its own source keys the cache too
            extra += inspect.getsource(law)
        except (OSError, TypeError):
            extra += getattr(law, "__qualname__", repr(law))
        kern = _make_kernel(law, adapter, plant_cls, _source_key(modules, extra))
        _KERNELS[key] = kern
    return kern


def run_loop(law, gains: np.ndarray, inp, record: bool = False) -> LoopResult:
    """Simulate every gain set ``gains`` ``(G, N)`` on one scenario.

    Parameters
    ----------
    law : callable
        A control law (:mod:`pamid.control.laws`).
    gains : ndarray, shape (G, N)
        One column per candidate, in the law's gain order and internal units.
    inp : PlantInputs
        The scenario (or an object with a ``plant_inputs()`` method, such as the two-axis
        arm's :class:`~pamid.control.plants.arm.TwoAxisInputs`).
    record : bool
        Keep traces (T x R x N).
    """
    if not isinstance(inp, PlantInputs):
        inp = inp.plant_inputs()
    ad = inp.adapter
    gains = np.ascontiguousarray(np.atleast_2d(gains), dtype=float)
    n = gains.shape[1]
    t_len = inp.ref.shape[0]
    n_rows = len(ad.trace_rows)
    metrics = np.zeros((len(ad.metrics), n))
    status = np.zeros(n, dtype=np.int8)
    traces = np.full((t_len, n_rows, n) if record else (1, n_rows, 1), np.nan)
    lo, hi = (float(v) for v in inp.command_range)
    ch = np.ascontiguousarray(np.concatenate([np.asarray(inp.c_ctrl, float).reshape(-1), [lo, hi, float(inp.hold)]]))
    sig = np.ascontiguousarray(inp.signals, float)
    if sig.ndim != 2 or sig.shape[0] != t_len:
        raise SimulationError(
            f"the scenario's signals must have shape ({t_len}, n), one row per sample; got {sig.shape}"
        )
    halt = np.zeros(1, dtype=np.int64)
    args = (
        gains,
        np.ascontiguousarray(inp.ref, float),
        np.ascontiguousarray(inp.x0, float),
        np.ascontiguousarray(inp.c_plant, float),
        ch,
        float(inp.ts),
        int(inp.substeps),
        sig,
        np.ascontiguousarray(np.atleast_1d(inp.params), float),
        bool(record),
        metrics,
        status,
        traces,
        halt,
    )
    kern = kernel_for(law, ad, inp.model_class)
    blocks = (n + LANES - 1) // LANES
    run_kernel(kern, args, blocks, numba.get_num_threads(), halt, n * t_len * int(inp.substeps))
    return LoopResult(
        metrics=metrics, n_samples=t_len, status=status, traces=traces if record else None, names=ad.metrics
    )
