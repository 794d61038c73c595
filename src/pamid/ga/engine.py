"""A generic, generational, elitist real-coded genetic algorithm in the unit cube.

The engine knows nothing about the problem: a genome is a vector in ``[0, 1]^d``
(the caller maps it to physical parameters), and fitness, which is *maximised*,
comes from one user function that evaluates a whole batch of genomes at once::

    evaluate(genomes: ndarray (n, d)) -> ndarray (n,)

One generation (:meth:`GeneticAlgorithm.step`) is: copy the ``elite`` best
individuals unchanged; fill the rest by tournament selection, simulated binary
crossover (probability ``pc`` per pair) and polynomial mutation (probability
``pm`` per child); evaluate, in one call, only the children that differ from the
parent they were copied from. The state between generations is an explicit
:class:`GAState`, so a run can be driven step by step, checkpointed and resumed.
"""

from __future__ import annotations

import inspect
import math
import numbers
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pamid.errors import OptimizerError
from pamid.ga.operators import polynomial_mutation, sbx_crossover, tournament_select
from pamid.ga.termination import Termination

__all__ = ["GAOptions", "GAState", "GAResult", "GeneticAlgorithm", "HISTORY_KEYS", "Proposal"]

#: Keys of :attr:`GAState.history`, one list entry per generation (0 = initial).
HISTORY_KEYS = ("generation", "best", "mean", "std", "evaluations", "elapsed_s")

#: ``evaluate(genomes)``, or ``evaluate(genomes, cutoff=...)`` with ``cutoff_quantile``
Evaluate = Callable[..., Any]


# --------------------------------------------------------------------------- options
def _takes_cutoff(fn: Callable) -> bool:
    """Whether ``fn`` accepts a ``cutoff`` keyword."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return "cutoff" in params or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())


def _fmt(value: object) -> str:
    """``repr`` of a value for messages, numpy scalars shown as Python numbers."""
    if isinstance(value, np.generic):
        value = value.item()
    return repr(value)


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(float(value))


@dataclass(frozen=True)
class GAOptions:
    """Settings of the genetic algorithm (validated on construction).

    Parameters
    ----------
    population : int
        Individuals per generation, ``>= 2``. Paper default 500.
    generations : int
        Maximum number of generations after the initial one, ``>= 0``
        (termination criterion). Paper default 1000.
    pc : float
        Probability in ``[0, 1]`` that a mating pair is crossed (SBX). Paper 0.6.
    pm : float
        Probability in ``[0, 1]`` that a child is mutated (polynomial). Paper 0.4.
    elite : int
        Number of best individuals copied unchanged into the next generation
        (never re-evaluated), ``0 <= elite < population``. Paper default 1.
    tournament : int
        Tournament size, ``1 <= tournament <= population``.
    eta_c : float
        SBX distribution index, finite ``>= 0``.
    eta_m : float
        Polynomial mutation distribution index, finite ``>= 0``.
    gene_rate : float or None
        Per-gene mutation probability inside a mutated child, in ``(0, 1]``;
        ``None`` means ``1/d_free``. At least one gene of a mutated child always
        mutates.
    stall_generations : int or None
        Stop after this many consecutive generations in which the best fitness
        did not improve by more than ``stall_tol``; ``None`` disables.
    stall_tol : float
        Improvement threshold of the stall criterion, finite ``>= 0``.
    target_fitness : float or None
        Stop as soon as the best fitness is ``>= target_fitness``.
    max_time_s : float or None
        Wall-clock budget in seconds (``> 0``), measured by the engine's clock
        over :meth:`GeneticAlgorithm.init` and every :meth:`~GeneticAlgorithm.step`.
    cutoff_quantile : float or None
        Early stop of hopeless children, in ``(0, 1)``: each generation's children are
        evaluated as ``evaluate(genomes, cutoff=f)`` with ``f`` this quantile of the
        current population's fitness; the objective may then return, for a child certainly
        below ``f``, any value in ``[its fitness, f)`` (an upper bound) instead of the exact
        fitness. Children above ``f``, and so every elite and the best, stay exact; only
        the order among children below ``f`` may change. ``None`` (default) disables it.
    screen_generations : int
        Generations ranked by the cheaper ``screen`` objective of
        :class:`GeneticAlgorithm` (a float32 simulation), ``>= 0``; 0 (default): none. The
        initial population and the children of generations 1 to ``screen_generations``
        are evaluated by ``screen``; each generation's best newly evaluated child (and the
        initial population's best) is evaluated by ``evaluate`` too, so the reported best
        fitness is always ``evaluate``'s; at generation ``screen_generations`` the whole
        population is evaluated by ``evaluate`` and the rest of the run is exact. While
        screening, the history's ``mean`` and ``std`` are NaN.

    Raises
    ------
    OptimizerError
        If any value is out of range or of the wrong type; the message quotes it.
    """

    population: int = 500
    generations: int = 1000
    pc: float = 0.6
    pm: float = 0.4
    elite: int = 1
    tournament: int = 2
    eta_c: float = 15.0
    eta_m: float = 20.0
    gene_rate: float | None = None
    stall_generations: int | None = None
    stall_tol: float = 0.0
    target_fitness: float | None = None
    max_time_s: float | None = None
    cutoff_quantile: float | None = None
    screen_generations: int = 0

    def __post_init__(self) -> None:
        self._check_operators()
        self._check_termination()

    def _fail(self, name: str, what: str, hint: str | None = None) -> None:
        raise OptimizerError(f"must be {what}, got {_fmt(getattr(self, name))}", where=f"ga.{name}", hint=hint)

    def _put(self, name: str, value: object) -> None:
        object.__setattr__(self, name, value)

    def _check_operators(self) -> None:
        """Population, operators and their rates (ValueError-like one-line errors)."""
        fail, put = self._fail, self._put
        if not _is_int(self.population) or self.population < 2:
            fail("population", "an integer >= 2", "the paper uses 500")
        put("population", int(self.population))
        if not _is_int(self.generations) or self.generations < 0:
            fail("generations", "an integer >= 0", "the paper uses 1000")
        put("generations", int(self.generations))
        for name in ("pc", "pm"):
            value = getattr(self, name)
            if not _is_real(value) or not 0.0 <= float(value) <= 1.0:
                fail(name, "a probability between 0 and 1")
            put(name, float(value))
        if not _is_int(self.elite) or not 0 <= self.elite < self.population:
            fail(
                "elite",
                f"an integer with 0 <= elite < population ({self.population})",
                "the paper keeps 1 elite",
            )
        put("elite", int(self.elite))
        if not _is_int(self.tournament) or not 1 <= self.tournament <= self.population:
            fail(
                "tournament",
                f"an integer with 1 <= tournament <= population ({self.population})",
                "2 (binary tournament) is the usual choice",
            )
        put("tournament", int(self.tournament))
        for name in ("eta_c", "eta_m"):
            value = getattr(self, name)
            if not _is_real(value) or float(value) < 0.0:
                fail(name, "a finite number >= 0", "typical values are 2 to 30")
            put(name, float(value))
        if self.gene_rate is not None:
            if not _is_real(self.gene_rate) or not 0.0 < float(self.gene_rate) <= 1.0:
                fail("gene_rate", "a number in (0, 1] or null", "null means 1/(free genes)")
            put("gene_rate", float(self.gene_rate))

    def _check_termination(self) -> None:
        """The stop criteria, the early cut and the screening."""
        fail, put = self._fail, self._put
        if self.stall_generations is not None:
            if not _is_int(self.stall_generations) or self.stall_generations < 1:
                fail("stall_generations", "an integer >= 1 or null", "null disables it")
            put("stall_generations", int(self.stall_generations))
        if not _is_real(self.stall_tol) or float(self.stall_tol) < 0.0:
            fail("stall_tol", "a finite number >= 0")
        put("stall_tol", float(self.stall_tol))
        if self.target_fitness is not None:
            if not _is_real(self.target_fitness):
                fail("target_fitness", "a finite number or null", "null disables it")
            put("target_fitness", float(self.target_fitness))
        if self.max_time_s is not None:
            if not _is_real(self.max_time_s) or float(self.max_time_s) <= 0.0:
                fail("max_time_s", "a finite number of seconds > 0 or null", "null disables it")
            put("max_time_s", float(self.max_time_s))
        if self.cutoff_quantile is not None:
            if not _is_real(self.cutoff_quantile) or not 0.0 < float(self.cutoff_quantile) < 1.0:
                fail("cutoff_quantile", "a number in (0, 1) or null", "0.5: children below the median may stop early")
            put("cutoff_quantile", float(self.cutoff_quantile))
        if not _is_int(self.screen_generations) or self.screen_generations < 0:
            fail("screen_generations", "an integer >= 0", "0 ranks every generation exactly")
        put("screen_generations", int(self.screen_generations))


# --------------------------------------------------------------------------- state
@dataclass
class GAState:
    """Everything the engine needs between generations (checkpointable).

    Attributes
    ----------
    generation : int
        Generation number, 0 after :meth:`GeneticAlgorithm.init`.
    population : numpy.ndarray
        Genomes, shape ``(N, d)``, in ``[0, 1]``.
    fitness : numpy.ndarray
        Fitness of ``population``, shape ``(N,)``; non-finite values were
        replaced by ``-inf``.
    best_x : numpy.ndarray
        Best genome found so far, shape ``(d,)``.
    best_fitness : float
        Its fitness (``-inf`` if no finite fitness was ever seen).
    evaluations : int
        Cumulative number of genomes passed to ``evaluate``.
    stall : int
        Generations since the best fitness last improved by more than
        ``stall_tol``.
    elapsed_s : float
        Clock time spent in ``init`` and all ``step`` calls so far.
    history : dict of str to list
        One entry per generation (including 0) under :data:`HISTORY_KEYS`:
        ``generation``, ``best`` (best so far), ``mean`` and ``std`` (over the
        finite fitness values of the population, NaN if none), ``evaluations``,
        ``elapsed_s``. Values are plain Python numbers.

    Notes
    -----
    The random generator is not part of the state: to resume bit for bit, save
    and restore ``GeneticAlgorithm.rng.bit_generator.state`` alongside it.
    """

    generation: int
    population: np.ndarray
    fitness: np.ndarray
    best_x: np.ndarray
    best_fitness: float
    evaluations: int
    stall: int
    elapsed_s: float
    history: dict[str, list] = field(default_factory=lambda: {k: [] for k in HISTORY_KEYS})


@dataclass
class GAResult:
    """Outcome of :meth:`GeneticAlgorithm.run`.

    Attributes
    ----------
    x : numpy.ndarray
        Best genome found, shape ``(d,)``, in ``[0, 1]``.
    fitness : float
        Its fitness.
    generations : int
        Generations run (not counting the initial population).
    evaluations : int
        Genomes evaluated in total.
    elapsed_s : float
        Clock time spent in the engine.
    success : bool
        ``True`` if the run ended by one of its termination criteria
        (generations, stall, target, time) with a finite best fitness;
        ``False`` if the callback stopped it or no finite fitness was found.
    message : str
        Why the run stopped; starts with ``generations:``, ``stall:``,
        ``target:``, ``time:`` or ``callback:``.
    history : dict of str to list
        Per-generation statistics (see :class:`GAState`).
    state : GAState
        The final state (to checkpoint or to continue with ``run(state=...)``).
    """

    x: np.ndarray
    fitness: float
    generations: int
    evaluations: int
    elapsed_s: float
    success: bool
    message: str
    history: dict[str, list]
    state: GAState


@dataclass
class Proposal:
    """The children of one generation before they are evaluated (:meth:`GeneticAlgorithm.propose`).

    Attributes
    ----------
    genomes : numpy.ndarray
        The children that differ from their parent, shape ``(m, d)``: the ones to evaluate.
    cutoff : float or None
        The early-stop fitness for them (``options.cutoff_quantile``), or ``None``.
    children, src, new, elite_idx : numpy.ndarray
        All children, their parents' indices, which are new, and the elites' indices.
    t0 : float
        The engine's clock when the generation began (s).
    """

    genomes: np.ndarray
    cutoff: float | None
    children: np.ndarray
    src: np.ndarray
    new: np.ndarray
    elite_idx: np.ndarray
    t0: float


# --------------------------------------------------------------------------- engine
class GeneticAlgorithm:
    """Elitist generational GA maximising ``evaluate`` over the unit cube.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(genomes) -> fitness``: ``genomes`` is a float array of shape
        ``(n, d)`` with values in ``[0, 1]``; it must return ``n`` fitness values
        (larger is better). Non-finite values (NaN, +-inf) count as ``-inf``.
        It is called once for the initial population and at most once per
        generation, with all new genomes of that generation in one batch. With
        ``options.cutoff_quantile`` it is called as ``evaluate(genomes, cutoff=f)``.
    dim : int
        Genome length ``d >= 1``.
    options : GAOptions, optional
        Algorithm settings; default ``GAOptions()`` (the paper's settings).
    rng : numpy.random.Generator
        The only source of randomness (required): the same seed gives the same
        run bit for bit.
    fixed : mapping of int to float, optional
        Gene index -> value in ``[0, 1]``: these genes are held at that value in
        every genome and never touched by the operators.
    initial : numpy.ndarray, optional
        Seed genomes, shape ``(k, d)`` (or ``(d,)`` for one), values in
        ``[0, 1]``, ``k <= population``; they are placed first in the initial
        population (fixed genes are overwritten with their fixed values).
    clock : callable, optional
        Returns the time in seconds; default :func:`time.perf_counter`.
    screen : callable, optional
        A cheaper approximation of ``evaluate`` (same signature, ``cutoff`` included) that
        ranks the first ``options.screen_generations`` generations; only ``evaluate``'s
        values are ever reported (see :class:`GAOptions`).

    Raises
    ------
    OptimizerError
        If any argument is invalid.

    Examples
    --------
    >>> import numpy as np
    >>> def evaluate(x):
    ...     return -np.sum((x - 0.5) ** 2, axis=1)
    >>> ga = GeneticAlgorithm(evaluate, dim=3,
    ...                       options=GAOptions(population=20, generations=5),
    ...                       rng=np.random.default_rng(1))
    >>> state = ga.init()
    >>> while ga.stop_reason(state) is None:
    ...     state = ga.step(state)
    >>> state.generation
    5
    """

    def __init__(
        self,
        evaluate: Evaluate,
        dim: int,
        options: GAOptions = GAOptions(),
        rng: np.random.Generator | None = None,
        fixed: Mapping[int, float] | None = None,
        initial: np.ndarray | None = None,
        clock: Callable[[], float] = time.perf_counter,
        screen: Evaluate | None = None,
    ) -> None:
        if not callable(evaluate):
            raise OptimizerError(
                f"evaluate must be callable, got {type(evaluate).__name__}",
                where="ga.evaluate",
            )
        if not _is_int(dim) or dim < 1:
            raise OptimizerError(f"dim must be an integer >= 1, got {_fmt(dim)}", where="ga.dim")
        if not isinstance(options, GAOptions):
            raise OptimizerError(
                f"options must be a GAOptions, got {type(options).__name__}",
                where="ga.options",
            )
        if rng is None:
            raise OptimizerError(
                "an explicit random generator is required, got rng=None",
                where="ga.rng",
                hint="pass rng=numpy.random.default_rng(seed) so that runs are reproducible",
            )
        if not isinstance(rng, np.random.Generator):
            raise OptimizerError(
                f"rng must be a numpy.random.Generator, got {type(rng).__name__} {rng!r}",
                where="ga.rng",
                hint="pass rng=numpy.random.default_rng(seed)",
            )
        if not callable(clock):
            raise OptimizerError(f"clock must be callable, got {type(clock).__name__}", where="ga.clock")
        if options.cutoff_quantile is not None and not _takes_cutoff(evaluate):
            raise OptimizerError(
                "cutoff_quantile is set but evaluate does not take a cutoff= argument",
                where="ga.cutoff_quantile",
                hint="remove cutoff_quantile, or give evaluate a cutoff keyword (see GAOptions)",
            )
        if screen is not None and not callable(screen):
            raise OptimizerError(f"screen must be callable, got {type(screen).__name__}", where="ga.screen")
        if options.screen_generations and screen is None:
            raise OptimizerError(
                "screen_generations is set but no screen objective is given",
                where="ga.screen_generations",
                hint="pass screen=..., or set screen_generations to 0",
            )
        self._evaluate = evaluate
        self._screen = screen
        self._dim = int(dim)
        self._options = options
        self._rng = rng
        self._clock = clock
        self._fixed_idx, self._fixed_val = _check_fixed(fixed, self._dim)
        self._free = np.ones(self._dim, dtype=bool)
        self._free[self._fixed_idx] = False
        self._initial = self._check_initial(initial)

    # ------------------------------------------------------------------ properties
    @property
    def rng(self) -> np.random.Generator:
        """numpy.random.Generator: the generator all randomness is drawn from."""
        return self._rng

    @property
    def options(self) -> GAOptions:
        """GAOptions: the settings of this run."""
        return self._options

    @property
    def dim(self) -> int:
        """int: genome length."""
        return self._dim

    @property
    def free_mask(self) -> np.ndarray:
        """numpy.ndarray: boolean ``(d,)``, ``False`` for fixed genes (a copy)."""
        return self._free.copy()

    # ------------------------------------------------------------------ internals
    def _check_initial(self, initial: np.ndarray | None) -> np.ndarray:
        d, n = self._dim, self._options.population
        if initial is None:
            return np.empty((0, d))
        seeds = np.array(initial, dtype=float)
        if seeds.ndim == 1:
            seeds = seeds[None, :]
        if seeds.ndim != 2 or seeds.shape[1] != d:
            raise OptimizerError(
                f"initial must have shape (k, {d}), got {np.shape(initial)}",
                where="ga.initial",
            )
        if seeds.shape[0] > n:
            raise OptimizerError(
                f"initial has {seeds.shape[0]} seed genomes, more than the population ({n})",
                where="ga.initial",
                hint="pass at most `population` seeds or enlarge the population",
            )
        bad = ~np.isfinite(seeds) | (seeds < 0.0) | (seeds > 1.0)
        if bad.any():
            row, col = np.argwhere(bad)[0]
            raise OptimizerError(
                f"seed genome {row} gene {col} is {_fmt(seeds[row, col])}, outside [0, 1]",
                where="ga.initial",
                hint="seeds are unit-cube genomes; map physical values to [0, 1] first",
            )
        seeds[:, self._fixed_idx] = self._fixed_val
        return seeds

    def _screening(self, generation: int) -> bool:
        """Whether the children of ``generation`` (0: the initial population) are screened."""
        return generation < self._options.screen_generations

    def _call_evaluate(
        self, genomes: np.ndarray, cutoff: float | np.ndarray | None = None, screened: bool = False
    ) -> np.ndarray:
        fn = self._screen if screened and self._screen is not None else self._evaluate
        out = fn(genomes) if cutoff is None else fn(genomes, cutoff=cutoff)
        try:
            fit = np.asarray(out, dtype=float)
        except (TypeError, ValueError) as exc:
            raise OptimizerError(
                f"evaluate returned {type(out).__name__}, not an array of numbers ({exc})",
                where="ga.evaluate",
            ) from exc
        n = genomes.shape[0]
        if fit.shape != (n,):
            raise OptimizerError(
                f"evaluate must return shape ({n},) for {n} genomes, got shape {fit.shape}",
                where="ga.evaluate",
                hint="return one fitness value per row of the batch",
            )
        return np.where(np.isfinite(fit), fit, -np.inf)

    def _check_state(self, state: GAState) -> None:
        n, d = self._options.population, self._dim
        if not isinstance(state, GAState):
            raise OptimizerError(f"state must be a GAState, got {type(state).__name__}", where="ga.state")
        if np.shape(state.population) != (n, d) or np.shape(state.fitness) != (n,):
            raise OptimizerError(
                f"state has population shape {np.shape(state.population)} and fitness "
                f"shape {np.shape(state.fitness)}, expected ({n}, {d}) and ({n},)",
                where="ga.state",
                hint="resume only with the options and dimension the state was made with",
            )

    @staticmethod
    def _stats(fitness: np.ndarray) -> tuple[float, float]:
        finite = fitness[np.isfinite(fitness)]
        if finite.size == 0:
            return math.nan, math.nan
        return float(finite.mean()), float(finite.std())

    @staticmethod
    def _append_history(history: dict[str, list], state_row: dict[str, Any]) -> dict[str, list]:
        new = {k: list(history.get(k, [])) for k in HISTORY_KEYS}
        for k in HISTORY_KEYS:
            new[k].append(state_row[k])
        return new

    # ------------------------------------------------------------------ public API
    def init(self) -> GAState:
        """Create and evaluate the initial population (generation 0).

        The seeds given as ``initial`` come first, the rest is uniform random in
        the unit cube; fixed genes are set to their values. The whole population
        is evaluated in one call.

        Returns
        -------
        GAState
            The state at generation 0.
        """
        t0 = self._clock()
        n, d = self._options.population, self._dim
        k = self._initial.shape[0]
        pop = np.empty((n, d))
        pop[:k] = self._initial
        pop[k:] = self._rng.random((n - k, d))
        pop[:, self._fixed_idx] = self._fixed_val
        screened = self._screening(0)
        fit = self._call_evaluate(pop.copy(), screened=screened)
        ib = int(np.argmax(fit))
        mean, std = (math.nan, math.nan) if screened else self._stats(fit)
        best = float(fit[ib])
        evaluations = n
        if screened:  # the reported best is the exact fitness of the screened best
            best = float(self._call_evaluate(pop[ib : ib + 1].copy())[0])
            evaluations += 1
        elapsed = float(self._clock() - t0)
        row = {
            "generation": 0,
            "best": best,
            "mean": mean,
            "std": std,
            "evaluations": evaluations,
            "elapsed_s": elapsed,
        }
        return GAState(
            generation=0,
            population=pop,
            fitness=fit,
            best_x=pop[ib].copy(),
            best_fitness=best,
            evaluations=evaluations,
            stall=0,
            elapsed_s=elapsed,
            history=self._append_history({}, row),
        )

    def step(self, state: GAState) -> GAState:
        """Advance one generation; the input state is left untouched.

        The ``elite`` best individuals are copied unchanged (with their fitness).
        The remaining ``population - elite`` children come from pairs of parents
        chosen by tournament selection, crossed by bounded SBX with probability
        ``pc`` per pair and mutated by bounded polynomial mutation with
        probability ``pm`` per child. Children that ended up identical to the
        parent they descend from keep that parent's fitness; all other children
        are evaluated together in one call to ``evaluate`` (no call if there are
        none).

        ``step`` is :meth:`propose`, one call of ``evaluate`` on the proposal's new
        genomes, then :meth:`accept`; a driver that runs several populations side by
        side (:mod:`pamid.ga.islands`) calls the two halves itself to evaluate the
        children of all of them in one batch.

        Parameters
        ----------
        state : GAState
            The current state (from :meth:`init` or a previous :meth:`step`).

        Returns
        -------
        GAState
            A new state, one generation later.
        """
        t0 = self._clock()
        prop = self._propose(state, t0)
        screened = self._screening(int(state.generation))
        fit = self._call_evaluate(prop.genomes, prop.cutoff, screened) if prop.genomes.shape[0] else np.empty(0)
        return self._accept(state, prop, fit)

    def propose(self, state: GAState) -> Proposal:
        """The first half of :meth:`step`: the next generation's children, drawn from the
        generator, and which of them need evaluating.

        Parameters
        ----------
        state : GAState
            The current state.

        Returns
        -------
        Proposal
            ``genomes`` (the children to evaluate, ``(m, d)``) and ``cutoff`` (the fitness
            below which they may stop early, or ``None``), with what :meth:`accept` needs.
        """
        return self._propose(state, self._clock())

    def _propose(self, state: GAState, t0: float) -> Proposal:
        self._check_state(state)
        opt = self._options
        pop = np.asarray(state.population, dtype=float)
        fit = np.asarray(state.fitness, dtype=float)
        fit = np.where(np.isfinite(fit), fit, -np.inf)
        n, d = pop.shape
        n_elite = opt.elite
        n_off = n - n_elite

        order = np.argsort(-fit, kind="stable")
        elite_idx = order[:n_elite]

        n_pairs = (n_off + 1) // 2
        parents = tournament_select(fit, 2 * n_pairs, opt.tournament, self._rng)
        p1 = pop[parents[0::2]]
        p2 = pop[parents[1::2]]
        c1, c2, _ = sbx_crossover(p1, p2, opt.eta_c, opt.pc, self._rng, self._free)
        children = np.empty((2 * n_pairs, d))
        children[0::2] = c1
        children[1::2] = c2
        children = children[:n_off]
        src = parents[:n_off]
        children, _ = polynomial_mutation(children, opt.eta_m, opt.pm, opt.gene_rate, self._rng, self._free)
        children[:, self._fixed_idx] = self._fixed_val

        new = np.any(children != pop[src], axis=1)
        cutoff = None
        if np.any(new) and opt.cutoff_quantile is not None:
            finite = fit[np.isfinite(fit)]
            if finite.size:
                cutoff = float(np.quantile(finite, opt.cutoff_quantile))
        return Proposal(
            genomes=children[new], cutoff=cutoff, children=children, src=src, new=new, elite_idx=elite_idx, t0=t0
        )

    def accept(self, state: GAState, proposal: Proposal, fitness: np.ndarray) -> GAState:
        """The second half of :meth:`step`: the next state from a :meth:`propose` of
        ``state`` and the fitness of the proposal's genomes.

        Parameters
        ----------
        state : GAState
            The state the proposal was made from.
        proposal : Proposal
            What :meth:`propose` returned.
        fitness : numpy.ndarray
            Fitness of ``proposal.genomes``, shape ``(m,)``; non-finite values count as
            ``-inf``.

        Returns
        -------
        GAState
            A new state, one generation later; its clock time counts from the proposal.
        """
        got = np.asarray(fitness, dtype=float)
        n_new = int(np.count_nonzero(proposal.new))
        if got.shape != (n_new,):
            raise OptimizerError(f"accept needs {n_new} fitness values, got shape {got.shape}", where="ga.accept")
        return self._accept(state, proposal, got)

    def _accept(self, state: GAState, proposal: Proposal, fitness: np.ndarray) -> GAState:
        opt = self._options
        pop = np.asarray(state.population, dtype=float)
        fit = np.asarray(state.fitness, dtype=float)
        fit = np.where(np.isfinite(fit), fit, -np.inf)
        children, src, new, elite_idx = proposal.children, proposal.src, proposal.new, proposal.elite_idx
        child_fit = fit[src].copy()
        n_new = int(np.count_nonzero(new))
        if n_new:
            got = np.asarray(fitness, dtype=float)
            child_fit[new] = np.where(np.isfinite(got), got, -np.inf)

        new_pop = np.concatenate([pop[elite_idx], children], axis=0)
        new_fit = np.concatenate([fit[elite_idx], child_fit])
        ib = int(np.argmax(new_fit))
        gen_best = float(new_fit[ib])
        generation = int(state.generation) + 1
        exact = 0  # evaluations of `evaluate` while screening
        screened = self._screening(generation - 1)
        if screened and not self._screening(generation):
            # the screening ends: the whole population is ranked exactly from here on
            new_fit = self._call_evaluate(new_pop.copy())
            exact = new_fit.shape[0]
            ib = int(np.argmax(new_fit))
            gen_best = float(new_fit[ib])
        elif screened:
            # a newly evaluated child leads: the best is what `evaluate` says of it; an
            # elite that leads was the previous generation's (already weighed)
            j = ib - len(elite_idx)
            gen_best = -math.inf
            if j >= 0 and new[j]:
                gen_best = float(self._call_evaluate(new_pop[ib : ib + 1].copy())[0])
                exact = 1
        best_fitness = float(state.best_fitness)
        best_x = np.array(state.best_x, dtype=float, copy=True)
        stall = int(state.stall) + 1
        if gen_best > best_fitness + opt.stall_tol:
            stall = 0
        if gen_best > best_fitness:
            best_fitness = gen_best
            best_x = new_pop[ib].copy()

        evaluations = int(state.evaluations) + n_new + exact
        elapsed = float(state.elapsed_s) + float(self._clock() - proposal.t0)
        mean, std = (math.nan, math.nan) if self._screening(generation) else self._stats(new_fit)
        row = {
            "generation": generation,
            "best": best_fitness,
            "mean": mean,
            "std": std,
            "evaluations": evaluations,
            "elapsed_s": elapsed,
        }
        return GAState(
            generation=generation,
            population=new_pop,
            fitness=new_fit,
            best_x=best_x,
            best_fitness=best_fitness,
            evaluations=evaluations,
            stall=stall,
            elapsed_s=elapsed,
            history=self._append_history(state.history, row),
        )

    def stop_reason(self, state: GAState) -> str | None:
        """Say why the run should stop at ``state``, or ``None`` to go on.

        Criteria are checked in this order: target fitness, generations, wall
        clock time, stall.

        Parameters
        ----------
        state : GAState
            The current state.

        Returns
        -------
        str or None
            A one-line message starting with ``target:``, ``generations:``,
            ``time:`` or ``stall:``; ``None`` if no criterion is met.
        """
        return Termination(self._options).reason(state.generation, state.best_fitness, state.elapsed_s, state.stall)

    def run(
        self,
        callback: Callable[[GAState], Any] | None = None,
        *,
        state: GAState | None = None,
    ) -> GAResult:
        """Run until a termination criterion is met or the callback asks to stop.

        Parameters
        ----------
        callback : callable, optional
            ``callback(state)`` is called after the initial population and after
            every generation; a truthy return value stops the run (``success``
            is then ``False`` and the message starts with ``callback:``).
        state : GAState, optional
            Continue from this state (e.g. a checkpoint) instead of calling
            :meth:`init`; the callback is not called for it again.

        Returns
        -------
        GAResult
            The best genome and how the run went.
        """
        if callback is not None and not callable(callback):
            raise OptimizerError(
                f"callback must be callable or None, got {type(callback).__name__}",
                where="ga.callback",
            )
        message: str | None = None
        success = True
        if state is None:
            state = self.init()
            if callback is not None and callback(state):
                message = f"callback: the callback requested a stop at generation {state.generation}"
                success = False
        else:
            self._check_state(state)
        while message is None:
            message = self.stop_reason(state)
            if message is not None:
                break
            state = self.step(state)
            if callback is not None and callback(state):
                message = f"callback: the callback requested a stop at generation {state.generation}"
                success = False
        if not math.isfinite(state.best_fitness):
            success = False
            message = f"{message}; no individual had a finite fitness"
        return GAResult(
            x=state.best_x.copy(),
            fitness=float(state.best_fitness),
            generations=int(state.generation),
            evaluations=int(state.evaluations),
            elapsed_s=float(state.elapsed_s),
            success=success,
            message=message,
            history={k: list(v) for k, v in state.history.items()},
            state=state,
        )


def _check_fixed(fixed: Mapping[int, float] | None, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate ``fixed`` and return sorted (indices, values) arrays."""
    if fixed is None:
        return np.empty(0, dtype=np.intp), np.empty(0)
    if not isinstance(fixed, Mapping):
        raise OptimizerError(
            f"fixed must be a mapping gene index -> value, got {type(fixed).__name__}",
            where="ga.fixed",
        )
    idx, val = [], []
    for key in sorted(fixed, key=lambda k: (not _is_int(k), k if _is_int(k) else 0)):
        value = fixed[key]
        if not _is_int(key) or not 0 <= key < dim:
            raise OptimizerError(
                f"fixed gene index must be an integer in [0, {dim - 1}], got {_fmt(key)}",
                where="ga.fixed",
            )
        if not _is_real(value) or not 0.0 <= float(value) <= 1.0:
            raise OptimizerError(
                f"fixed gene {key} has value {_fmt(value)}, outside [0, 1]",
                where="ga.fixed",
                hint="fixed values are unit-cube genes; map physical values to [0, 1] first",
            )
        idx.append(int(key))
        val.append(float(value))
    return np.asarray(idx, dtype=np.intp), np.asarray(val, dtype=float)
