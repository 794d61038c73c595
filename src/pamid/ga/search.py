"""One search run, shared by every job (identification, controller tuning).

:class:`Search` puts four pieces together:

- an **optimizer** (:class:`Optimizer`: a registered method by name, ``"ga"``, ``"islands"``
  or ``"cma-es"``, with its settings);
- a **problem** (:class:`Objective`: the fitness to maximise over ``[0, 1]^dim``, its fixed
  genes and seeded genomes);
- an **executor** (:class:`Executor`: where the evaluations run; empty, this process);
- a **checkpointer** (:class:`Checkpointer`: periodic checkpoints, one on Ctrl-C, SIGTERM or
  SIGHUP, and resumption).

It reports progress after every generation and polishes the best at the end
(:class:`Polish`). Every method stops on the same criteria
(:class:`~pamid.ga.termination.Termination`). The search knows the objective's sign and
nothing of models or controllers.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from pamid.errors import CheckpointError, Interrupted, OptimizerError
from pamid.ga import checkpoint as ck
from pamid.ga.cmaes import CMAOptions, CMASearch
from pamid.ga.engine import GAOptions, GAResult, GeneticAlgorithm
from pamid.ga.islands import IslandOptions, IslandSearch
from pamid.ga.polish import PolishResult, polish
from pamid.interrupts import signal_name, signal_number

__all__ = [
    "Search",
    "Optimizer",
    "Objective",
    "Executor",
    "Checkpointer",
    "Polish",
    "Progress",
    "SearchResult",
    "METHODS",
    "polish_seed",
    "inverse_loss",
]

_log = logging.getLogger(__name__)

#: the progress display describes a new best (its errors) at most this often (s)
DESCRIBE_EVERY_S = 0.5


@dataclass
class Progress:
    """What a progress callback receives after every generation."""

    generation: int
    generations: int
    best_fitness: float
    rmse: dict[str, float]
    evaluations: int
    elapsed_s: float
    eta_s: float | None
    phase: str = "ga"  #: "ga", or "polish" (then ``generation`` counts the polish's evaluations)


@dataclass
class SearchResult:
    """The outcome of :meth:`Search.run`.

    Attributes
    ----------
    x : ndarray, shape (d,)
        The best genome (after the polish, when it ran).
    ga : GAResult
        The global search's own result (history, message, counters).
    evaluations : int
        Objective evaluations, the polish's included.
    polish : dict or None
        ``{"fitness_before", "fitness_after", "nfev", "method"}`` when the polish ran.
    elapsed_s : float
        Wall-clock time of the search (s).
    """

    x: np.ndarray
    ga: GAResult
    evaluations: int
    polish: dict | None
    elapsed_s: float


# ---------------------------------------------------------------- the four pieces


@dataclass(frozen=True)
class Objective:
    """What a search maximises.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(genomes (n, d)) -> (n,)`` fitness, higher is better (non-finite: worst).
    dim : int
        Genes.
    fixed : mapping of int to float
        Genes held at a position in ``[0, 1]``.
    initial : ndarray, shape (k, d), optional
        Genomes seeded into the first population (CMA-ES: the first mean).
    """

    evaluate: Callable[[np.ndarray], np.ndarray]
    dim: int
    fixed: Mapping[int, float] = field(default_factory=dict)
    initial: np.ndarray | None = None


@dataclass(frozen=True)
class Executor:
    """Where a search's evaluations run; every field None: in this process.

    Parameters
    ----------
    evaluate : callable, optional
        Evaluates one population's batches (the GA, CMA-ES): a Dask evaluator in place of
        :attr:`Objective.evaluate` (same values).
    islands : callable, optional
        Runs the islands' generations (:class:`~pamid.ga.islands.IslandSearch`'s
        ``executor``); with it the islands' progress comes at their meetings.
    batch : callable, optional
        Evaluates the islands' initial and restarted populations.
    polish : callable, optional
        ``polish(starts (k, d), seeds) -> list of PolishResult``: the polishes of the islands'
        archive (on Dask workers).
    screen : callable, optional
        The cheaper objective that ranks the GA's first ``screen_generations`` generations
        (:class:`~pamid.ga.engine.GeneticAlgorithm`'s ``screen``).
    """

    evaluate: Callable | None = None
    islands: Callable | None = None
    batch: Callable | None = None
    polish: Callable | None = None
    screen: Callable | None = None


@dataclass(frozen=True)
class Optimizer:
    """The global search: a registered method (:data:`METHODS`) and its settings.

    Parameters
    ----------
    method : {"ga", "islands", "cma-es"}
        The GA of one population, the island model (``options.population`` per island), or
        CMA-ES with IPOP restarts.
    options : GAOptions
        Population, operators and the stop criteria (CMA-ES uses only the latter).
    islands : IslandOptions, optional
        The islands' settings (method ``"islands"``).
    cma : CMAOptions, optional
        CMA-ES's settings (default :class:`~pamid.ga.cmaes.CMAOptions`).
    """

    method: str
    options: GAOptions
    islands: IslandOptions | None = None
    cma: CMAOptions | None = None

    @classmethod
    def of(cls, method: str, options: GAOptions, islands: IslandOptions | None = None, cma: CMAOptions | None = None):
        """The optimizer of a config's ``ga.method`` (``"ga"`` with ``islands`` is the island model)."""
        if method not in ("ga", "cma-es"):
            raise OptimizerError(f"unknown search method {method!r}", where="ga.method", hint="use ga or cma-es")
        if method == "cma-es" and islands is not None:
            raise OptimizerError("CMA-ES runs without islands", where="ga.islands", hint="remove ga.islands")
        return cls("islands" if islands is not None else method, options, islands, cma)


@dataclass(frozen=True)
class Checkpointer:
    """Checkpoints of a search.

    Parameters
    ----------
    folder : Path, optional
        Where checkpoints go (None: none, not even on an interrupt).
    every : int
        A checkpoint at the first generation that reaches each multiple of ``every`` (0: only
        on an interrupt).
    fingerprint : str
        The run's fingerprint (:func:`~pamid.ga.checkpoint.fingerprint`); a checkpoint of
        another is refused on resume.
    settings : mapping, optional
        The fingerprinted settings (:func:`~pamid.ga.checkpoint.fingerprint_settings`), kept
        so that a refused resume names what differs.
    resume : Path, optional
        The checkpoint folder to continue from.
    """

    folder: Path | None = None
    every: int = 0
    fingerprint: str = ""
    settings: Mapping[str, Any] | None = None
    resume: Path | None = None

    def run(self, method: Method, callback: Callable[[Any], bool]) -> GAResult:
        """``method.run`` with checkpoints, on interrupts too, resumed from :attr:`resume`.

        A signal (Ctrl-C, SIGTERM, SIGHUP) after a checkpoint folder was given saves the last
        completed generation and raises :class:`~pamid.errors.Interrupted` naming it.
        """
        extra = {"settings": dict(self.settings)} if self.settings else None
        last: dict[str, Any] = {"snapshot": None, "saved": -1}

        def cb(state) -> bool:
            if self.folder is not None:
                last["snapshot"] = method.snapshot(state)
                if self.every and state.generation // self.every > last["saved"] // self.every:
                    method.save(self.folder, last["snapshot"], self.fingerprint, extra)
                    last["saved"] = state.generation
            return callback(state)

        start = None
        if self.resume is not None:
            start = method.restore(self.resume, self.fingerprint, self.settings)
            if start.generation > method.options.generations:
                raise CheckpointError(
                    f"the checkpoint is at generation {start.generation}, beyond the run's maximum of "
                    f"{method.options.generations} generations (ga.generations or --generations)",
                    where=str(self.resume.parent),
                    hint=f"to continue it, give --generations above {start.generation}; its results "
                    "so far are in the run folder",
                )
            last["saved"] = start.generation
            if self.folder is not None:
                last["snapshot"] = method.snapshot(start)
        try:
            return method.run(cb, start)
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (pamid.interrupts.Stopped)
            if self.folder is None or last["snapshot"] is None:
                raise
            generation = method.save(self.folder, last["snapshot"], self.fingerprint, extra)
            signum = signal_number(exc)
            raise Interrupted(
                f"{signal_name(signum)}: stopped after generation {generation}; checkpoint saved",
                where=str(self.folder.parent),
                hint=f"continue with --resume {self.folder.parent}",
                signum=signum,
            ) from None


@dataclass(frozen=True)
class Polish:
    """The local search from the global search's best (:func:`~pamid.ga.polish.polish`).

    Parameters
    ----------
    method : str
        A scipy method (``"Powell"``, ``"Nelder-Mead"``...) or ``"cma-es"``.
    maxiter : int, optional
        Its budget of evaluations.
    loss : callable, optional
        Fitness to the minimised loss (default ``-f``; :func:`inverse_loss` for ``1 / error``).
    sigma0 : float or sequence of float, optional
        CMA-ES's first step (genome units).
    evaluate : callable, optional
        The polish's objective where it is not the search's (the whole logs where the search
        ran on windows).
    progress : bool
        Report the polish's progress (phase ``"polish"``).
    residuals : callable, optional
        ``"least-squares"``: the problem's weighted residual function at a genome
        (:meth:`~pamid.identification.problem.IdentificationProblem.residual_function`).
    """

    method: str
    maxiter: int | None = None
    loss: Callable[[float], float] | None = None
    sigma0: float | Sequence[float] | None = None
    evaluate: Callable | None = None
    progress: bool = False
    residuals: Callable | None = None


# ---------------------------------------------------------------- the registered methods


class Method:
    """One optimizer built for one search: what :class:`Search` and :class:`Checkpointer` call.

    Subclasses are registered in :data:`METHODS` by name. Each runs its engine to a
    :class:`~pamid.ga.engine.GAResult` through ``run(callback, state)`` and keeps its own
    checkpoint format.
    """

    name: ClassVar[str]

    def __init__(self, spec: Optimizer, objective: Objective, executor: Executor, seed: int) -> None:
        self.spec, self.options = spec, spec.options
        self.engine = self.build(spec, objective, executor, seed)

    def build(self, spec: Optimizer, objective: Objective, executor: Executor, seed: int):  # pragma: no cover
        raise NotImplementedError

    def run(self, callback, state) -> GAResult:
        return self.engine.run(callback, state=state)

    def snapshot(self, state) -> Any:
        """What an interrupt's checkpoint saves of ``state`` (later generations may not change it)."""
        return state

    def save(self, folder: Path, snapshot, fingerprint: str, extra) -> int:  # pragma: no cover
        """Write ``snapshot`` to ``folder``; its generation."""
        raise NotImplementedError

    def restore(self, path: Path, fingerprint: str, settings):  # pragma: no cover
        """The state to resume from (checked against this run)."""
        raise NotImplementedError

    def population(self, dim_free: int) -> int:
        return self.options.population

    def starts(self) -> np.ndarray | None:
        """Where the polish starts, where there are several (the islands' archive)."""
        return None


class GAMethod(Method):
    """The GA of one population (:class:`~pamid.ga.engine.GeneticAlgorithm`)."""

    name = "ga"

    def build(self, spec, objective, executor, seed):
        return GeneticAlgorithm(
            executor.evaluate or objective.evaluate,
            objective.dim,
            spec.options,
            np.random.default_rng(seed),
            fixed=dict(objective.fixed),
            initial=objective.initial,
            screen=executor.screen,
        )

    def snapshot(self, state):
        # the generator's state at that moment: Ctrl-C arrives in the middle of a
        # generation, after the generator has moved on
        return state, self.engine.rng.bit_generator.state

    def save(self, folder, snapshot, fingerprint, extra) -> int:
        state, rng = snapshot
        ck.save_checkpoint(folder, state, rng, fingerprint, extra=extra)
        return int(state.generation)

    def restore(self, path, fingerprint, settings):
        start, rng_state, _ = ck.load_checkpoint(path, fingerprint, settings=settings)
        n, d = self.options.population, self.engine.dim
        if start.generation <= self.options.generations and start.population.shape != (n, d):
            raise CheckpointError(
                f"damaged checkpoint: its population has shape {start.population.shape}, the run's is ({n}, {d})",
                where=str(path),
                hint="start afresh with --force, or restore the checkpoint folder from a backup",
            )
        try:
            self.engine.rng.bit_generator.state = rng_state
        except (TypeError, ValueError, KeyError) as exc:
            raise CheckpointError(
                f"damaged checkpoint: its generator state does not fit the run's "
                f"{type(self.engine.rng.bit_generator).__name__} ({' '.join(str(exc).split())})",
                where=str(path),
                hint="start afresh with --force",
            ) from None
        return start


class IslandsMethod(Method):
    """The island model (:class:`~pamid.ga.islands.IslandSearch`)."""

    name = "islands"

    def build(self, spec, objective, executor, seed):
        self._per_generation = executor.islands is None
        return IslandSearch(
            objective.evaluate,
            objective.dim,
            spec.options,
            spec.islands,
            seed,
            fixed=dict(objective.fixed),
            initial=objective.initial,
            executor=executor.islands,
            batch_evaluate=executor.batch,
        )

    def run(self, callback, state) -> GAResult:
        return self.engine.run(callback, state=state, per_generation=self._per_generation)

    def save(self, folder, snapshot, fingerprint, extra) -> int:
        ck.save_island_checkpoint(folder, snapshot, fingerprint, extra=extra)
        return int(snapshot.generation)

    def restore(self, path, fingerprint, settings):
        start, _ = ck.load_island_checkpoint(path, fingerprint, settings=settings)
        n, d, k = self.options.population, self.engine.dim, self.engine.islands.count
        shapes = {s.population.shape for s in start.islands}
        if start.generation <= self.options.generations and (len(start.islands) != k or shapes != {(n, d)}):
            raise CheckpointError(
                f"damaged checkpoint: it holds {len(start.islands)} islands of shapes "
                f"{sorted(shapes)}, the run has {k} of ({n}, {d})",
                where=str(path),
                hint="start afresh with --force, or restore the checkpoint folder from a backup",
            )
        return start

    def starts(self):
        last = self.engine.last
        return last.archive_x if last.archive_f.size else None


class CMAMethod(Method):
    """CMA-ES with IPOP restarts (:class:`~pamid.ga.cmaes.CMASearch`)."""

    name = "cma-es"

    def build(self, spec, objective, executor, seed):
        return CMASearch(
            executor.evaluate or objective.evaluate,
            objective.dim,
            spec.options,
            spec.cma or CMAOptions(),
            seed,
            fixed=dict(objective.fixed),
            initial=objective.initial,
        )

    def snapshot(self, state):
        from dataclasses import replace

        # the live state goes on changing during the next generation
        return replace(
            state,
            told=list(state.told),
            best_x=state.best_x.copy(),
            history={k: list(v) for k, v in state.history.items()},
        )

    def save(self, folder, snapshot, fingerprint, extra) -> int:
        ck.save_cma_checkpoint(folder, snapshot, fingerprint, extra=extra)
        return int(snapshot.generation)

    def restore(self, path, fingerprint, settings):
        start, _ = ck.load_cma_checkpoint(path, fingerprint, settings=settings)
        if start.generation <= self.options.generations and start.best_x.shape != (self.engine.dim,):
            raise CheckpointError(
                f"damaged checkpoint: its best genome has {start.best_x.size} genes, the run has {self.engine.dim}",
                where=str(path),
                hint="start afresh with --force, or restore the checkpoint folder from a backup",
            )
        return start

    def population(self, dim_free: int) -> int:
        return (self.spec.cma or CMAOptions()).popsize or 4 + int(3 * math.log(max(2, dim_free)))


#: the optimizers a search can run, by :attr:`Optimizer.method`
METHODS: dict[str, type[Method]] = {m.name: m for m in (GAMethod, IslandsMethod, CMAMethod)}


# ---------------------------------------------------------------- the search


class Search:
    """One search run: an optimizer on a problem, evaluated by an executor, checkpointed.

    Parameters
    ----------
    optimizer : Optimizer
        The method and its settings.
    problem : Objective
        What is maximised.
    executor : Executor, optional
        Where evaluations run (default: this process).
    checkpointer : Checkpointer, optional
        Checkpoints and resumption (default: none).
    polish : Polish, optional
        The local search from the best (default: none).
    progress : callable, optional
        ``progress(Progress) -> bool``: after every generation; True stops the search.
    describe : callable, optional
        ``describe(genome) -> {signal: error}``: a new best's errors for the display.
    display : callable
        Fitness to the value shown and logged (``-f`` where the fitness is a negated cost).
    """

    def __init__(
        self,
        optimizer: Optimizer,
        problem: Objective,
        executor: Executor | None = None,
        checkpointer: Checkpointer | None = None,
        *,
        polish: Polish | None = None,
        progress: Callable[[Progress], Any] | None = None,
        describe: Callable[[np.ndarray], dict[str, float]] | None = None,
        display: Callable[[float], float] = float,
    ) -> None:
        if optimizer.method not in METHODS:
            raise OptimizerError(
                f"unknown search method {optimizer.method!r}",
                where="ga.method",
                hint=f"use one of {', '.join(METHODS)}",
            )
        if optimizer.options.screen_generations and optimizer.method != "ga":
            raise OptimizerError(
                "screen_generations screens the GA of one population, not CMA-ES or islands",
                where="ga.screen_generations",
                hint="remove ga.screen_generations, or use ga.method: ga without ga.islands",
            )
        self.optimizer, self.problem = optimizer, problem
        self.executor = executor or Executor()
        self.checkpointer = checkpointer or Checkpointer()
        self.polish, self.progress, self.describe, self.display = polish, progress, describe, display
        #: the engine of the last :meth:`run` (its ``last`` state, for tests and inspection)
        self.engine: Any = None

    def run(self, seed: int) -> SearchResult:
        """Run the search with the one generator seeded by ``seed``, then polish its best."""
        t_start = time.perf_counter()
        opt, obj = self.optimizer, self.problem
        method = METHODS[opt.method](opt, obj, self.executor, seed)
        self.engine = method.engine
        resume = self.checkpointer.resume
        _log.info(
            "%s: %d genes, population %d%s, %d generations, seed %d%s",
            "CMA-ES (IPOP restarts)" if opt.method == "cma-es" else "GA",
            obj.dim,
            method.population(obj.dim - len(obj.fixed)),
            f" on each of {opt.islands.count} islands" if opt.islands is not None else "",
            opt.options.generations,
            seed,
            f", resuming from {resume}" if resume is not None else "",
        )
        res = self.checkpointer.run(method, self._callback(t_start))
        _log.info(
            "GA stopped (%s): %d generations, %d evaluations, best %.10g (%.1f s)",
            res.message,
            res.generations,
            int(res.evaluations),
            self.display(float(res.fitness)),
            time.perf_counter() - t_start,
        )
        best_x, evaluations, info = res.x, int(res.evaluations), None
        if self.polish is not None:
            best_x, info = self._polish(method, res, seed, t_start)
            evaluations += info["nfev"]
        return SearchResult(
            x=best_x, ga=res, evaluations=evaluations, polish=info, elapsed_s=time.perf_counter() - t_start
        )

    def _callback(self, t_start: float) -> Callable[[Any], bool]:
        """After every generation: a debug line, the progress (its errors described at most
        every :data:`DESCRIBE_EVERY_S`), the progress's request to stop."""
        cache: dict[bytes, dict[str, float]] = {}
        described = [-math.inf]
        options, display, progress, describe = self.optimizer.options, self.display, self.progress, self.describe

        def callback(state) -> bool:
            _log.debug(
                "generation %d: best %.10g, %d evaluations",
                state.generation,
                display(float(state.best_fitness)),
                int(state.evaluations),
            )
            if progress is None:
                return False
            rmse: dict[str, float] = {}
            elapsed = time.perf_counter() - t_start
            if describe is not None:
                # each description simulates the best once more; CMA-ES finds a new best
                # almost every generation
                key = state.best_x.tobytes()
                if key not in cache and (not cache or elapsed - described[0] >= DESCRIBE_EVERY_S):
                    cache.clear()
                    cache[key] = describe(state.best_x)
                    described[0] = elapsed
                rmse = cache.get(key) or next(iter(cache.values()))
            gen = state.generation
            # the search's own clock counts the time before a resume too, as its max_time_s does
            elapsed = float(getattr(state, "elapsed_s", elapsed))
            eta = elapsed / gen * (options.generations - gen) if gen > 0 else None
            if options.max_time_s is not None:  # a time budget ends the search first
                left = max(0.0, options.max_time_s - elapsed)
                eta = left if eta is None else min(eta, left)
            return bool(
                progress(
                    Progress(
                        gen,
                        options.generations,
                        display(float(state.best_fitness)),
                        rmse,
                        int(state.evaluations),
                        elapsed,
                        eta,
                    )
                )
            )

        return callback

    def _polish(self, method: Method, res: GAResult, seed: int, t_start: float) -> tuple[np.ndarray, dict]:
        """The polish from the best (or from every member of the islands' archive, keeping the
        best outcome); its genome and ``{"fitness_before", "fitness_after", "nfev", "method"}``."""
        p, obj = self.polish, self.problem
        assert p is not None
        evaluations = int(res.evaluations)

        def on_polish(nfev: int, best: float) -> None:
            if self.progress is not None:
                self.progress(
                    Progress(
                        nfev,
                        p.maxiter or 0,
                        self.display(best),
                        {},
                        evaluations + nfev,
                        time.perf_counter() - t_start,
                        None,
                        phase="polish",
                    )
                )

        def one(x0: np.ndarray, k: int, report: bool) -> PolishResult:
            return polish(
                p.evaluate or obj.evaluate,
                x0,
                fixed=dict(obj.fixed),
                method=p.method,
                maxiter=p.maxiter,
                loss=p.loss,
                progress=on_polish if report else None,
                seed=polish_seed(seed, k),
                sigma0=p.sigma0,
                residuals=p.residuals,
            )

        starts = method.starts()
        if starts is None or len(starts) <= 1:
            prs = [one(res.x, 0, p.progress)]
        elif self.executor.polish is not None:
            prs = self.executor.polish(starts, [polish_seed(seed, k) for k in range(len(starts))])
        else:
            prs = [one(x0, k, False) for k, x0 in enumerate(starts)]
        best = prs[int(np.argmax([r.fitness for r in prs]))]  # the first of equals
        info: dict[str, Any] = {
            "fitness_before": float(res.fitness),
            "fitness_after": float(best.fitness),
            "nfev": int(sum(r.nfev for r in prs)),
            "method": p.method,
        }
        if self.optimizer.islands is not None:
            info["starts"] = len(prs)
        _log.info(
            "polish (%s): %.10g -> %.10g in %d evaluations",
            p.method,
            self.display(info["fitness_before"]),
            self.display(info["fitness_after"]),
            info["nfev"],
        )
        return best.x, info


def polish_seed(seed: int, start: int) -> int:
    """The seed of the polish from archive member ``start`` (CMA-ES draws its samples from
    it), derived from the run's seed."""
    return int(np.random.SeedSequence([int(seed), 7919, int(start)]).generate_state(1)[0])


def inverse_loss(f: float) -> float:
    """The polish's loss for a fitness ``1 / error``: the error (``inf`` where f <= 0)."""
    return 1.0 / f if f > 0 else math.inf
