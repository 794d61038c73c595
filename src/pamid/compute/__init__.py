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

from pamid.errors import ComputeError, shown

_log = logging.getLogger(__name__)

__all__ = ["Cluster", "check_scheduler", "open_cluster"]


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
    residuals = getattr(objective, "residual_function", None) if method == "least-squares" else None
    return polish(
        objective.evaluate,
        x0,
        fixed=dict(fixed),
        method=method,
        maxiter=maxiter,
        loss=loss,
        seed=seed,
        sigma0=sigma0,
        residuals=residuals,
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


def _said(exc: BaseException) -> str:
    """An exception's message on one line (its type when it has none)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def _no_answer(address: str, timeout: float) -> ComputeError:
    return ComputeError(
        f"the Dask scheduler did not answer within {timeout:g} s (compute.connect_timeout_s): the server "
        "accepted the connection but sent no Dask handshake",
        where=f"compute.scheduler {address}",
        hint="check that the address is a `dask scheduler`'s (its port, default 8786), or raise "
        "compute.connect_timeout_s for a slow network",
    )


def _no_worker(where: str, address: str | None, timeout: float, lost: bool) -> ComputeError:
    what = (
        f"the Dask cluster lost every worker and none came back within {timeout:g} s (compute.worker_timeout_s)"
        if lost
        else f"the Dask scheduler has no worker: none connected within {timeout:g} s (compute.worker_timeout_s)"
    )
    start = f"`dask worker {address}`" if address else "the workers"
    hint = f"start workers with {start}, or raise compute.worker_timeout_s for slow-starting workers"
    if lost:
        hint += "; pamid identify --resume OUT continues the run from its last checkpoint"
    return ComputeError(what, where=where, hint=hint)


def _probe(address: str, timeout: float, security=None) -> dict:
    """The identity of the Dask scheduler at ``address``, asked over one connection (the
    Dask handshake, then the ``identity`` call) that must end within ``timeout`` seconds.

    Raises
    ------
    ComputeError
        The server cannot be reached, does not answer in time, or answers something that is
        not a Dask scheduler's handshake and identity (garbage, HTTP, a frame too large).
    """
    import asyncio
    import time

    from distributed.comm import connect

    t0, limit = time.monotonic(), timeout
    _reach(address, limit)
    timeout = max(0.5, limit - (time.monotonic() - t0))  # what is left for the handshake
    args = security.get_connection_args("client") if security is not None else {}

    async def ask() -> Any:
        comm = await connect(address, timeout=timeout, **args)
        try:
            await comm.write({"op": "identity", "n_workers": -1, "reply": True})
            return await comm.read()
        finally:
            comm.abort()

    async def bounded() -> Any:
        return await asyncio.wait_for(ask(), timeout)

    where = f"compute.scheduler {address}"
    try:
        answer = _in_thread(lambda: asyncio.run(bounded()), timeout + 2.0)
    except (TimeoutError, asyncio.TimeoutError):
        raise _no_answer(address, limit) from None
    except OSError as exc:
        text = _said(exc)
        if "Timed out" in text or "refused" in text.lower() or isinstance(exc, ConnectionRefusedError):
            raise ComputeError(
                f"cannot reach the Dask scheduler: {text}",
                where=where,
                hint="start one with `dask scheduler` and `dask worker ADDRESS`, or check the address and port",
            ) from None
        raise _not_a_scheduler(address, exc) from None
    except Exception as exc:  # garbage, HTTP, a frame of 2**62 bytes: the server is not a scheduler
        raise _not_a_scheduler(address, exc) from None
    if not isinstance(answer, dict) or answer.get("type") != "Scheduler":
        raise ComputeError(
            f"the server is not a Dask scheduler: it answered {shown(answer)} to the identity call",
            where=where,
            hint="give the address of a `dask scheduler` (its port, default 8786)",
        )
    return answer


def _reach(address: str, timeout: float) -> None:
    """Open (and close) a TCP connection to ``address``, trying again while it is refused (a
    scheduler that is starting) for up to ``timeout`` seconds.

    Raises
    ------
    ComputeError
        The host name does not resolve, nothing accepts connections on the port within
        ``timeout``, or the connection fails otherwise.
    """
    import socket
    import time

    rest = address.partition("://")[2]
    host, _, port = rest.rpartition(":")
    host = host.removeprefix("[").removesuffix("]")
    where = f"compute.scheduler {address}"
    hint = "start one with `dask scheduler` and `dask worker ADDRESS`, or check the address and port"
    deadline = time.monotonic() + timeout
    while True:
        try:
            socket.create_connection((host, int(port)), timeout=max(0.1, deadline - time.monotonic())).close()
            return
        except socket.gaierror as exc:
            raise ComputeError(
                f"cannot reach the Dask scheduler: the host name does not resolve ({exc.strerror or exc})",
                where=where,
                hint="check the host name, or give the scheduler's IP address",
            ) from None
        except ConnectionRefusedError:
            if time.monotonic() >= deadline:
                raise ComputeError(
                    f"cannot reach the Dask scheduler: nothing accepts connections on port {port} of {host} "
                    f"(refused for {timeout:g} s, compute.connect_timeout_s)",
                    where=where,
                    hint=hint,
                ) from None
            time.sleep(0.2)
        except TimeoutError:
            raise ComputeError(
                f"cannot reach the Dask scheduler: no answer to the connection within {timeout:g} s "
                "(compute.connect_timeout_s)",
                where=where,
                hint=hint + " (a firewall may drop the connection)",
            ) from None
        except OSError as exc:
            raise ComputeError(f"cannot reach the Dask scheduler: {_said(exc)}", where=where, hint=hint) from None


#: open files a local cluster needs: this process's, and each worker's sockets and pipes
FILES_BASE, FILES_PER_WORKER = 64, 32


def _enough_files(workers: int) -> None:
    """Raise the open-file limit (``ulimit -n``) to what a local cluster of ``workers`` needs,
    up to the hard limit; a :class:`ComputeError` where the hard limit is below it."""
    try:
        import resource
    except ImportError:  # pragma: no cover - Windows
        return
    need = FILES_BASE + FILES_PER_WORKER * int(workers)
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY or soft >= need:
        return
    if hard == resource.RLIM_INFINITY or hard >= need:
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_NOFILE, (need, hard))
            return
    raise ComputeError(
        f"the open-file limit (ulimit -n) is {soft}, below the {need} that a local Dask cluster of "
        f"{workers} worker(s) needs (its sockets and pipes)",
        where="compute.workers",
        hint=f"raise it (ulimit -n {max(need, 1024)}) or run without --workers",
    )


def _in_thread(fn: Callable[[], Any], timeout: float) -> Any:
    """``fn()`` run in a daemon thread (its own event loop, whatever runs in this one); a
    :class:`TimeoutError` if it has not returned within ``timeout`` seconds."""
    import threading

    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed to the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=run, name="pamid-dask-probe", daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        raise TimeoutError(f"no answer within {timeout:g} s")
    if "error" in box:
        raise box["error"]
    return box.get("value")


def _security(tls):
    """distributed's :class:`~distributed.Security` for ``(ca_file, cert, key)``, or None."""
    if tls is None:
        return None
    from distributed import Security

    ca, cert, key = (None if p is None else str(p) for p in tls)
    return Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key, require_encryption=True)


def _tls_of(compute) -> tuple[Any, Any, Any] | None:
    return None if compute.tls is None else (compute.tls.ca_file, compute.tls.cert, compute.tls.key)


def check_scheduler(compute) -> None:
    """Check the scheduler of a config's ``compute`` section before a run reads its logs: it
    answers as a Dask scheduler within ``connect_timeout_s`` and has a worker within
    ``worker_timeout_s``. Nothing for a local cluster or no section.

    Parameters
    ----------
    compute : ComputeConfig or None
        The config's ``compute`` section.

    Raises
    ------
    ComputeError
        One line: the scheduler cannot be reached, is not a Dask scheduler, does not answer
        in time, or has no worker.
    """
    import time

    if compute is None or compute.scheduler is None:
        return
    security = _security(_tls_of(compute))
    deadline = time.monotonic() + compute.worker_timeout_s
    where = f"compute.scheduler {compute.scheduler}"
    while True:
        answer = _probe(compute.scheduler, compute.connect_timeout_s, security)
        if answer.get("workers"):
            return
        if time.monotonic() > deadline:
            raise _no_worker(where, compute.scheduler, compute.worker_timeout_s, lost=False)
        time.sleep(min(0.5, compute.worker_timeout_s / 4))


def _not_a_scheduler(address: str, exc: BaseException) -> ComputeError:
    return ComputeError(
        f"the server does not answer as a Dask scheduler: {type(exc).__name__}: {_said(exc)}",
        where=f"compute.scheduler {address}",
        hint="give the address of a `dask scheduler`, with the scheme it was started with (tcp://, or tls:// "
        "and compute.tls) and its port (default 8786)",
    )


class Cluster:
    """A Dask client for one search (a context manager).

    Entering it connects: to a scheduler, the connection and the Dask handshake must end
    within ``connect_timeout_s`` (a server that accepts and never answers, or that answers
    something other than a Dask scheduler, is a :class:`~pamid.errors.ComputeError`); then at
    least one worker must be connected within ``worker_timeout_s``. A run that loses every
    worker waits ``worker_timeout_s`` for one to come back, then stops with a
    :class:`~pamid.errors.ComputeError`.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://HOST:8786``, ``tls://HOST:8786``).
    workers : int, optional
        Start a :class:`distributed.LocalCluster` of this many single-threaded worker
        processes on 127.0.0.1 instead (closed on exit).
    threads_per_worker : int
        numba threads each task uses.
    connect_timeout_s : float
        How long the scheduler has to answer: connection and handshake together (s).
    worker_timeout_s : float
        How long to wait for a worker, at the start and after losing every worker (s).
    tls : tuple of paths, optional
        ``(ca_file, cert, key)`` of a ``tls://`` scheduler (``key`` may be None).
    """

    def __init__(
        self,
        scheduler: str | None = None,
        workers: int | None = None,
        threads_per_worker: int = 1,
        connect_timeout_s: float = 20.0,
        worker_timeout_s: float = 60.0,
        tls: tuple[Any, Any, Any] | None = None,
    ) -> None:
        if (scheduler is None) == (workers is None):
            raise ComputeError("give either a scheduler address or a number of workers", where="compute")
        self.scheduler, self.workers = scheduler, workers
        self.threads = int(threads_per_worker)
        self.timeout = float(connect_timeout_s)
        self.worker_timeout = float(worker_timeout_s)
        self.tls = tls
        # distributed's Client and LocalCluster (imported when entered)
        self.client: Any = None
        self._local: Any = None
        self._scattered: dict[str, tuple[Any, Any]] = {}  # key -> (the object, its current future)

    @property
    def _where(self) -> str:
        return f"compute.scheduler {self.scheduler}" if self.scheduler else "compute.workers"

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
            "distributed.client",
        ):
            logging.getLogger(name).setLevel(logging.CRITICAL)
        try:
            if self.workers is not None:
                _enough_files(self.workers)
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
                self.client = self._connect(Client)
        except ComputeError:
            self.close()
            raise
        except (RuntimeError, OSError, TimeoutError) as exc:
            self.close()
            if self.workers is not None:
                raise ComputeError(
                    f"the local Dask cluster of {self.workers} worker(s) did not start: {_said(exc)}",
                    where="compute.workers",
                    hint="check the open-file limit (ulimit -n) and the memory, or run without --workers",
                ) from None
            if isinstance(exc, RuntimeError):
                raise
            raise ComputeError(
                f"cannot reach the Dask scheduler: {_said(exc)}",
                where=self._where,
                hint="start one with `dask scheduler` and `dask worker ADDRESS`, or check the address and port",
            ) from None
        try:
            self._wait_for_workers(lost=False)
        except BaseException:
            self.close()
            raise
        return self

    def _connect(self, client_type):
        """A client of ``self.scheduler``, the scheduler's answer checked first; the whole of
        it (connection, handshake, the client's registration) bounded by ``self.timeout``."""
        import threading
        import time

        security = _security(self.tls)
        address = str(self.scheduler)  # set: a client is opened only on a running scheduler
        deadline = time.monotonic() + self.timeout
        box: dict[str, Any] = {}
        abandoned = threading.Event()

        def connect() -> None:
            try:
                _probe(address, self.timeout, security)
                left = max(0.5, deadline - time.monotonic())
                client = client_type(address, timeout=left, security=security)
                if abandoned.is_set():  # too late: the caller has given up on it
                    with contextlib.suppress(Exception):
                        client.close()
                else:
                    box["client"] = client
            except BaseException as exc:  # handed to the caller's thread
                box["error"] = exc

        thread = threading.Thread(target=connect, name="pamid-dask-connect", daemon=True)
        thread.start()
        thread.join(self.timeout + 2.0)
        if thread.is_alive():
            abandoned.set()
            raise _no_answer(address, self.timeout)
        if "error" in box:
            raise box["error"]
        return box["client"]

    def _count_workers(self) -> int:
        """Workers connected now (0 when the scheduler cannot say)."""
        try:
            return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))
        except Exception:
            return 0

    def _wait_for_workers(self, lost: bool) -> None:
        """Return once a worker is connected; a :class:`ComputeError` after ``worker_timeout_s``."""
        if self._count_workers() > 0:
            return
        try:
            self.client.wait_for_workers(1, timeout=self.worker_timeout)
        except (TimeoutError, OSError):
            raise _no_worker(self._where, self.scheduler, self.worker_timeout, lost) from None

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and, if it started one, the local cluster."""
        with contextlib.suppress(Exception):
            if self.client is not None:
                self.client.close(timeout=min(self.timeout, 10.0))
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
        future = self._scatter(objective, lost=False)
        self._scattered[str(future.key)] = (objective, future)
        return future

    def _scatter(self, obj: Any, lost: bool):
        """``obj`` scattered to every worker, once one is connected (see :meth:`_wait_for_workers`)."""
        self._wait_for_workers(lost)
        try:
            return self.client.scatter(obj, broadcast=True, hash=False)
        except TimeoutError:  # the last worker left between the check and the scatter
            self._wait_for_workers(lost=True)
            return self.client.scatter(obj, broadcast=True, hash=False)

    def _live(self, objective):
        """The scattered ``objective``'s future, scattered again if the cluster lost it."""
        obj, future = self._scattered.get(str(getattr(objective, "key", "")), (None, objective))
        if obj is not None and future.status != "finished":
            future = self._scatter(obj, lost=True)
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

    def _await(self, futures) -> None:
        """Return when every one of ``futures`` is done (finished, failed or cancelled); a
        :class:`ComputeError` once the cluster has had no worker for ``worker_timeout_s``."""
        import time

        from distributed import wait

        poll = min(2.0, max(0.1, self.worker_timeout / 4))
        alone_since = None
        while True:
            try:
                wait(futures, timeout=poll)
                return
            except TimeoutError:
                pass
            except Exception:  # cancelled tasks: gather says what happened
                return
            if self._count_workers() > 0:
                alone_since = None
            elif alone_since is None:
                alone_since = time.monotonic()
            elif time.monotonic() - alone_since > self.worker_timeout:
                raise _no_worker(self._where, self.scheduler, self.worker_timeout, lost=True)

    def _gather(self, futures):
        self._await(futures)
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

    def executor(self, searched, polished, optimizer, dim, fixed, polish, *, screening=None, takes_cutoff=False):
        """The :class:`~pamid.ga.search.Executor` of a search on this cluster: ``searched`` (and
        ``polished`` where the polish's objective differs, and ``screening``) sent to every
        worker once; the islands one task per island and their restarts spread over the
        workers, a population's batches one chunk per worker, the archive's polishes one task
        per start."""
        from pamid.ga.search import Executor

        screen = None
        if screening is not None:
            screen = self.chunk_evaluator(self.scatter(screening), takes_cutoff=takes_cutoff)
        objective = self.scatter(searched)
        evaluate = islands = batch = polisher = None
        if optimizer.method == "islands":
            islands = self.island_executor(objective, optimizer.options, dim, fixed)
            batch = self.chunk_evaluator(objective, takes_cutoff=takes_cutoff)
        else:
            evaluate = self.chunk_evaluator(objective, takes_cutoff=takes_cutoff)
        if polish is not None:
            polisher = self.polisher(
                objective if searched is polished else self.scatter(polished),
                fixed,
                polish.method,
                polish.maxiter,
                polish.loss,
                polish.sigma0,
            )
        return Executor(evaluate=evaluate, islands=islands, batch=batch, polish=polisher, screen=screen)


def open_cluster(compute) -> Cluster | contextlib.nullcontext:
    """A :class:`Cluster` for a config's ``compute`` section, or a null context for None."""
    if compute is None:
        return contextlib.nullcontext(None)
    return Cluster(
        scheduler=compute.scheduler,
        workers=compute.workers,
        threads_per_worker=compute.threads_per_worker,
        connect_timeout_s=compute.connect_timeout_s,
        worker_timeout_s=compute.worker_timeout_s,
        tls=_tls_of(compute),
    )
