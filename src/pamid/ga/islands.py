"""An island model over the elitist GA: several populations evolving apart, the best few
migrating between them, stagnant islands restarted, and an archive of the distinct bests.

Every island is a :class:`~pamid.ga.engine.GeneticAlgorithm` population with its own
random generator, spawned from the run's seed (:class:`numpy.random.SeedSequence`), so an
island's evolution depends only on its own state and generator. Islands advance in
lockstep; :func:`advance` steps any group of them, evaluating the children of the whole
group in one batch. Everything that couples islands happens at *boundaries*, every
``migration_every`` generations, in the driver:

1. migration: each island sends copies of its ``migrants`` best individuals to one other
   island (``ring``: to the next; ``random``: to an island drawn from the run's master
   generator), where they replace the worst; an island restarted less than
   ``restart_after`` generations ago receives none, so that it explores on its own first;
2. the archive: the best individual of every island joins it when it lies farther than
   :data:`ARCHIVE_DISTANCE` (largest gene difference) from every better member; it keeps
   the ``archive`` best such distinct individuals of the whole run, restarted islands'
   included;
3. restarts: an island whose best has not improved for ``restart_after`` generations (with
   ``restart_tol > 0``: whose best rose by at most that fraction of itself since its mark
   at least ``restart_after`` generations back), and that does not hold the run's best,
   gets a fresh uniform random population;
4. the stop criteria (target, stall, generations, time) of the run's
   :class:`~pamid.ga.engine.GAOptions`.

Because nothing couples the islands between boundaries, the result does not depend on how
islands are grouped into batches or on which machine a group runs (in this process or on
Dask workers, :mod:`pamid.compute`), provided the objective's value for a genome does not
depend on the batch it comes in (true of pamid's simulators, whose lanes are independent).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pamid.errors import OptimizerError
from pamid.ga.engine import HISTORY_KEYS, GAOptions, GAResult, GAState, GeneticAlgorithm, _takes_cutoff
from pamid.ga.termination import Termination

__all__ = ["IslandOptions", "IslandState", "IslandSearch", "advance", "ARCHIVE_DISTANCE", "TOPOLOGIES"]

#: Two archive members differ by more than this in at least one free gene (unit cube).
ARCHIVE_DISTANCE = 0.02
TOPOLOGIES = ("ring", "random")


@dataclass(frozen=True)
class IslandOptions:
    """Settings of the island model (validated on construction).

    Parameters
    ----------
    count : int
        Number of islands, ``>= 1``; each has ``GAOptions.population`` individuals.
    migration_every : int
        Generations between boundaries (migration, archive, restarts, stop criteria), ``>= 1``.
    migrants : int
        Individuals each island sends per migration, ``0 <= migrants < population``.
    topology : {"ring", "random"}
        Where migrants go: the next island, or one drawn from the master generator.
    restart_after : int or None
        Restart an island whose best has not improved (by more than ``stall_tol``) for
        this many generations; ``None`` never restarts.
    restart_tol : float
        With ``restart_tol > 0`` this rule replaces the one above: an island is restarted
        when its best rose by no more than ``restart_tol * |best|`` since its mark at the
        newest boundary at least ``restart_after`` generations back. The marks are the
        island's best at each boundary after migration (a better migrant counts as a rise),
        from its first boundary on (a restarted island: from its restart), so that an island
        creeping up a poor basin by tiny steps is restarted too; ``0`` keeps the rule above
        (any improvement above ``stall_tol`` counts).
    archive : int
        Distinct best individuals kept over the run (the polish starts from them), ``>= 1``.
    """

    count: int = 4
    migration_every: int = 10
    migrants: int = 2
    topology: str = "ring"
    restart_after: int | None = 60
    archive: int = 3
    restart_tol: float = 0.0

    def __post_init__(self) -> None:
        def bad(name: str, what: str) -> OptimizerError:
            return OptimizerError(f"must be {what}, got {getattr(self, name)!r}", where=f"ga.islands.{name}")

        def is_int(v: object) -> bool:
            return isinstance(v, (int, np.integer)) and not isinstance(v, bool)

        if not is_int(self.count) or self.count < 1:
            raise bad("count", "an integer >= 1")
        if not is_int(self.migration_every) or self.migration_every < 1:
            raise bad("migration_every", "an integer >= 1")
        if not is_int(self.migrants) or self.migrants < 0:
            raise bad("migrants", "an integer >= 0")
        if self.topology not in TOPOLOGIES:
            raise bad("topology", f"one of {', '.join(TOPOLOGIES)}")
        if self.restart_after is not None and (not is_int(self.restart_after) or self.restart_after < 1):
            raise bad("restart_after", "an integer >= 1 or null")
        if not is_int(self.archive) or self.archive < 1:
            raise bad("archive", "an integer >= 1")
        tol = self.restart_tol
        if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating)) or not 0 <= float(tol) < 1:
            raise bad("restart_tol", "a number in [0, 1)")


@dataclass
class IslandState:
    """Everything the island model needs between generations (checkpointable).

    Attributes
    ----------
    generation : int
        Generations run (all islands are at this generation).
    islands : list of GAState
        Each island's state; their ``history`` holds only the generations since the last
        boundary.
    rngs : list of dict
        Each island's generator state (``bit_generator.state``) at this generation.
    master : dict
        The master generator's state (random topology).
    started : list of int
        The generation at which each island was last (re)started.
    archive_x : numpy.ndarray
        Distinct best genomes of the run, best first, shape ``(k, d)``.
    archive_f : numpy.ndarray
        Their fitness, shape ``(k,)``.
    evaluations : int
        Genomes evaluated over all islands.
    restarts : int
        Islands restarted so far.
    stall : int
        Generations since the run's best last improved by more than ``stall_tol``.
    elapsed_s : float
        Clock time of the run so far (s).
    history : dict of str to list
        The run's statistics per generation (:data:`~pamid.ga.engine.HISTORY_KEYS`) over all
        islands: best so far, mean and std of the finite fitness values.
    trail : list of list of [int, float]
        Each island's ``[generation, best]`` at its boundaries since it was last (re)started,
        the ones ``restart_tol`` needs (empty with ``restart_tol = 0``).
    """

    generation: int
    islands: list[GAState]
    rngs: list[Mapping[str, Any]]
    master: Mapping[str, Any]
    started: list[int]
    archive_x: np.ndarray
    archive_f: np.ndarray
    evaluations: int
    restarts: int
    stall: int
    elapsed_s: float
    history: dict[str, list] = field(default_factory=lambda: {k: [] for k in HISTORY_KEYS})
    trail: list[list[list]] = field(default_factory=list)

    @property
    def best_fitness(self) -> float:
        """float: the run's best fitness (``-inf`` if none is finite)."""
        return float(self.archive_f[0]) if self.archive_f.size else -math.inf

    @property
    def best_x(self) -> np.ndarray:
        """numpy.ndarray: the run's best genome, shape ``(d,)`` (the first island's best while
        no fitness is finite)."""
        return self.archive_x[0] if self.archive_f.size else self.islands[0].best_x


def _generator(state: Mapping[str, Any]) -> np.random.Generator:
    bg: np.random.BitGenerator = np.random.PCG64()
    bg.state = state
    return np.random.Generator(bg)


def advance(
    evaluate: Callable,
    options: GAOptions,
    dim: int,
    fixed: Mapping[int, float],
    group: Sequence[tuple[GAState, Mapping[str, Any]]],
    generations: int,
    threads: int | None = None,
) -> list[tuple[GAState, Mapping[str, Any]]]:
    """Advance a group of islands by ``generations`` generations, in lockstep.

    Each generation, every island proposes its children from its own generator; the new
    children of the whole group are evaluated in one call of ``evaluate`` (each with its
    island's cutoff when ``options.cutoff_quantile`` is set: ``cutoff`` is then an array,
    one value per genome, NaN for none); then every island accepts its share.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(genomes (m, d)[, cutoff=(m,)]) -> (m,)`` fitness, maximised.
    options : GAOptions
        The GA settings of every island.
    dim : int
        Genome length.
    fixed : mapping of int to float
        Genes held at a value in ``[0, 1]``.
    group : sequence of (GAState, dict)
        The islands: state and generator state.
    generations : int
        Generations to run, ``>= 0``.
    threads : int, optional
        Threads for numba's parallel loops while this runs (on a Dask worker: its share).

    Returns
    -------
    list of (GAState, dict)
        The islands' new states and generator states, in the order given.
    """
    if threads is not None:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))  # type: ignore[attr-defined]
    gens = [GeneticAlgorithm(evaluate, dim, options, _generator(r), fixed=dict(fixed)) for _, r in group]
    states = [s for s, _ in group]
    cut = options.cutoff_quantile is not None
    for _ in range(int(generations)):
        t0 = time.perf_counter()
        props = [ga._propose(s, t0) for ga, s in zip(gens, states, strict=True)]
        sizes = [p.genomes.shape[0] for p in props]
        total = sum(sizes)
        fit = np.empty(0)
        if total:
            genomes = np.concatenate([p.genomes for p in props], axis=0)
            if cut:
                cutoff = np.concatenate(
                    [np.full(k, np.nan if p.cutoff is None else p.cutoff) for k, p in zip(sizes, props, strict=True)]
                )
                fit = gens[0]._call_evaluate(genomes, cutoff)
            else:
                fit = gens[0]._call_evaluate(genomes)
        parts = np.split(fit, np.cumsum(sizes)[:-1]) if props else []
        states = [ga._accept(s, p, f) for ga, s, p, f in zip(gens, states, props, parts, strict=True)]
    return [(s, ga.rng.bit_generator.state) for s, ga in zip(states, gens, strict=True)]


def _trim(state: GAState) -> GAState:
    """The state with its history cut to the last generation (islands keep no long history)."""
    hist = {k: list(v[-1:]) for k, v in state.history.items()}
    return GAState(
        generation=state.generation,
        population=state.population,
        fitness=state.fitness,
        best_x=state.best_x,
        best_fitness=state.best_fitness,
        evaluations=state.evaluations,
        stall=state.stall,
        elapsed_s=state.elapsed_s,
        history=hist,
    )


class IslandSearch:
    """The island model driver: maximises ``evaluate`` over the unit cube.

    Parameters
    ----------
    evaluate : callable
        As for :class:`~pamid.ga.engine.GeneticAlgorithm`; with ``options.cutoff_quantile``
        it must accept ``cutoff`` as an array, one value per genome (NaN: no cutoff).
    dim : int
        Genome length.
    options : GAOptions
        Settings of every island (``population`` is per island) and the run's stop criteria.
    islands : IslandOptions
        The island model's settings.
    seed : int
        Seed of the run: the islands' and the master generator are spawned from it.
    fixed : mapping of int to float, optional
        Genes held at a value.
    initial : numpy.ndarray, optional
        Seed genomes ``(k, d)``, placed in the first island's initial population.
    executor : callable, optional
        ``executor(groups, generations) -> list of advanced groups``: runs :func:`advance`
        on each group of ``(state, rng)`` pairs and returns them in order. The default runs
        all islands as one group in this process; :mod:`pamid.compute` gives one that runs
        them on Dask workers. The result does not depend on it.
    batch_evaluate : callable, optional
        Evaluates the initial and restarted populations (default ``evaluate``; on a
        cluster, one that spreads the batch over the workers). Same values as ``evaluate``.
    """

    def __init__(
        self,
        evaluate: Callable,
        dim: int,
        options: GAOptions,
        islands: IslandOptions,
        seed: int,
        *,
        fixed: Mapping[int, float] | None = None,
        initial: np.ndarray | None = None,
        executor: Callable | None = None,
        batch_evaluate: Callable | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        if not isinstance(islands, IslandOptions):
            raise OptimizerError(f"islands must be IslandOptions, got {type(islands).__name__}", where="ga.islands")
        if islands.migrants >= options.population:
            raise OptimizerError(
                f"migrants ({islands.migrants}) must be fewer than the population ({options.population})",
                where="ga.islands.migrants",
            )
        if options.cutoff_quantile is not None and not _takes_cutoff(evaluate):
            raise OptimizerError(
                "cutoff_quantile is set but evaluate takes no cutoff keyword", where="ga.cutoff_quantile"
            )
        self.evaluate, self.dim, self.options, self.islands = evaluate, int(dim), options, islands
        self.fixed = dict(fixed or {})
        self.initial = initial
        self.clock = clock
        self.executor = executor or self._local
        self.batch_evaluate = batch_evaluate or evaluate
        seqs = np.random.SeedSequence(int(seed)).spawn(islands.count + 1)
        self._seqs = seqs
        # validates dim, fixed and initial once (the engine's own checks)
        self._ga0 = GeneticAlgorithm(
            evaluate, dim, options, np.random.Generator(np.random.PCG64(seqs[0])), fixed=self.fixed, initial=initial
        )
        self._free = self._ga0.free_mask

    # ------------------------------------------------------------------ pieces
    def _local(self, groups, generations):
        return [advance(self.evaluate, self.options, self.dim, self.fixed, g, generations) for g in groups]

    def _fresh(self, i: int, rng: np.random.Generator, generation: int, seeds: bool) -> GAState:
        """Island ``i``'s new population at ``generation`` (evaluated), from ``rng``."""
        ga = GeneticAlgorithm(
            self.batch_evaluate,
            self.dim,
            self.options,
            rng,
            fixed=self.fixed,
            initial=self.initial if seeds else None,
            clock=self.clock,
        )
        s = ga.init()
        s.generation = int(generation)
        s.history = {k: list(v) for k, v in s.history.items()}
        s.history["generation"] = [int(generation)]
        return s

    def _distinct(self, x: np.ndarray, others: np.ndarray) -> bool:
        if others.shape[0] == 0:
            return True
        diff = np.abs(others[:, self._free] - x[self._free]) if self._free.any() else np.zeros((others.shape[0], 1))
        return bool(np.all(diff.max(axis=1) > ARCHIVE_DISTANCE))

    def _archive(self, ax: np.ndarray, af: np.ndarray, cand: list[tuple[np.ndarray, float]]):
        """Merge candidates into the archive: best first, each farther than ARCHIVE_DISTANCE
        from every better member, at most ``islands.archive`` members."""
        pool = [
            (float(f), j, np.asarray(x, dtype=float))
            for j, (x, f) in enumerate([(ax[i], af[i]) for i in range(af.size)] + cand)
            if math.isfinite(f)
        ]
        pool.sort(key=lambda t: (-t[0], t[1]))  # stable: earlier members win ties
        keep_x: list[np.ndarray] = []
        keep_f: list[float] = []
        for f, _, x in pool:
            if len(keep_f) >= self.islands.archive:
                break
            if self._distinct(x, np.array(keep_x).reshape(-1, self.dim)):
                keep_x.append(x)
                keep_f.append(f)
        return np.array(keep_x).reshape(-1, self.dim), np.array(keep_f, dtype=float)

    @staticmethod
    def _pooled(means: Sequence[float], stds: Sequence[float]) -> tuple[float, float]:
        """The run's mean and std from the islands' (equal-sized populations): the mean of
        their means and the pooled spread, over the islands with a finite mean."""
        m = np.asarray(means, dtype=float)
        sd = np.asarray(stds, dtype=float)
        ok = np.isfinite(m) & np.isfinite(sd)
        if not ok.any():
            return math.nan, math.nan
        mean = float(m[ok].mean())
        var = float(np.mean(sd[ok] ** 2 + m[ok] ** 2) - mean * mean)
        return mean, math.sqrt(max(var, 0.0))

    # ------------------------------------------------------------------ public API
    def init(self) -> IslandState:
        """The islands' initial populations (generation 0), evaluated; the seeds given as
        ``initial`` go to the first island."""
        t0 = self.clock()
        islands, rngs = [], []
        for i in range(self.islands.count):
            rng = np.random.Generator(np.random.PCG64(self._seqs[i]))
            islands.append(_trim(self._fresh(i, rng, 0, seeds=(i == 0))))
            rngs.append(rng.bit_generator.state)
        master = np.random.Generator(np.random.PCG64(self._seqs[-1])).bit_generator.state
        ax, af = self._archive(np.empty((0, self.dim)), np.empty(0), [(s.best_x, s.best_fitness) for s in islands])
        ev = sum(s.evaluations for s in islands)
        elapsed = float(self.clock() - t0)
        best = float(af[0]) if af.size else -math.inf
        mean, std = self._pooled([s.history["mean"][-1] for s in islands], [s.history["std"][-1] for s in islands])
        row = {"generation": 0, "best": best, "mean": mean, "std": std, "evaluations": ev, "elapsed_s": elapsed}
        hist = {k: [row[k]] for k in HISTORY_KEYS}
        return IslandState(
            generation=0,
            islands=islands,
            rngs=rngs,
            master=master,
            started=[0] * self.islands.count,
            archive_x=ax,
            archive_f=af,
            evaluations=ev,
            restarts=0,
            stall=0,
            elapsed_s=elapsed,
            history=hist,
            trail=[[] for _ in range(self.islands.count)],
        )

    def next_boundary(self, generation: int) -> int:
        """The first boundary after ``generation``."""
        m = self.islands.migration_every
        return (generation // m + 1) * m

    def step(self, state: IslandState, generations: int | None = None) -> IslandState:
        """Advance all islands by ``generations`` (default: to the next boundary, never past
        it nor past ``options.generations``), then do the boundary's work if one is reached.

        Returns a new state; the input is left untouched.
        """
        t0 = self.clock()
        to_boundary = self.next_boundary(state.generation) - state.generation
        n = to_boundary if generations is None else int(generations)
        n = max(0, min(n, to_boundary, self.options.generations - state.generation))
        group = list(zip(state.islands, state.rngs, strict=True))
        out = self.executor([group], n) if n else [group]
        advanced = [p for g in out for p in g]
        islands = [s for s, _ in advanced]
        rngs = [r for _, r in advanced]
        generation = state.generation + n
        evaluations = state.evaluations + sum(
            s.evaluations - o.evaluations for s, o in zip(islands, state.islands, strict=True)
        )
        # the run's history, one row per generation of this step
        hist = {k: list(v) for k, v in state.history.items()}
        best = state.best_fitness
        stall = state.stall
        for g in range(1, n + 1):
            gen_best = max(s.history["best"][-(n - g + 1)] for s in islands)
            gen_best = gen_best if math.isfinite(gen_best) else -math.inf
            if gen_best > best + self.options.stall_tol:
                stall = 0
            else:
                stall += 1
            best = max(best, gen_best)
            ev = state.evaluations + sum(
                s.history["evaluations"][-(n - g + 1)] - o.evaluations
                for s, o in zip(islands, state.islands, strict=True)
            )
            back = -(n - g + 1)
            mean, std = self._pooled(
                [s.history["mean"][back] for s in islands], [s.history["std"][back] for s in islands]
            )
            row = {
                "generation": state.generation + g,
                "best": best,
                "mean": mean,
                "std": std,
                "evaluations": ev,
                "elapsed_s": state.elapsed_s + (self.clock() - t0) * g / n,
            }
            for k in HISTORY_KEYS:
                hist[k].append(row[k])
        ax, af = self._archive(state.archive_x, state.archive_f, [(s.best_x, s.best_fitness) for s in islands])
        new = IslandState(
            generation=generation,
            islands=[_trim(s) for s in islands],
            rngs=rngs,
            master=state.master,
            started=list(state.started),
            archive_x=ax,
            archive_f=af,
            evaluations=evaluations,
            restarts=state.restarts,
            stall=stall,
            elapsed_s=state.elapsed_s + float(self.clock() - t0),
            history=hist,
            trail=[[list(m) for m in t] for t in state.trail],
        )
        if n and generation % self.islands.migration_every == 0:
            self._boundary(new)
            new.elapsed_s = state.elapsed_s + float(self.clock() - t0)
            new.history["elapsed_s"][-1] = new.elapsed_s
        return new

    def _boundary(self, st: IslandState) -> None:
        """Migration, then restarts, in place."""
        isl = self.islands
        k = isl.count
        if k > 1 and isl.migrants:
            master = _generator(st.master)
            if isl.topology == "ring":
                dest = [(i + 1) % k for i in range(k)]
            else:  # each island sends to another one, drawn uniformly
                dest = [int((i + 1 + master.integers(0, k - 1)) % k) for i in range(k)]
            st.master = master.bit_generator.state
            sent = []
            for i in range(k):  # from the populations before any migrant arrives
                s = st.islands[i]
                top = np.argsort(-s.fitness, kind="stable")[: isl.migrants]
                sent.append((s.population[top].copy(), s.fitness[top].copy()))
            for i in range(k):
                j = dest[i]
                if (
                    isl.restart_after is not None
                    and st.started[j] > 0
                    and st.generation - st.started[j] < isl.restart_after
                ):
                    continue  # a young restarted island explores on its own
                s = st.islands[j]
                worst = np.argsort(s.fitness, kind="stable")[: isl.migrants]
                pop, fit = s.population.copy(), s.fitness.copy()
                pop[worst], fit[worst] = sent[i]
                ib = int(np.argmax(fit))
                best_x, best_f = s.best_x, s.best_fitness
                if fit[ib] > best_f:
                    best_x, best_f = pop[ib].copy(), float(fit[ib])
                st.islands[j] = GAState(
                    generation=s.generation,
                    population=pop,
                    fitness=fit,
                    best_x=best_x,
                    best_fitness=best_f,
                    evaluations=s.evaluations,
                    stall=s.stall,
                    elapsed_s=s.elapsed_s,
                    history=s.history,
                )
        if isl.restart_after is not None and k > 1:
            holder = int(np.argmax([s.best_fitness for s in st.islands]))
            stagnant = self._stagnant(st)
            for i in range(k):
                if i == holder or not stagnant[i] or st.generation - st.started[i] < isl.restart_after:
                    continue
                rng = _generator(st.rngs[i])
                fresh = self._fresh(i, rng, st.generation, seeds=False)
                st.islands[i] = _trim(fresh)
                st.rngs[i] = rng.bit_generator.state
                st.started[i] = st.generation
                if isl.restart_tol > 0:  # the fresh population's best is its first mark
                    st.trail[i] = [[int(st.generation), float(st.islands[i].best_fitness)]]
                st.restarts += 1
                st.evaluations += fresh.evaluations
                st.history["evaluations"][-1] = st.evaluations
            st.archive_x, st.archive_f = self._archive(
                st.archive_x, st.archive_f, [(s.best_x, s.best_fitness) for s in st.islands]
            )

    def _stagnant(self, st: IslandState) -> list[bool]:
        """Which islands a restart may replace (at a boundary): no improvement above
        ``stall_tol`` for ``restart_after`` generations, or with ``restart_tol > 0`` a rise of
        their best of at most ``restart_tol * |best|`` since their boundary ``restart_after``
        generations back (each island's trail is updated here)."""
        isl = self.islands
        assert isl.restart_after is not None
        if isl.restart_tol <= 0:
            return [s.stall >= isl.restart_after for s in st.islands]
        if len(st.trail) != len(st.islands):
            st.trail = [[] for _ in st.islands]
        out = []
        for s, t in zip(st.islands, st.trail, strict=True):
            best = float(s.best_fitness)
            t.append([int(st.generation), best])
            back = [m for m in t if st.generation - m[0] >= isl.restart_after]
            while len(t) > 1 and st.generation - t[1][0] >= isl.restart_after:
                t.pop(0)  # the newest mark at least restart_after back stays first
            if not back or not math.isfinite(best):
                out.append(not math.isfinite(best) and bool(back))
                continue
            out.append(best - back[-1][1] <= isl.restart_tol * abs(best))
        return out

    def stop_reason(self, state: IslandState) -> str | None:
        """Why the run should stop at ``state`` (checked at boundaries and at the last
        generation only, so that it does not depend on how the islands were run), or None."""
        opt = self.options
        at_boundary = state.generation % self.islands.migration_every == 0 or state.generation >= opt.generations
        return Termination(opt).reason(
            state.generation, state.best_fitness, state.elapsed_s, state.stall, settled=at_boundary
        )

    def run(
        self,
        callback: Callable[[IslandState], Any] | None = None,
        *,
        state: IslandState | None = None,
        per_generation: bool = True,
    ) -> GAResult:
        """Run until a stop criterion holds or the callback returns a truthy value.

        Parameters
        ----------
        callback : callable, optional
            ``callback(state)`` after the initial populations and after every step.
        state : IslandState, optional
            Continue from this state (a checkpoint).
        per_generation : bool
            Step one generation at a time (progress every generation); otherwise from
            boundary to boundary (fewer round trips to Dask workers). Same result.

        Returns
        -------
        GAResult
            The run's best genome and history; ``state`` is the best island's
            :class:`GAState` and :attr:`last` holds the final :class:`IslandState`.
        """
        message = None
        success = True
        if state is None:
            state = self.init()
            if callback is not None and callback(state):
                message, success = f"callback: the callback requested a stop at generation {state.generation}", False
        while message is None:
            message = self.stop_reason(state)
            if message is not None:
                break
            state = self.step(state, 1 if per_generation else None)
            if callback is not None and callback(state):
                message, success = f"callback: the callback requested a stop at generation {state.generation}", False
        self.last = state
        if not math.isfinite(state.best_fitness):
            success = False
            message = f"{message}; no individual had a finite fitness"
        holder = int(np.argmax([s.best_fitness for s in state.islands]))
        best_x = state.best_x.copy() if state.archive_f.size else state.islands[holder].best_x.copy()
        return GAResult(
            x=best_x,
            fitness=float(state.best_fitness),
            generations=int(state.generation),
            evaluations=int(state.evaluations),
            elapsed_s=float(state.elapsed_s),
            success=success,
            message=message,
            history={k: list(v) for k, v in state.history.items()},
            state=state.islands[holder],
        )
