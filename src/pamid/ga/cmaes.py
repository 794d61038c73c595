"""CMA-ES with IPOP restarts as the global search (``ga.method: cma-es``).

A covariance-matrix-adaptation evolution strategy (the ``cma`` package's
:class:`cma.CMAEvolutionStrategy`) samples a whole generation from a Gaussian over the free
genes of the unit cube, evaluates it in one call of ``evaluate`` (so a vectorised simulator
fills its lanes) and moves the Gaussian's mean, step size and covariance towards the better
half. It learns the correlations between parameters that make the curved valleys of
grey-box fits (a tank's level scale, a joint's inertia against its damping), which a GA's
crossover cuts across. When a run stops (its step size or its fitness range collapses, or
it stagnates), the search restarts from a fresh random mean with a population
``incpopsize`` times larger (IPOP: Auger and Hansen, "A restart CMA evolution strategy with
increasing population size", CEC 2005), which explores more widely each time.

Determinism and resumption: every random number comes from one
``numpy.random.Generator`` seeded by the run's seed (the start points, and CMA-ES's samples
through its ``randn`` option). Given the seed, the strategy is a function of the fitness
values it is told, so its state is kept as those values: a checkpoint holds every
generation's fitness (no pickled objects), and a resumed run tells them to a fresh strategy
again, without simulating, which rebuilds the strategy and the generator bit for bit.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pamid.errors import CheckpointError, OptimizerError
from pamid.ga.engine import HISTORY_KEYS, GAOptions, GAResult, GAState, _check_fixed
from pamid.ga.termination import Termination

__all__ = ["CMAOptions", "CMAState", "CMASearch"]

#: the loss CMA-ES is told for a candidate without a finite fitness
WORST_LOSS = 1e300
#: the largest population a restart grows to (IPOP's growth stops there)
MAX_POPSIZE = 100_000


@dataclass(frozen=True)
class CMAOptions:
    """Settings of the CMA-ES search (unit-cube coordinates).

    Attributes
    ----------
    sigma0 : float
        Initial step size, as a fraction of every parameter's range (0 < sigma0 <= 1).
    popsize : int or None
        Candidates per generation of the first run; None: CMA-ES's default ``4 + floor(3 ln n)``
        for ``n`` free genes.
    restarts : int
        Restarts after the first run (each from a fresh random mean).
    incpopsize : float
        Factor on the population at each restart (IPOP; 1: the same population).
    restart_after : int or None
        With a value: a run also ends when its best rose by at most ``restart_tol`` times
        itself over its last ``restart_after`` generations (one creeping towards a poor
        optimum); None: only CMA-ES's own criteria end a run.
    restart_tol : float
        That fraction (0 <= restart_tol < 1).
    """

    sigma0: float = 0.3
    popsize: int | None = None
    restarts: int = 9
    incpopsize: float = 2.0
    restart_after: int | None = None
    restart_tol: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.sigma0, bool) or not (isinstance(self.sigma0, (int, float)) and 0 < float(self.sigma0) <= 1):
            raise OptimizerError(f"sigma0 must be in (0, 1], got {self.sigma0!r}", where="ga.cma.sigma0")
        if self.popsize is not None and (
            isinstance(self.popsize, bool) or not isinstance(self.popsize, int) or not 2 <= self.popsize <= MAX_POPSIZE
        ):
            raise OptimizerError(
                f"popsize must be an integer in [2, {MAX_POPSIZE}], got {self.popsize!r}", where="ga.cma.popsize"
            )
        if isinstance(self.restarts, bool) or not isinstance(self.restarts, int) or self.restarts < 0:
            raise OptimizerError(f"restarts must be an integer >= 0, got {self.restarts!r}", where="ga.cma.restarts")
        if self.restart_after is not None and (not isinstance(self.restart_after, int) or self.restart_after < 1):
            raise OptimizerError(
                f"restart_after must be an integer >= 1 or None, got {self.restart_after!r}",
                where="ga.cma.restart_after",
            )
        if not (isinstance(self.restart_tol, (int, float)) and 0 <= float(self.restart_tol) < 1):
            raise OptimizerError(f"restart_tol must be in [0, 1), got {self.restart_tol!r}", where="ga.cma.restart_tol")
        if self.restart_tol > 0 and self.restart_after is None:
            raise OptimizerError(
                "restart_tol needs restart_after (the generations it is measured over)", where="ga.cma.restart_tol"
            )
        if not (isinstance(self.incpopsize, (int, float)) and 1 <= float(self.incpopsize) <= 10):
            raise OptimizerError(f"incpopsize must be in [1, 10], got {self.incpopsize!r}", where="ga.cma.incpopsize")


@dataclass
class CMAState:
    """Everything a CMA-ES run needs between generations (checkpointable).

    Attributes
    ----------
    generation : int
        CMA-ES generations over all runs so far.
    told : list of ndarray
        The fitness of every generation so far, in order (non-finite as ``-inf``): with the
        seed, they determine the strategy's state.
    best_x : ndarray, shape (d,)
        Best genome so far.
    best_fitness : float
        Its fitness (``-inf`` if none was finite).
    evaluations : int
        Genomes evaluated.
    stall : int
        Generations since the best improved by more than ``stall_tol``.
    elapsed_s : float
        Clock time of all generations so far (s).
    restart : int
        The run of the last generation (0: the first).
    history : dict of str to list
        One entry per generation under :data:`~pamid.ga.engine.HISTORY_KEYS` (``mean`` and
        ``std`` over the generation's finite fitness values).
    digest : str
        SHA-256 of the last generation's candidates: a resumed run checks that its replay
        asked for the same ones (another ``cma`` or numpy may not).
    """

    generation: int
    told: list[np.ndarray]
    best_x: np.ndarray
    best_fitness: float
    evaluations: int
    stall: int
    elapsed_s: float
    restart: int = 0
    history: dict[str, list] = field(default_factory=lambda: {k: [] for k in HISTORY_KEYS})
    digest: str = ""


class _Normal:
    """CMA-ES's ``randn``: standard normal samples from the run's generator."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


class CMASearch:
    """CMA-ES with IPOP restarts over ``[0, 1]^dim``, maximising ``evaluate``.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(genomes (n, d)) -> (n,)`` fitness, higher is better; called once per
        generation.
    dim : int
        Genes.
    options : GAOptions
        Its termination settings: ``generations`` (CMA-ES generations over all runs),
        ``stall_generations`` and ``stall_tol``, ``target_fitness`` and ``max_time_s``; the
        GA's operators are not used.
    cma : CMAOptions
        Step size, population and restarts.
    seed : int
        Seed of the run's ``numpy.random.Generator``.
    fixed : mapping of int to float, optional
        Genes held at a value in ``[0, 1]``.
    initial : ndarray, shape (k, d), optional
        The first run starts from ``initial[0]`` (clipped to the cube) instead of a random mean.
    """

    def __init__(
        self,
        evaluate: Callable[[np.ndarray], Any],
        dim: int,
        options: GAOptions,
        cma: CMAOptions,
        seed: int,
        *,
        fixed: Mapping[int, float] | None = None,
        initial: np.ndarray | None = None,
    ):
        if not callable(evaluate):
            raise OptimizerError(f"evaluate must be callable, got {type(evaluate).__name__}", where="ga.evaluate")
        self.evaluate = evaluate
        self.dim = int(dim)
        self.options = options
        self.cma = cma
        self.seed = int(seed)
        self._fixed_idx, self._fixed_val = _check_fixed(fixed, self.dim)
        self.free = np.setdiff1d(np.arange(self.dim), self._fixed_idx)
        self.initial = None if initial is None else self._check_initial(initial)
        #: the state at the end of the last :meth:`run` (to checkpoint)
        self.last: CMAState | None = None
        if self.free.size < 2:
            raise OptimizerError(
                f"CMA-ES needs at least 2 free genes, the problem has {self.free.size}",
                where="ga.method",
                hint="use method: ga for a problem with fewer free parameters",
            )

    def _check_initial(self, initial: np.ndarray) -> np.ndarray:
        seeds = np.atleast_2d(np.array(initial, dtype=float))
        if seeds.ndim != 2 or seeds.shape[1] != self.dim or seeds.shape[0] == 0:
            raise OptimizerError(
                f"initial must have shape (k, {self.dim}), got {np.shape(initial)}", where="ga.initial"
            )
        if not (np.isfinite(seeds).all() and (seeds >= 0).all() and (seeds <= 1).all()):
            raise OptimizerError(
                "initial genomes must lie in the unit cube [0, 1]",
                where="ga.initial",
                hint="seeds are unit-cube genomes; map physical values to [0, 1] first",
            )
        return seeds

    # ------------------------------------------------------------------ the strategy
    def popsize(self, restart: int) -> int:
        """Candidates per generation of run ``restart`` (0: the first), at most
        :data:`MAX_POPSIZE`."""
        n = self.free.size
        base = self.cma.popsize or 4 + int(3 * math.log(n))
        grown = base * float(self.cma.incpopsize) ** min(restart, 200)
        return int(min(MAX_POPSIZE, max(2, round(grown))))

    def _strategy(self, rng: np.random.Generator, restart: int):
        import cma

        if restart == 0 and self.initial is not None:
            x0 = self.initial[0, self.free]
        else:
            x0 = rng.random(self.free.size)
        opts = {
            "bounds": [0.0, 1.0],
            "popsize": self.popsize(restart),
            "seed": int(rng.integers(1, 2**31 - 1)),
            "randn": _Normal(rng),
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "tolfun": 1e-11,
            "tolx": 1e-11,
            "signals_filename": "",  # never read cma_signals.in from the working directory (None means the default)
        }
        return cma.CMAEvolutionStrategy(x0.tolist(), float(self.cma.sigma0), opts)

    def _genomes(self, zs: list) -> np.ndarray:
        g = np.empty((len(zs), self.dim))
        g[:, self._fixed_idx] = self._fixed_val
        g[:, self.free] = np.clip(np.asarray(zs, dtype=float), 0.0, 1.0)
        return g

    def _stagnant(self, trail: list[float]) -> bool:
        """Whether the current run's best rose by at most ``restart_tol`` of itself over its
        last ``restart_after`` generations (then it ends and the next one starts)."""
        k = self.cma.restart_after
        if k is None or len(trail) <= k:
            return False
        now, then = trail[-1], trail[-1 - k]
        if not math.isfinite(now):
            return False
        return now - then <= self.cma.restart_tol * abs(now) if math.isfinite(then) else False

    @staticmethod
    def _losses(f: np.ndarray) -> list[float]:
        return [float(-v) if math.isfinite(v) else WORST_LOSS for v in f]

    def _stop_reason(self, state: CMAState, elapsed: float) -> str | None:
        return Termination(self.options).reason(state.generation, state.best_fitness, elapsed, state.stall)

    # ------------------------------------------------------------------ the run
    def run(self, callback: Callable[[CMAState], Any] | None = None, *, state: CMAState | None = None) -> GAResult:
        """Run until a termination criterion is met, the restarts are used up, or the
        callback asks to stop (after every generation; a truthy return stops).

        ``state`` continues a checkpoint: its told fitness values are replayed into fresh
        strategies (no evaluations), then the run goes on from there.
        """
        rng = np.random.default_rng(self.seed)
        if state is None:
            state = CMAState(
                generation=0,
                told=[],
                best_x=np.full(self.dim, 0.5),
                best_fitness=-math.inf,
                evaluations=0,
                stall=0,
                elapsed_s=0.0,
            )
            state.best_x[self._fixed_idx] = self._fixed_val
        replay = deque(state.told)
        check = state.digest if replay else ""
        restart = 0
        message: str | None = None
        success = True
        t0 = time.perf_counter()
        elapsed0 = state.elapsed_s
        while message is None:
            es = self._strategy(rng, restart)
            with np.errstate(all="ignore"):
                trail: list[float] = []  # this run's best after each of its generations
                while not es.stop() and not self._stagnant(trail):
                    zs = es.ask()
                    if replay:
                        f = np.asarray(replay.popleft(), dtype=float)
                        if f.shape != (len(zs),):
                            raise _diverged(f"a generation of {f.size} candidates where the strategy asks {len(zs)}")
                        if not replay and check and _digest(zs) != check:
                            raise _diverged("its last generation's candidates differ from the strategy's")
                        es.tell(zs, self._losses(f))
                        trail.append(max(trail[-1] if trail else -math.inf, float(np.max(f))))
                        continue
                    message = self._stop_reason(state, elapsed0 + time.perf_counter() - t0)
                    if message is not None:
                        break
                    genomes = self._genomes(zs)
                    out = np.asarray(self.evaluate(genomes.copy()), dtype=float).reshape(-1)
                    if out.shape != (len(zs),):
                        raise OptimizerError(
                            f"evaluate must return {len(zs)} values, got shape {out.shape}", where="ga.evaluate"
                        )
                    f = np.where(np.isfinite(out), out, -np.inf)
                    digest = _digest(zs)
                    es.tell(zs, self._losses(f))
                    state.digest = digest
                    trail.append(max(trail[-1] if trail else -math.inf, float(np.max(f))))
                    self._record(state, genomes, f, restart, elapsed0 + time.perf_counter() - t0)
                    if callback is not None and callback(state):
                        message = f"callback: the callback requested a stop at generation {state.generation}"
                        success = False
                        break
            if message is None:  # this run stopped by itself: the next one, larger
                restart += 1
                if restart > self.cma.restarts:
                    if replay:
                        raise _diverged("it holds more generations than the strategy's runs take")
                    message = (
                        f"restarts: the {self.cma.restarts} restarts are used up (at generation {state.generation})"
                    )
        if not math.isfinite(state.best_fitness):
            success = False
            message = f"{message}; no individual had a finite fitness"
        self.last = state
        ga_state = GAState(
            generation=state.generation,
            population=state.best_x[None, :].copy(),
            fitness=np.array([state.best_fitness]),
            best_x=state.best_x.copy(),
            best_fitness=float(state.best_fitness),
            evaluations=int(state.evaluations),
            stall=int(state.stall),
            elapsed_s=float(state.elapsed_s),
            history={k: list(v) for k, v in state.history.items()},
        )
        return GAResult(
            x=state.best_x.copy(),
            fitness=float(state.best_fitness),
            generations=int(state.generation),
            evaluations=int(state.evaluations),
            elapsed_s=float(state.elapsed_s),
            success=success,
            message=str(message),
            history={k: list(v) for k, v in state.history.items()},
            state=ga_state,
        )

    def _record(self, state: CMAState, genomes: np.ndarray, f: np.ndarray, restart: int, elapsed: float) -> None:
        """Add one evaluated generation to ``state``."""
        state.told.append(f.copy())
        state.generation += 1
        state.evaluations += int(f.size)
        state.elapsed_s = float(elapsed)
        state.restart = restart
        ib = int(np.argmax(f))
        state.stall = 0 if f[ib] > state.best_fitness + self.options.stall_tol else state.stall + 1
        if f[ib] > state.best_fitness:
            state.best_fitness = float(f[ib])
            state.best_x = genomes[ib].copy()
        fin = f[np.isfinite(f)]
        h = state.history
        h["generation"].append(int(state.generation))
        h["best"].append(float(state.best_fitness))
        h["mean"].append(float(np.mean(fin)) if fin.size else math.nan)
        h["std"].append(float(np.std(fin)) if fin.size else math.nan)
        h["evaluations"].append(int(state.evaluations))
        h["elapsed_s"].append(float(elapsed))


def _digest(zs) -> str:
    """SHA-256 (hex) of one generation's candidates."""
    return hashlib.sha256(np.ascontiguousarray(np.asarray(zs, dtype=float)).tobytes()).hexdigest()


def _diverged(what: str) -> CheckpointError:
    return CheckpointError(
        f"the CMA-ES checkpoint does not replay: {what}",
        where="ga.resume",
        hint="it was written by another version of pamid, cma or numpy, or is damaged; start afresh with --force",
    )
