"""Classical RK4 over a block of lanes: the one integrator of every compiled simulator.

A model's kernels are written in *lane form* (:mod:`pamid.models.base`): its derivative
``derivative(x, u, c, dx, w)`` reads lane ``w`` of a state block ``x`` ``(S, W)``, held
inputs ``u`` ``(U, W)`` and constants ``c`` ``(K, W)`` and writes lane ``w`` of ``dx``.
:func:`make_rk4` builds, once per model class, the function that advances the first ``n``
lanes of a block by ``substeps`` RK4 steps of ``h`` seconds. Each stage is one loop over
the lanes with the derivative inlined, the form LLVM turns into SIMD code. The open-loop
replay (:mod:`pamid.sim.replay`) and the closed loop (:mod:`pamid.control.loop`) both call
it; nothing else integrates a model in compiled code.

Per lane the arithmetic does not depend on the lane's position or the block's width (no
reductions across lanes), so a candidate's numbers are the same in every layout.
"""

from __future__ import annotations

from pamid.models.ops import inlined

__all__ = ["make_rk4", "rk4_numpy"]


def make_rk4(derivative, n_states: int, dtype=None):
    """The block RK4 step of one model (inlined into the compiled caller).

    Parameters
    ----------
    derivative : function
        The model's lane-form derivative ``derivative(x, u, c, dx, w)`` (SI units).
    n_states : int
        Number of states ``S``.
    dtype : numpy float type, optional
        The type of the step's own constants (``0.5``, ``2``, ``6``): ``numpy.float32`` for
        a single-precision kernel (:mod:`pamid.sim.single`); default Python floats
        (float64).

    Returns
    -------
    function
        ``rk4(x, u, c, h, substeps, n, k, xs)``: advances lanes ``[0, n)`` of ``x`` ``(S, W)``
        in place by ``substeps`` steps of ``h`` (s), inputs ``u`` ``(U, W)`` held, constants
        ``c`` ``(K, W)``; ``k`` ``(4, S, W)`` and ``xs`` ``(S, W)`` are work arrays. ``k[3]``
        must hold finite numbers on entry (zeros for a fresh lane): the first stage
        evaluates at ``x + 0 * k[3]``, which keeps the stage loop uniform.
    """
    S = int(n_states)
    cast = float if dtype is None else dtype
    ZERO, HALF, TWO, SIX = cast(0.0), cast(0.5), cast(2.0), cast(6.0)

    @inlined
    def rk4(x, u, c, h, substeps, n, k, xs):  # pragma: no cover - compiled
        for _ in range(substeps):
            for st in range(4):
                # stage st at xs = x + f k[st - 1] (f = 0 first); the derivative loop reads
                # xs, not k, so LLVM needs no aliasing checks to vectorise it
                f = ZERO if st == 0 else (HALF * h if st < 3 else h)
                p = st - 1 if st > 0 else 3
                for j in range(S):
                    for w in range(n):
                        xs[j, w] = x[j, w] + f * k[p, j, w]
                dx = k[st]
                for w in range(n):
                    derivative(xs, u, c, dx, w)
            for j in range(S):
                for w in range(n):
                    x[j, w] += (h / SIX) * (k[0, j, w] + TWO * k[1, j, w] + TWO * k[2, j, w] + k[3, j, w])

    return rk4


def rk4_numpy(derivative, x, u, c, h, substeps):
    """The same RK4 on whole population rows (the numpy backend).

    ``x`` ``(S, N)``, ``u`` ``(U, N)``, ``c`` ``(K, N)``; the derivative is called once per
    stage with ``w = slice(None)``, so every ``x[j, w]`` is a row over the population.
    Returns the new state (a new array).
    """
    import numpy as np

    every = slice(None)
    k = np.zeros((4,) + x.shape)
    for _ in range(substeps):
        for st in range(4):
            xs = x if st == 0 else x + (0.5 * h if st < 3 else h) * k[st - 1]
            derivative(xs, u, c, k[st], every)
        x = x + (h / 6.0) * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
    return x
