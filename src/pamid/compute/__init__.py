"""Running a search on a Dask cluster (:mod:`dask.distributed`).

:class:`Cluster` opens a client on a running scheduler (``compute.scheduler``) or on a local
cluster that it starts and closes (``compute.workers``). The objective (the problem with its
logs) goes to every worker once (:meth:`distributed.Client.scatter` with ``broadcast``); then

- an island run sends one task per island and boundary (:meth:`Cluster.island_executor`),
- a run with one population splits each generation's batch into one chunk per worker
  (:meth:`Cluster.chunk_evaluator`),
- the polish of several starts sends one task per start (:meth:`Cluster.polisher`).

Tasks are pure functions of their inputs and gathered in submission order, so the result
is the one of the run in this process, bit for bit, whatever the number of workers and the
order in which tasks finish; a task whose worker dies is run again elsewhere by Dask.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from pamid.errors import ComputeError

_log = logging.getLogger(__name__)

__all__ = ["Cluster", "open_cluster"]


#: times a batch of cancelled tasks is submitted again
_RETRIES = 3


def _cancelled(exc: BaseException) -> bool:
    """Whether ``exc`` is Dask's word that a task was cancelled (not that it failed)."""
    import asyncio
    import concurrent.futures

    return isinstance(exc, (concurrent.futures.CancelledError, asyncio.CancelledError)) or (
        type(exc).__name__ == "FutureCancelledError"
    )


def _advance_task(objective, options, dim, fixed, group, generations, threads):
    from pamid.ga.islands import advance

    return advance(objective.evaluate, options, dim, fixed, group, generations, threads=threads)


def _evaluate_task(objective, genomes, cutoff, threads):
    import numba

    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    if cutoff is None:
        return objective.evaluate(genomes)
    return objective.evaluate(genomes, cutoff=cutoff)


def _polish_task(objective, x0, fixed, method, maxiter, loss, threads, seed, sigma0=None):
    import numba

    from pamid.ga.polish import polish

    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    return polish(
        objective.evaluate, x0, fixed=dict(fixed), method=method, maxiter=maxiter, loss=loss, seed=seed, sigma0=sigma0
    )


def _by_value(obj: Any) -> None:
    """Let cloudpickle send the code of a model loaded from a user's file (a module the
    workers cannot import) by value."""
    import cloudpickle

    model = getattr(obj, "model", None)
    for cls in (type(model), type(obj)) if model is not None else (type(obj),):
        mod = sys.modules.get(cls.__module__)
        if mod is not None and not cls.__module__.startswith(("pamid.", "builtins")) and cls.__module__ != "pamid":
            with contextlib.suppress(ValueError):
                cloudpickle.register_pickle_by_value(mod)


class Cluster:
    """A Dask client for one search (a context manager).

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://HOST:8786``).
    workers : int, optional
        Start a :class:`distributed.LocalCluster` of this many single-threaded worker
        processes on 127.0.0.1 instead (closed on exit).
    threads_per_worker : int
        numba threads each task uses.
    connect_timeout_s : float
        How long to wait for the scheduler (s).
    """

    def __init__(
        self,
        scheduler: str | None = None,
        workers: int | None = None,
        threads_per_worker: int = 1,
        connect_timeout_s: float = 20.0,
    ) -> None:
        if (scheduler is None) == (workers is None):
            raise ComputeError("give either a scheduler address or a number of workers", where="compute")
        self.scheduler, self.workers = scheduler, workers
        self.threads = int(threads_per_worker)
        self.timeout = float(connect_timeout_s)
        # distributed's Client and LocalCluster (imported when entered)
        self.client: Any = None
        self._local: Any = None
        self._scattered: dict[str, tuple[Any, Any]] = {}  # key -> (the object, its current future)

    def __enter__(self) -> Cluster:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - a dependency
            raise ComputeError(
                f"dask.distributed is not installed ({exc})", where="compute", hint="pip install distributed"
            ) from None
        for name in (
            "distributed",
            "distributed.nanny",
            "distributed.scheduler",
            "distributed.worker",
            "distributed.core",
            "distributed.comm",
        ):
            logging.getLogger(name).setLevel(logging.CRITICAL)
        try:
            if self.workers is not None:
                self._local = LocalCluster(
                    n_workers=self.workers,
                    threads_per_worker=1,
                    processes=True,
                    host="127.0.0.1",
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                )
                self.client = Client(self._local, timeout=self.timeout)
            else:
                self.client = Client(self.scheduler, timeout=self.timeout)
        except (OSError, TimeoutError) as exc:
            self.close()
            where = self.scheduler or f"a local cluster of {self.workers} workers"
            raise ComputeError(
                f"cannot reach the Dask scheduler: {' '.join(str(exc).split()) or type(exc).__name__}",
                where=f"compute.scheduler {where}" if self.scheduler else "compute.workers",
                hint="start one with `dask scheduler` and `dask worker ADDRESS`, or check the address and port",
            ) from None
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and, if it started one, the local cluster."""
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close()
        with contextlib.suppress(Exception):
            if self._local is not None:
                self._local.close()
        self.client = self._local = None

    # ------------------------------------------------------------------ the search's pieces
    def n_workers(self) -> int:
        """Workers connected now (at least 1: a run waits for one)."""
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def scatter(self, objective: Any):
        """Send ``objective`` (an object with ``evaluate``) to every worker once; returns its future."""
        _by_value(objective)
        future = self.client.scatter(objective, broadcast=True, hash=False)
        self._scattered[str(future.key)] = (objective, future)
        return future

    def _live(self, objective):
        """The scattered ``objective``'s future, scattered again if the cluster lost it."""
        obj, future = self._scattered.get(str(getattr(objective, "key", "")), (None, objective))
        if obj is not None and future.status != "finished":
            future = self.client.scatter(obj, broadcast=True, hash=False)
            self._scattered[str(objective.key)] = (obj, future)
        return future

    def _tasks(self, fn, objective, argsets: Sequence[tuple]) -> list:
        """``fn(objective, *args)`` for each ``args``, one task each; their results in order.

        Tasks that the cluster cancelled (a worker lost while the scheduler forgot them or the
        scattered objective) are submitted again, the objective scattered again where it was
        lost; a task's result depends only on its arguments, so the results are the same."""
        for attempt in range(_RETRIES + 1):
            live = self._live(objective)
            futures = [self.client.submit(fn, live, *args, pure=False) for args in argsets]
            try:
                return self._gather(futures)
            except Exception as exc:
                if not _cancelled(exc) or attempt == _RETRIES:
                    raise
                _log.info("Dask tasks were cancelled (%s); submitting them again", exc)
        raise AssertionError("unreachable")  # pragma: no cover

    def _gather(self, futures):
        try:
            return self.client.gather(futures)
        except Exception as exc:  # a task that failed on every worker it was tried on
            from distributed import KilledWorker

            if isinstance(exc, KilledWorker):
                raise ComputeError(
                    f"the Dask workers died running a task ({exc})",
                    where="compute",
                    hint="check the workers' memory and logs",
                ) from None
            raise

    def island_executor(self, objective, options, dim: int, fixed: Mapping[int, float]) -> Callable:
        """An executor for :class:`~pamid.ga.islands.IslandSearch`: one task per island."""

        def run(groups: Sequence[Sequence], generations: int) -> list[list]:
            args = [(options, dim, dict(fixed), [isl], generations, self.threads) for g in groups for isl in g]
            flat = self._tasks(_advance_task, objective, args)
            out, k = [], 0
            for g in groups:
                out.append([p for r in flat[k : k + len(g)] for p in r])
                k += len(g)
            return out

        return run

    def chunk_evaluator(self, objective, takes_cutoff: bool) -> Callable:
        """``evaluate(genomes[, cutoff])`` that splits a batch into one chunk per worker."""

        def evaluate(genomes: np.ndarray, cutoff=None) -> np.ndarray:
            n = genomes.shape[0]
            k = max(1, min(n, self.n_workers()))
            edges = [n * i // k for i in range(k + 1)]
            cut = None if cutoff is None else np.broadcast_to(np.asarray(cutoff, dtype=float), (n,))
            args = [
                (genomes[a:b], None if cut is None else np.array(cut[a:b]), self.threads)
                for a, b in itertools.pairwise(edges)
                if b > a
            ]
            return np.concatenate([np.asarray(r, dtype=float) for r in self._tasks(_evaluate_task, objective, args)])

        if takes_cutoff:
            return evaluate
        return lambda genomes: evaluate(genomes)

    def polisher(self, objective, fixed, method, maxiter, loss, sigma0=None) -> Callable:
        """``polisher(starts, seeds) -> [PolishResult]``: one task per start."""

        def run(starts: np.ndarray, seeds: Sequence[int]) -> list:
            args = [
                (np.asarray(x0), dict(fixed), method, maxiter, loss, self.threads, int(sd), sigma0)
                for x0, sd in zip(starts, seeds, strict=True)
            ]
            return self._tasks(_polish_task, objective, args)

        return run


def open_cluster(compute) -> Cluster | contextlib.nullcontext:
    """A :class:`Cluster` for a config's ``compute`` section, or a null context for None."""
    if compute is None:
        return contextlib.nullcontext(None)
    return Cluster(
        scheduler=compute.scheduler,
        workers=compute.workers,
        threads_per_worker=compute.threads_per_worker,
        connect_timeout_s=compute.connect_timeout_s,
    )
