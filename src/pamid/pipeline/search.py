"""One search run of a problem: threads, the cluster (local or Dask) and the GA/islands/CMA-ES run."""

from __future__ import annotations

import logging
from pathlib import Path

from pamid.config import IdentifyConfig
from pamid.errors import ConfigError
from pamid.ga.search import Checkpointer, Executor, Objective, Optimizer, Polish, Search, SearchResult
from pamid.pipeline.problem import _objective, _residuals, _windows

_log = logging.getLogger("pamid.pipeline")


def _set_threads(cfg: IdentifyConfig) -> None:
    if cfg.simulator.threads and cfg.simulator.backend == "numba":
        import numba

        numba.set_num_threads(min(cfg.simulator.threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]
    if _log.isEnabledFor(logging.INFO):
        threads = 1
        if cfg.simulator.backend == "numba":
            import numba

            threads = numba.get_num_threads()
        _log.info(
            "simulator: %s backend, %d thread(s), RK4 step %g ms", cfg.simulator.backend, threads, cfg.simulator.step_ms
        )


# ---------------------------------------------------------------- the search


def _negate(f: float) -> float:
    return -f


def _search(
    problem,
    cfg,
    *,
    initial=None,
    progress=None,
    describe=None,
    display=float,
    fingerprint: str = "",
    checkpoint_dir=None,
    resume=None,
    settings=None,
    polish_loss=None,
    polish_progress: bool = False,
) -> SearchResult:
    """A :class:`~pamid.ga.search.Search` of ``problem`` with the config's ``ga``, ``islands``
    and ``compute`` sections: in this process, or on the Dask cluster of ``cfg.compute`` (the
    problem sent to every worker once; same result). With ``ga.windows`` the global search
    runs on the logs cut into windows (:func:`~pamid.pipeline.problem._windows`) and the
    polish on the whole logs."""
    from pamid.compute import open_cluster

    g = cfg.ga
    islands = g.islands.options() if g.islands is not None else None
    optimizer = Optimizer.of(g.method, g.options(), islands, g.cma.options())
    fixed = problem.ga_fixed()
    if g.method == "ga":  # the population's memory, before it is allocated
        from pamid.ga.budget import check_population

        signals = len(getattr(getattr(problem, "fitness_spec", None), "signals", ()) or (1,))
        check_population(g.population * (g.islands.count if g.islands is not None else 1), problem.dim, signals)
    polished = _objective(problem, g.objective)
    searched = _windows(polished, cfg) or polished
    if g.screen_generations and not hasattr(searched, "screening"):
        raise ConfigError(
            "ga.screen_generations screens identify's open-loop replays; the closed loop has no float32 form",
            where="ga.screen_generations",
            hint="remove ga.screen_generations from this config",
        )
    screening = searched.screening() if g.screen_generations else None
    polish = None
    if g.polish.enabled:
        polish = Polish(
            g.polish.method,
            maxiter=g.polish.maxiter,
            loss=polish_loss,
            sigma0=g.polish.cma_sigma0(),
            evaluate=None if searched is polished else polished.evaluate,
            progress=polish_progress,
            residuals=_residuals(polished, g.polish.method),
        )
    checkpointer = Checkpointer(
        Path(checkpoint_dir) if checkpoint_dir else None,
        g.checkpoint_every,
        fingerprint,
        settings,
        Path(resume) if resume else None,
    )
    with open_cluster(cfg.compute) as cluster:
        if cluster is None:
            executor = Executor(screen=screening.evaluate if screening is not None else None)
        else:
            executor = cluster.executor(
                searched,
                polished,
                optimizer,
                problem.dim,
                fixed,
                polish,
                screening=screening,
                takes_cutoff=g.cutoff_quantile is not None,
            )
        search = Search(
            optimizer,
            Objective(searched.evaluate, problem.dim, fixed, initial),
            executor,
            checkpointer,
            polish=polish,
            progress=progress,
            describe=describe,
            display=display,
        )
        run = search.run(cfg.seed)
    if run.polish is not None and searched is not polished:
        run.polish["windows"] = len(searched.experiments)  # fitness_before is on them
    return run
