"""Dask tasks the cluster cancels (a lost worker, a forgotten key) are submitted again, with
the scattered objective scattered again where it was lost; a failure is not retried."""

from __future__ import annotations

import pytest

from pamid.compute import Cluster


class FutureCancelledError(Exception):
    """Stands in for distributed's exception of that name (matched by name)."""


class _Future:
    def __init__(self, key, status="finished"):
        self.key, self.status = key, status


class _Client:
    """Records submissions; its first ``cancel`` gathers are cancelled, then it runs the tasks."""

    def __init__(self, cancel, error=None):
        self.cancel, self.error, self.submitted, self.scattered = cancel, error, [], 0

    def scheduler_info(self, n_workers=-1):
        return {"workers": {"w0": {}}}  # one worker connected

    def scatter(self, obj, broadcast, hash):
        self.scattered += 1
        return _Future(f"obj-{self.scattered}")

    def submit(self, fn, *args, pure):
        self.submitted.append(args)
        return (fn, args)

    def gather(self, futures):
        if self.error is not None:
            raise self.error
        if self.cancel:
            self.cancel -= 1
            raise FutureCancelledError("cancelled for reason: already forgotten")
        return [fn(*args) for fn, args in futures]


def _cluster(client):
    c = Cluster(workers=1)
    c.client = client
    return c


def _task(objective, x):
    return (objective.key, 2 * x)


def test_cancelled_tasks_are_submitted_again_with_the_objective_scattered_again():
    client = _Client(cancel=2)
    c = _cluster(client)
    obj = c.scatter(object())
    obj.status = "lost"  # the cluster lost every copy of it
    out = c._tasks(_task, obj, [(1,), (2,), (3,)])
    assert [v for _, v in out] == [2, 4, 6]
    assert len(client.submitted) == 9  # three attempts of three tasks
    assert client.scattered == 2  # scattered again once, then kept while it is held
    assert {k for k, _ in out} == {"obj-2"}


def test_a_task_that_fails_is_not_submitted_again_and_cancelling_has_a_limit():
    client = _Client(cancel=0, error=ValueError("bad"))
    c = _cluster(client)
    with pytest.raises(ValueError):
        c._tasks(_task, c.scatter(object()), [(1,)])
    assert len(client.submitted) == 1
    client = _Client(cancel=100)
    c = _cluster(client)
    with pytest.raises(FutureCancelledError):
        c._tasks(_task, c.scatter(object()), [(1,)])
    assert len(client.submitted) == 4  # the first try and three more
