"""The threads of the compiled simulators: a kernel's independent tasks run on Python threads.

The replay kernel (:mod:`pamid.sim.replay`) and the closed loop (:mod:`pamid.control.loop`)
split their candidates into tasks that share nothing (queues of candidates, blocks of lanes)
and take the range of tasks ``[first, last)`` to run as their last two arguments. They are
compiled with ``nogil=True`` and without numba's ``parallel=True``: :func:`run_tasks` runs
the tasks on threads that each call the kernel on one task at a time, the next free task
first. A candidate's numbers do not depend on which thread or task ran it (a task's
arithmetic is its own), so the results are the same on any number of threads.

``parallel=True`` would run the same loop through numba's parfor pipeline and threading
layer, which types and lowers the loop's body a second time as a gufunc: compiling the
closed loop's kernels took twice as long that way (docs/performance.md, "Compile time").
The gufunc's one advantage, that numba tells LLVM its array arguments do not alias (so that
loads are kept in registers across stores), the kernels get from :class:`NoAliasCompiler`;
the one array another thread writes while a kernel runs, the ``halt`` flag, is read with
:func:`halted` (an atomic load, never hoisted out of a loop).
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable

from numba import types
from numba.core.compiler import CompilerBase, DefaultPassBuilder
from numba.extending import intrinsic

__all__ = ["run_tasks", "NoAliasCompiler", "halted"]


class NoAliasCompiler(CompilerBase):
    """numba's nopython pipeline with the ``noalias`` flag set: the compiled function's array
    arguments are marked ``noalias`` for LLVM, as numba marks a ``prange`` body's (it then
    keeps a loaded value in a register across the stores to other arrays). Valid where no two
    array arguments share memory and nothing else writes an argument's elements that the
    function reads while it runs, except through :func:`halted`. Pass it as ``njit``'s
    ``pipeline_class``."""

    def define_pipelines(self):
        self.state.flags.noalias = True
        return [DefaultPassBuilder.define_nopython_pipeline(self.state)]


@intrinsic
def halted(typingctx, flag):
    """In a compiled kernel: ``flag[0] != 0``, read with an atomic (monotonic) load, so that
    LLVM reads it each time (a signal handler's thread sets it while the kernel runs)."""
    if not (isinstance(flag, types.Array) and flag.ndim == 1 and flag.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):  # pragma: no cover - compiled
        ary = context.make_array(flag)(context, builder, args[0])
        value = builder.load_atomic(ary.data, "monotonic", 8)
        return builder.icmp_signed("!=", value, context.get_constant(types.int64, 0))

    return types.boolean(flag), codegen


def run_tasks(call: Callable[[int, int], object], n_tasks: int, threads: int) -> None:
    """Run ``call(first, last)`` over the tasks ``[0, n_tasks)`` on at most ``threads``
    threads (the calling thread is one of them).

    With one thread, or one task, ``call(0, n_tasks)`` runs once in the calling thread.
    Otherwise each thread takes the next task not yet taken and calls ``call(b, b + 1)``
    until none is left. The first exception raised by a call is raised here once every
    thread has stopped (the other threads take no new task after it).

    Parameters
    ----------
    call : callable
        ``call(first, last)``: runs tasks ``first`` to ``last - 1``; a compiled kernel with
        ``nogil=True`` runs on several threads at once.
    n_tasks : int
        The number of tasks.
    threads : int
        The most threads to use (``numba.get_num_threads()`` of the caller, for the kernels).
    """
    n_threads = max(1, min(int(threads), int(n_tasks)))
    if n_threads == 1:
        if n_tasks > 0:
            call(0, int(n_tasks))
        return
    counter = itertools.count()  # next() is atomic under the GIL
    errors: list[BaseException] = []

    def worker() -> None:
        try:
            while not errors:
                b = next(counter)
                if b >= n_tasks:
                    return
                call(b, b + 1)
        except BaseException as exc:  # noqa: BLE001 - raised in the caller's thread below
            errors.append(exc)

    helpers = [threading.Thread(target=worker, name="pamid-sim", daemon=True) for _ in range(n_threads - 1)]
    for t in helpers:
        t.start()
    worker()
    for t in helpers:
        t.join()
    if errors:
        raise errors[0]
