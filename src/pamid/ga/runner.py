"""One search run, shared by every GA job (identification, controller tuning): the seeded
initial population, progress after every generation, periodic checkpoints and Ctrl-C,
resumption, and the local polish of the best.

The runner knows the GA and the objective's sign, nothing of models or controllers; the
jobs give it their objective (maximised), their genome mapping's fixed genes and initial
genomes, and a function that describes a genome for the progress display.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pamid.ga.cmaes import CMAOptions, CMASearch
from pamid.ga.engine import GAOptions, GAResult, GeneticAlgorithm
from pamid.ga.islands import IslandOptions, IslandSearch
from pamid.ga.polish import polish

__all__ = [
    "Progress",
    "SearchResult",
    "run_search",
    "run_with_checkpoints",
    "run_islands_with_checkpoints",
    "run_cma_with_checkpoints",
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
    """The outcome of :func:`run_search`.

    Attributes
    ----------
    x : ndarray, shape (d,)
        The best genome (after the polish, when it ran).
    ga : GAResult
        The GA's own result (history, message, counters).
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


def run_with_checkpoints(
    ga: GeneticAlgorithm,
    callback,
    every: int,
    fp: str,
    checkpoint_dir: Path | None,
    resume: Path | None,
    settings: Mapping[str, Any] | None = None,
) -> GAResult:
    """``ga.run`` with a checkpoint every ``every`` generations (0: never), a checkpoint on
    Ctrl-C, SIGTERM or SIGHUP (then :class:`~pamid.errors.Interrupted` with the signal), and
    resumption from ``resume``.

    ``settings`` (the fingerprinted settings, :func:`pamid.ga.checkpoint.fingerprint_settings`)
    is kept in the checkpoint, so that resuming with other settings names the ones that differ.
    A checkpoint beyond ``ga.generations`` is refused with a message that says so.
    """
    from pamid.errors import CheckpointError
    from pamid.ga.checkpoint import load_checkpoint, save_checkpoint

    extra = {"settings": dict(settings)} if settings else None

    # the last completed state and the generator's state at that moment: Ctrl-C arrives in
    # the middle of a generation, after the generator has moved on
    last: dict[str, Any] = {"state": None, "rng": None}

    def cb(state) -> bool:
        last["state"], last["rng"] = state, ga.rng.bit_generator.state
        if checkpoint_dir is not None and every and state.generation % every == 0:
            save_checkpoint(checkpoint_dir, state, last["rng"], fp, extra=extra)
        return callback(state)

    start = None
    if resume is not None:
        start, rng_state, _ = load_checkpoint(resume, fp, settings=settings)
        if start.generation > ga.options.generations:
            raise CheckpointError(
                f"the checkpoint is at generation {start.generation}, beyond the run's maximum of "
                f"{ga.options.generations} generations (ga.generations or --generations)",
                where=str(resume.parent),
                hint=f"to continue it, give --generations above {start.generation}; its results "
                "so far are in the run folder",
            )
        n, d = ga.options.population, ga.dim
        if start.population.shape != (n, d):
            raise CheckpointError(
                f"damaged checkpoint: its population has shape {start.population.shape}, the run's is ({n}, {d})",
                where=str(resume),
                hint="start afresh with --force, or restore the checkpoint folder from a backup",
            )
        try:
            ga.rng.bit_generator.state = rng_state
        except (TypeError, ValueError, KeyError) as exc:
            raise CheckpointError(
                f"damaged checkpoint: its generator state does not fit the run's "
                f"{type(ga.rng.bit_generator).__name__} ({' '.join(str(exc).split())})",
                where=str(resume),
                hint="start afresh with --force",
            ) from None
        last["state"], last["rng"] = start, rng_state
    try:
        return ga.run(cb, state=start)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (pamid.interrupts.Stopped)
        state = last["state"]
        if checkpoint_dir is not None and state is not None:
            save_checkpoint(checkpoint_dir, state, last["rng"], fp, extra=extra)
            raise _interrupted(exc, state.generation, checkpoint_dir) from None
        raise


def run_islands_with_checkpoints(
    search: IslandSearch,
    callback,
    every: int,
    fp: str,
    checkpoint_dir: Path | None,
    resume: Path | None,
    per_generation: bool = True,
    settings: Mapping[str, Any] | None = None,
) -> GAResult:
    """:meth:`IslandSearch.run` with checkpoints every ``every`` generations (at the first
    step that reaches a multiple), on Ctrl-C, SIGTERM or SIGHUP (then
    :class:`~pamid.errors.Interrupted`), and resumption from ``resume``, as
    :func:`run_with_checkpoints` does for one population."""
    from pamid.errors import CheckpointError
    from pamid.ga.checkpoint import load_island_checkpoint, save_island_checkpoint

    extra = {"settings": dict(settings)} if settings else None
    last: dict[str, Any] = {"state": None, "saved": -1}

    def cb(state) -> bool:
        last["state"] = state
        if checkpoint_dir is not None and every and state.generation // every > last["saved"] // every:
            save_island_checkpoint(checkpoint_dir, state, fp, extra=extra)
            last["saved"] = state.generation
        return callback(state)

    start = None
    if resume is not None:
        start, _ = load_island_checkpoint(resume, fp, settings=settings)
        _check_within(start.generation, search.options.generations, resume)
        n, d, k = search.options.population, search.dim, search.islands.count
        shapes = {s.population.shape for s in start.islands}
        if len(start.islands) != k or shapes != {(n, d)}:
            raise CheckpointError(
                f"damaged checkpoint: it holds {len(start.islands)} islands of shapes "
                f"{sorted(shapes)}, the run has {k} of ({n}, {d})",
                where=str(resume),
                hint="start afresh with --force, or restore the checkpoint folder from a backup",
            )
        last["state"], last["saved"] = start, start.generation
    try:
        return search.run(cb, state=start, per_generation=per_generation)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (pamid.interrupts.Stopped)
        state = last["state"]
        if checkpoint_dir is not None and state is not None:
            save_island_checkpoint(checkpoint_dir, state, fp, extra=extra)
            raise _interrupted(exc, state.generation, checkpoint_dir) from None
        raise


def run_cma_with_checkpoints(
    search: CMASearch,
    callback,
    every: int,
    fp: str,
    checkpoint_dir: Path | None,
    resume: Path | None,
    settings: Mapping[str, Any] | None = None,
) -> GAResult:
    """:meth:`CMASearch.run` with checkpoints every ``every`` generations, on Ctrl-C, SIGTERM
    or SIGHUP (then :class:`~pamid.errors.Interrupted`), and resumption from ``resume``, as
    :func:`run_with_checkpoints` does for the GA."""
    from pamid.errors import CheckpointError
    from pamid.ga.checkpoint import load_cma_checkpoint, save_cma_checkpoint

    extra = {"settings": dict(settings)} if settings else None
    last: dict[str, Any] = {"state": None}

    def cb(state) -> bool:
        # a snapshot for the checkpoint of an interrupt: the live state goes on changing
        # during the next generation (none without a checkpoint folder: nothing to write)
        if checkpoint_dir is not None:
            last["state"] = state.generation, _cma_snapshot(state)
        if checkpoint_dir is not None and every and state.generation % every == 0:
            save_cma_checkpoint(checkpoint_dir, state, fp, extra=extra)
        return callback(state)

    start = None
    if resume is not None:
        start, _ = load_cma_checkpoint(resume, fp, settings=settings)
        _check_within(start.generation, search.options.generations, resume)
        if start.best_x.shape != (search.dim,):
            raise CheckpointError(
                f"damaged checkpoint: its best genome has {start.best_x.size} genes, the run has {search.dim}",
                where=str(resume),
                hint="start afresh with --force, or restore the checkpoint folder from a backup",
            )
        last["state"] = start.generation, start
    try:
        return search.run(cb, state=start)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM / SIGHUP (pamid.interrupts.Stopped)
        if checkpoint_dir is not None and last["state"] is not None:
            gen, state = last["state"]
            save_cma_checkpoint(checkpoint_dir, state, fp, extra=extra)
            raise _interrupted(exc, gen, checkpoint_dir) from None
        raise


def _interrupted(exc: BaseException, generation: int, checkpoint_dir: Path):
    """The :class:`~pamid.errors.Interrupted` of a run stopped by a signal after ``generation``,
    its checkpoint saved in ``checkpoint_dir``."""
    from pamid.errors import Interrupted
    from pamid.interrupts import signal_name, signal_number

    signum = signal_number(exc)
    return Interrupted(
        f"{signal_name(signum)}: stopped after generation {generation}; checkpoint saved",
        where=str(checkpoint_dir.parent),
        hint=f"continue with --resume {checkpoint_dir.parent}",
        signum=signum,
    )


def _check_within(generation: int, limit: int, resume: Path) -> None:
    """Refuse to resume a checkpoint beyond the run's generation limit."""
    from pamid.errors import CheckpointError

    if generation > limit:
        raise CheckpointError(
            f"the checkpoint is at generation {generation}, beyond the run's maximum of "
            f"{limit} generations (ga.generations or --generations)",
            where=str(resume.parent),
            hint=f"to continue it, give --generations above {generation}",
        )


def _cma_snapshot(state):
    """A copy of a :class:`~pamid.ga.cmaes.CMAState` that later generations do not change."""
    from dataclasses import replace

    return replace(
        state,
        told=list(state.told),
        best_x=state.best_x.copy(),
        history={k: list(v) for k, v in state.history.items()},
    )


def run_search(
    evaluate: Callable[[np.ndarray], np.ndarray],
    dim: int,
    options: GAOptions,
    seed: int,
    *,
    fixed: Mapping[int, float],
    initial: np.ndarray | None = None,
    progress: Callable[[Progress], Any] | None = None,
    describe: Callable[[np.ndarray], dict[str, float]] | None = None,
    display: Callable[[float], float] = float,
    checkpoint_every: int = 0,
    fingerprint: str = "",
    checkpoint_dir: str | Path | None = None,
    resume: str | Path | None = None,
    settings: Mapping[str, Any] | None = None,
    polish_method: str | None = None,
    polish_maxiter: int | None = None,
    polish_loss: Callable[[float], float] | None = None,
    polish_sigma0: float | Sequence[float] | None = None,
    polish_evaluate: Callable[[np.ndarray], np.ndarray] | None = None,
    polish_progress: bool = False,
    islands: IslandOptions | None = None,
    executor: Callable | None = None,
    polisher: Callable | None = None,
    batch_evaluate: Callable | None = None,
    method: str = "ga",
    cma: CMAOptions | None = None,
    screen: Callable | None = None,
) -> SearchResult:
    """Run the GA on ``evaluate`` (maximised over ``[0, 1]^dim``), then polish its best.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(genomes (n, d)) -> (n,)`` fitness (higher is better).
    dim : int
        Genes.
    options : GAOptions
        The GA's settings.
    seed : int
        Seed of the one ``numpy.random.Generator`` of the run.
    fixed : mapping of int to float
        Genes held at a position in ``[0, 1]``.
    initial : ndarray, shape (k, d), optional
        Genomes seeded into the first population.
    progress : callable, optional
        Called with a :class:`Progress` after every generation (and every polish
        evaluation with ``polish_progress``); a truthy return stops the GA.
    describe : callable, optional
        ``describe(best genome) -> {signal: error}`` for the progress display (called once
        per new best).
    display : callable
        Maps the GA's fitness to the number shown as ``best_fitness`` (tuning shows its cost).
    checkpoint_every, fingerprint, checkpoint_dir, resume
        Checkpoints every K generations (0: never) into ``checkpoint_dir`` under the run's
        ``fingerprint``; ``resume`` continues a checkpoint bit for bit.
    settings : mapping, optional
        The fingerprinted settings, kept in the checkpoint to name what differs on a refused
        resume (:func:`pamid.ga.checkpoint.fingerprint_settings`).
    polish_method, polish_maxiter, polish_loss, polish_sigma0
        The local polish (:func:`pamid.ga.polish`, its ``method``, ``maxiter``, ``loss`` and
        ``sigma0``); None method: no polish.
    polish_evaluate : callable, optional
        What the polish maximises, if not ``evaluate`` (the whole logs after a search on
        windows of them); ``polisher`` then polishes on it too.
    polish_progress : bool
        Report the polish's evaluations to ``progress`` (phase ``"polish"``).
    islands : IslandOptions, optional
        Run the island model (:mod:`pamid.ga.islands`, ``options.population`` per island)
        instead of one population; the polish then starts from every member of its archive
        of distinct bests and keeps the best outcome.
    executor : callable, optional
        Where the islands run (:class:`~pamid.ga.islands.IslandSearch`'s ``executor``); with
        one population it replaces ``evaluate`` for the GA's batches (a Dask evaluator).
    polisher : callable, optional
        ``polisher(starts (k, d), seeds) -> list of PolishResult``: runs the polishes (on
        Dask workers); default: one after the other here.
    batch_evaluate : callable, optional
        With islands: evaluates their initial and restarted populations (on a cluster, one
        that spreads a batch over the workers); default ``evaluate``.
    method : {"ga", "cma-es"}
        The global search: the GA (one population or ``islands``), or CMA-ES with IPOP
        restarts (:mod:`pamid.ga.cmaes`; ``options`` gives only its termination settings,
        ``executor`` evaluates its generations).
    cma : CMAOptions, optional
        CMA-ES's settings (default :class:`~pamid.ga.cmaes.CMAOptions`).
    screen : callable, optional
        The cheaper objective that ranks the GA's first ``options.screen_generations``
        generations (:class:`~pamid.ga.engine.GeneticAlgorithm`'s ``screen``); the GA of one
        population only.
    """

    cache: dict[bytes, dict[str, float]] = {}
    described = [-math.inf]
    t_start = time.perf_counter()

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
            # a new best is described at most every DESCRIBE_EVERY_S (each description
            # simulates it once more; CMA-ES finds a new best almost every generation)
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

    ckdir, rs = Path(checkpoint_dir) if checkpoint_dir else None, Path(resume) if resume else None
    if method not in ("ga", "cma-es"):
        from pamid.errors import OptimizerError

        raise OptimizerError(f"unknown search method {method!r}", where="ga.method", hint="use ga or cma-es")
    if options.screen_generations and (method == "cma-es" or islands is not None):
        from pamid.errors import OptimizerError

        raise OptimizerError(
            "screen_generations screens the GA of one population, not CMA-ES or islands",
            where="ga.screen_generations",
            hint="remove ga.screen_generations, or use ga.method: ga without ga.islands",
        )
    if method == "cma-es" and islands is not None:
        from pamid.errors import OptimizerError

        raise OptimizerError("CMA-ES runs without islands", where="ga.islands", hint="remove ga.islands")
    _log.info(
        "%s: %d genes, population %d%s, %d generations, seed %d%s",
        "CMA-ES (IPOP restarts)" if method == "cma-es" else "GA",
        dim,
        (cma or CMAOptions()).popsize or 4 + int(3 * math.log(max(2, dim - len(fixed))))
        if method == "cma-es"
        else options.population,
        f" on each of {islands.count} islands" if islands is not None else "",
        options.generations,
        seed,
        f", resuming from {rs}" if rs is not None else "",
    )
    starts = None
    if method == "cma-es":
        cmaes = CMASearch(
            executor or evaluate, dim, options, cma or CMAOptions(), seed, fixed=dict(fixed), initial=initial
        )
        res = run_cma_with_checkpoints(cmaes, callback, checkpoint_every, fingerprint, ckdir, rs, settings=settings)
    elif islands is None:
        ga = GeneticAlgorithm(
            executor or evaluate,
            dim,
            options,
            np.random.default_rng(seed),
            fixed=dict(fixed),
            initial=initial,
            screen=screen,
        )
        res = run_with_checkpoints(ga, callback, checkpoint_every, fingerprint, ckdir, rs, settings=settings)
    else:
        search = IslandSearch(
            evaluate,
            dim,
            options,
            islands,
            seed,
            fixed=dict(fixed),
            initial=initial,
            executor=executor,
            batch_evaluate=batch_evaluate,
        )
        res = run_islands_with_checkpoints(
            search,
            callback,
            checkpoint_every,
            fingerprint,
            ckdir,
            rs,
            per_generation=executor is None,
            settings=settings,
        )
        starts = search.last.archive_x if search.last.archive_f.size else None
    best_x = res.x
    evaluations = int(res.evaluations)
    _log.info(
        "GA stopped (%s): %d generations, %d evaluations, best %.10g (%.1f s)",
        res.message,
        res.generations,
        evaluations,
        display(float(res.fitness)),
        time.perf_counter() - t_start,
    )
    info: dict[str, Any] | None = None
    if polish_method is not None:

        def on_polish(nfev: int, best: float) -> None:
            if progress is not None:
                progress(
                    Progress(
                        nfev,
                        polish_maxiter or 0,
                        display(best),
                        {},
                        evaluations + nfev,
                        time.perf_counter() - t_start,
                        None,
                        phase="polish",
                    )
                )

        polished = polish_evaluate or evaluate
        if starts is None or len(starts) <= 1:
            prs = [
                polish(
                    polished,
                    best_x,
                    fixed=dict(fixed),
                    method=polish_method,
                    maxiter=polish_maxiter,
                    loss=polish_loss,
                    progress=on_polish if polish_progress else None,
                    seed=polish_seed(seed, 0),
                    sigma0=polish_sigma0,
                )
            ]
        elif polisher is not None:
            prs = polisher(starts, [polish_seed(seed, k) for k in range(len(starts))])
        else:
            prs = [
                polish(
                    polished,
                    x0,
                    fixed=dict(fixed),
                    method=polish_method,
                    maxiter=polish_maxiter,
                    loss=polish_loss,
                    seed=polish_seed(seed, k),
                    sigma0=polish_sigma0,
                )
                for k, x0 in enumerate(starts)
            ]
        ib = int(np.argmax([p.fitness for p in prs]))  # the first of equals
        pr = prs[ib]
        info = {
            "fitness_before": float(res.fitness),
            "fitness_after": float(pr.fitness),
            "nfev": int(sum(p.nfev for p in prs)),
            "method": polish_method,
        }
        if islands is not None:
            info["starts"] = len(prs)
        best_x = pr.x
        evaluations += info["nfev"]
        _log.info(
            "polish (%s): %.10g -> %.10g in %d evaluations",
            polish_method,
            display(info["fitness_before"]),
            display(info["fitness_after"]),
            info["nfev"],
        )
    return SearchResult(x=best_x, ga=res, evaluations=evaluations, polish=info, elapsed_s=time.perf_counter() - t_start)


def polish_seed(seed: int, start: int) -> int:
    """The seed of the polish from archive member ``start`` (CMA-ES draws its samples from
    it), derived from the run's seed."""
    return int(np.random.SeedSequence([int(seed), 7919, int(start)]).generate_state(1)[0])


def inverse_loss(f: float) -> float:
    """The polish's loss for a fitness ``1 / error``: the error (``inf`` where f <= 0)."""
    return 1.0 / f if f > 0 else math.inf
