"""The threads of the compiled simulators (pamid.sim.parallel)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from pamid.sim.parallel import run_tasks


@pytest.mark.parametrize("n_tasks, threads", [(0, 2), (1, 4), (5, 1), (7, 2), (3, 8), (40, 3)])
def test_every_task_runs_once(n_tasks, threads):
    calls: list[tuple[int, int, str]] = []
    lock = threading.Lock()

    def call(first, last):
        with lock:
            calls.append((first, last, threading.current_thread().name))

    run_tasks(call, n_tasks, threads)
    done = sorted(b for first, last, _ in calls for b in range(first, last))
    assert done == list(range(n_tasks))
    if min(threads, n_tasks) == 1:  # one call, in the caller's thread
        assert calls == [(0, n_tasks, threading.current_thread().name)]
    elif n_tasks:
        assert all(last == first + 1 for first, last, _ in calls)
        assert len({name for *_, name in calls}) <= min(threads, n_tasks)


def test_the_first_error_is_raised_and_no_task_is_taken_after_it():
    taken = []

    def call(first, last):
        taken.append(first)
        if first == 2:
            raise ValueError("task 2")

    with pytest.raises(ValueError, match="task 2"):
        run_tasks(call, 1000, 2)
    assert len(taken) < 10


def test_the_tasks_run_at_once_on_threads():
    """Two tasks that each wait for the other finish only if they run at the same time."""
    barrier = threading.Barrier(2, timeout=10)
    run_tasks(lambda first, last: barrier.wait(), 2, 2)


def test_the_replay_gives_the_same_numbers_on_one_two_and_three_threads(sample_problem):
    import numba

    from pamid.models.arm import ARM_PARAMS
    from pamid.sim.replay import replay

    p = sample_problem
    e = p.experiments[0]
    n = 150
    rng = np.random.default_rng(5)
    vals = np.clip(
        ARM_PARAMS.defaults * (1 + 0.05 * rng.standard_normal((n, len(ARM_PARAMS)))), ARM_PARAMS.lower, ARM_PARAMS.upper
    )
    vals[::7, ARM_PARAMS.index("J_S")] = 1e-6  # unstable ones among them
    c, valid = p.model.pack(ARM_PARAMS.to_si(vals))
    x0 = p._initial_states(e, c)
    before = numba.get_num_threads()
    runs = []
    try:
        for threads in (1, 2, 3):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            r = replay(p.model, c, valid, x0, e.inputs[:400], e.dt, 2, e.measured[:400])
            runs.append((r.sse, r.status))
    finally:
        numba.set_num_threads(before)
    assert np.sum(runs[0][1] != 0) >= 10
    for sse, status in runs[1:]:
        assert np.array_equal(sse, runs[0][0]) and np.array_equal(status, runs[0][1])
