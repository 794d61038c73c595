"""The closed-loop simulator: a population of controller gain sets on the two-axis plant.

The theta1 controller runs at the sample time ``ts`` with zero-order hold; the plant is
integrated with ``substeps`` RK4 steps per sample. The theta2 axis, when active, is driven
by a PID on its own error with a pressure output. Sensors: encoder quantisation of both
angles, additive pressure noise (a fixed sequence, the same for every candidate), and the
angular velocity either exact or by backward difference of the measured angle.

One compiled call simulates every candidate (``prange``); metrics are accumulated online
so that a tuning run keeps no traces. Angles in rad, pressures in Pa, inside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from pamid.control.laws import pid_update
from pamid.models.arm import L2, L3
from pamid.models.ops import wide_vectors
from pamid.models.raxis import ACTIVE, PMAX2, TwoAxisPlant, two_axis_check
from pamid.sim.replay import FASTMATH, STATUS_OK, STATUS_UNSTABLE
from pamid.sim.rk4 import make_rk4

#: candidates per block of the closed-loop kernel (one block per prange iteration): 64 with
#: AVX-512 is 10 % faster than 32 at N = 500; a population of 40 then runs one block (one
#: thread), 9 % slower than with 32 (tune-quick 3.67 vs 3.37 s)
LANES = 64

__all__ = ["LoopInputs", "LoopResult", "run_loop", "METRICS"]

#: rows of the metric accumulator
METRICS = ("sse1", "max1", "sse2", "max2", "sse_contour", "max_contour", "effort", "saturated")

_KERNELS: dict = {}


@dataclass
class LoopInputs:
    """Everything but the gains of one closed-loop scenario (SI units).

    Attributes
    ----------
    ref1, ref2 : ndarray, shape (T, 4)
        Reference jets of theta1 and theta2 (rad, rad/s, ...); ref2 is used only when the
        R axis is active.
    x0 : ndarray, shape (7,)
        Initial plant state.
    c_plant : ndarray, shape (K,)
        Plant constants (``TwoAxisPlant.pack``), payload and mismatch included.
    c_ctrl : ndarray, shape (23,)
        The theta1 controller's own arm constants.
    g2 : ndarray, shape (6,)
        theta2 PID: kp, ki, kd (bar per error unit...), tf (s), error scale (180/pi for deg),
        and the initial pressure command (bar gauge) its integral starts from (bumpless start).
    ts : float
        Controller sample time (s).
    substeps : int
        RK4 steps per sample.
    quantum1, quantum2 : float
        Encoder quanta (rad); 0 for exact angles.
    pressure_noise : ndarray, shape (T, 2)
        Noise added to the measured p_a, p_b (Pa).
    velocity : int
        0: exact omega; 1: backward difference of the measured angle.
    tau_load : ndarray, shape (T,)
        External torque on theta1 (N m).
    circle : ndarray, shape (5,)
        (active, x_c, y_c, radius, unused) for the contour error (m); link lengths from c_plant.
    """

    ref1: np.ndarray
    ref2: np.ndarray
    x0: np.ndarray
    c_plant: np.ndarray
    c_ctrl: np.ndarray
    g2: np.ndarray
    ts: float
    substeps: int
    quantum1: float = 0.0
    quantum2: float = 0.0
    pressure_noise: np.ndarray | None = None
    velocity: int = 0
    tau_load: np.ndarray | None = None
    circle: np.ndarray | None = None


@dataclass
class LoopResult:
    """Per-candidate metrics (SI) and optional traces.

    Attributes
    ----------
    metrics : ndarray, shape (8, N)
        Rows of :data:`METRICS`: sums of squared errors and maxima of |e| for theta1,
        theta2 (rad) and the contour (m), control effort sum(u^2), saturated samples.
    n_samples : int
    status : ndarray of int8, shape (N,)
        :class:`~pamid.sim.status.Status`: OK, or UNSTABLE (the plant state left the
        physical region, or the control law returned a non-finite command).
    traces : ndarray, shape (T, 8, N) or None
        theta1, theta2, u_cmd, p_a, p_b, p2, x, y at each sample (SI).
    """

    metrics: np.ndarray
    n_samples: int
    status: np.ndarray
    traces: np.ndarray | None

    def rmse(self, row: str) -> np.ndarray:
        """RMSE (SI) of ``"sse1"``, ``"sse2"`` or ``"sse_contour"``; inf where unstable."""
        v = np.sqrt(self.metrics[METRICS.index(row)] / self.n_samples)
        return np.where(self.status == STATUS_OK, v, np.inf)


def make_plant_block(plant_cls, n_states: int, n_inputs: int):
    """The compiled plant step of one plant class for one block of :data:`LANES` lanes:
    ``plant_block(x_io, uu_io, cc_io, h, substeps)`` advances states ``x_io`` (S, W) in place
    by ``substeps`` RK4 steps (:func:`pamid.sim.rk4.make_rk4`, the replay's integrator) with
    held inputs ``uu_io`` (U, W) and constants ``cc_io`` (K, W). Compiled once for every
    control law (their kernels call it).

    The work arrays are local with constant shapes, so that LLVM sees they do not alias,
    and each stage is one loop over the lanes with the plant's derivative inlined: it
    vectorises.
    """
    S = int(n_states)
    U = int(n_inputs)
    W = LANES
    rk4 = make_rk4(plant_cls.derivative, S)
    prepare = plant_cls.prepare

    @njit(cache=True, nogil=True, fastmath=set(FASTMATH), error_model="numpy")
    def plant_block(x_io, uu_io, cc_io, h, substeps):
        wide_vectors()  # AVX-512 where the CPU has it (same results): this is its own function
        n_c = cc_io.shape[0]
        x = np.empty((S, W))
        uu = np.empty((U, W))
        cc = np.empty((n_c, W))
        for j in range(S):
            for w in range(W):
                x[j, w] = x_io[j, w]
        for j in range(U):
            for w in range(W):
                uu[j, w] = uu_io[j, w]
        for j in range(n_c):
            for w in range(W):
                cc[j, w] = cc_io[j, w]
        for w in range(W):
            prepare(uu, cc, w)
        k = np.zeros((4, S, W))
        xs = np.empty((S, W))
        rk4(x, uu, cc, h, substeps, W, k, xs)
        for j in range(S):
            for w in range(W):
                x_io[j, w] = x[j, w]

    return plant_block


#: the two-axis plant's block step (every control law's kernel calls it)
_plant_block = make_plant_block(TwoAxisPlant, len(TwoAxisPlant.states), len(TwoAxisPlant.inputs))


def _make_kernel(law, key: str):
    """The closed-loop kernel of one law, candidates in blocks of :data:`LANES`.

    Per sample, each lane's sensors and control law run as scalar code (the laws branch);
    the plant's RK4 steps then run vectorised over the block's lanes (:func:`_plant_block`,
    with the replay's integrator :func:`pamid.sim.rk4.make_rk4`). Spare lanes
    of the last block repeat its first candidate and are never read.
    """
    KEY = key
    S = 7
    W = LANES

    @njit(parallel=True, cache=True, nogil=True, fastmath=set(FASTMATH), error_model="numpy")
    def kernel(gains, ref1, ref2, x0, c, ch, g2, ts, substeps, q1, q2, noise, velocity, tau, circ,
               record, metrics, status, traces):
        n = gains.shape[1]
        n_g = gains.shape[0]
        t_len = ref1.shape[0]
        n_c = c.shape[0]
        if len(KEY) == 0:  # pragma: no cover - keys the cache only
            return
        h = ts / substeps
        active = c[ACTIVE] > 0.0
        for b in prange((n + W - 1) // W):
            wide_vectors()  # AVX-512 where the CPU has it (same results)
            o = b * W
            m = min(W, n - o)
            cc = np.empty((n_c, W))  # the plant's constants, the same in every lane
            x = np.empty((S, W))
            for w in range(W):
                for j in range(n_c):
                    cc[j, w] = c[j]
                for j in range(S):
                    x[j, w] = x0[j]
            uu = np.zeros((3, W))
            gs = np.empty((n_g, W))
            for w in range(W):
                for j in range(n_g):
                    gs[j, w] = gains[j, o + w if w < m else o]
            st = np.zeros((8, W))
            st2 = np.zeros((4, W))
            if g2[1] > 0.0:  # bumpless start: the integral holds the initial pressure command
                for w in range(W):
                    st2[0, w] = g2[5] / g2[1]
            acc = np.zeros((8, W))
            prev1 = np.zeros(W)
            alive = np.zeros(W, dtype=np.bool_)
            for w in range(m):
                alive[w] = True
            g = np.empty(n_g)
            stl = np.empty(8)
            st2l = np.empty(4)
            y = np.zeros(5)
            for kk in range(t_len):
                n_alive = 0
                for w in range(m):
                    if not alive[w]:
                        continue
                    i = o + w
                    # true-state metrics at the sample instant
                    e1 = x[0, w] - ref1[kk, 0]
                    e2 = x[4, w] - ref2[kk, 0]
                    acc[0, w] += e1 * e1
                    acc[1, w] = max(acc[1, w], abs(e1))
                    if active:
                        acc[2, w] += e2 * e2
                        acc[3, w] = max(acc[3, w], abs(e2))
                    px = 0.0
                    py = 0.0
                    if circ[0] > 0.0 or record:  # the end point (three libm calls): only when used
                        rho = np.sqrt(max(c[L2] * c[L2] + c[L3] * c[L3] - 2.0 * c[L2] * c[L3] * np.cos(x[4, w]), 0.0))
                        px = rho * np.cos(x[0, w])
                        py = rho * np.sin(x[0, w])
                    if circ[0] > 0.0:
                        ce = abs(np.sqrt((px - circ[1]) ** 2 + (py - circ[2]) ** 2) - circ[3])
                        acc[4, w] += ce * ce
                        acc[5, w] = max(acc[5, w], ce)
                    # sensors
                    m1 = x[0, w] if q1 <= 0.0 else np.round(x[0, w] / q1) * q1
                    m2 = x[4, w] if q2 <= 0.0 else np.round(x[4, w] / q2) * q2
                    if velocity == 1:
                        w1 = (m1 - prev1[w]) / ts if kk > 0 else x[1, w]
                    else:
                        w1 = x[1, w]
                    prev1[w] = m1
                    y[0] = m1
                    y[1] = w1
                    y[2] = x[2, w] + noise[kk, 0]
                    y[3] = x[3, w] + noise[kk, 1]
                    y[4] = m2
                    for j in range(n_g):
                        g[j] = gs[j, w]
                    for j in range(8):
                        stl[j] = st[j, w]
                    raw = law(y, ref1[kk], stl, g, ch, ts)
                    for j in range(8):
                        st[j, w] = stl[j]
                    if not np.isfinite(raw):  # the law cannot act (e.g. p(x) = 0 in its model): a failed run
                        alive[w] = False
                        status[i] = STATUS_UNSTABLE
                        continue
                    ucmd = min(max(raw, -1.0), 1.0)
                    if abs(raw) >= 1.0:
                        acc[7, w] += 1.0
                    acc[6, w] += ucmd * ucmd
                    uu[0, w] = ucmd
                    if active:
                        err2 = (ref2[kk, 0] - m2) * g2[4]
                        for j in range(4):
                            st2l[j] = st2[j, w]
                        uu[1, w] = _pid2(err2, st2l, g2, ts, c[PMAX2] / 1e5) * 1e5  # bar -> Pa (gauge)
                        for j in range(4):
                            st2[j, w] = st2l[j]
                    uu[2, w] = tau[kk]
                    if record:
                        traces[kk, 0, i] = x[0, w]
                        traces[kk, 1, i] = x[4, w]
                        traces[kk, 2, i] = ucmd
                        traces[kk, 3, i] = x[2, w]
                        traces[kk, 4, i] = x[3, w]
                        traces[kk, 5, i] = x[6, w]
                        traces[kk, 6, i] = px
                        traces[kk, 7, i] = py
                    n_alive += 1
                if kk + 1 == t_len or n_alive == 0:
                    break
                _plant_block(x, uu, cc, h, substeps)
                for w in range(m):
                    if alive[w] and not two_axis_check(x, cc, w):
                        alive[w] = False
                        status[o + w] = STATUS_UNSTABLE
            for w in range(m):
                i = o + w
                for r in range(8):
                    metrics[r, i] = acc[r, w]
                if status[i] != STATUS_OK:
                    for r in (0, 1, 2, 3, 4, 5):
                        metrics[r, i] = np.inf

    return kernel


@njit(cache=True, nogil=True)
def _pid2(error, state, g2, ts, p_max_bar):
    """theta2 PID in bar (gauge) per error unit; anti-windup at the regulator's range."""
    return pid_update(error, state, g2[0], g2[1], g2[2], g2[3], 0.0, p_max_bar, ts)


def kernel_for(law):
    """The compiled closed-loop kernel of one control law (cached on disk)."""
    kern = _KERNELS.get(law)
    if kern is None:
        import hashlib
        import inspect

        import pamid.control.laws as laws_mod
        import pamid.models.arm as arm_mod
        import pamid.models.ops as ops_mod
        import pamid.models.raxis as raxis_mod
        import pamid.models.vmath as vmath_mod

        import pamid.sim.rk4 as rk4_mod

        src = "".join(inspect.getsource(m) for m in (laws_mod, arm_mod, raxis_mod, ops_mod, vmath_mod, rk4_mod))
        src += inspect.getsource(_make_kernel)
        try:  # a law defined outside pamid.control.laws: its own source keys the cache too
            src += inspect.getsource(law)
        except (OSError, TypeError):
            src += getattr(law, "__qualname__", repr(law))
        kern = _make_kernel(law, hashlib.sha256(src.encode()).hexdigest()[:16])
        _KERNELS[law] = kern
    return kern


def run_loop(law, gains: np.ndarray, inp: LoopInputs, record: bool = False) -> LoopResult:
    """Simulate every gain set ``gains`` ``(G, N)`` on one scenario.

    Parameters
    ----------
    law : callable
        A control law of :mod:`pamid.control.laws`.
    gains : ndarray, shape (G, N)
        One column per candidate, in the law's gain order and internal units.
    inp : LoopInputs
        The scenario.
    record : bool
        Keep traces (T x 8 x N).
    """
    gains = np.ascontiguousarray(np.atleast_2d(gains), dtype=float)
    n = gains.shape[1]
    t_len = inp.ref1.shape[0]
    noise = np.zeros((t_len, 2)) if inp.pressure_noise is None else np.ascontiguousarray(inp.pressure_noise, float)
    tau = np.zeros(t_len) if inp.tau_load is None else np.ascontiguousarray(inp.tau_load, float)
    circ = np.zeros(5) if inp.circle is None else np.ascontiguousarray(inp.circle, float)
    metrics = np.zeros((len(METRICS), n))
    status = np.zeros(n, dtype=np.int8)
    traces = np.full((t_len, 8, n) if record else (1, 8, 1), np.nan)
    kernel_for(law)(gains, np.ascontiguousarray(inp.ref1, float), np.ascontiguousarray(inp.ref2, float),
                    np.ascontiguousarray(inp.x0, float), np.ascontiguousarray(inp.c_plant, float),
                    np.ascontiguousarray(inp.c_ctrl, float), np.ascontiguousarray(inp.g2, float), float(inp.ts),
                    int(inp.substeps), float(inp.quantum1), float(inp.quantum2), noise, int(inp.velocity), tau, circ,
                    bool(record), metrics, status, traces)
    return LoopResult(metrics=metrics, n_samples=t_len, status=status, traces=traces if record else None)
