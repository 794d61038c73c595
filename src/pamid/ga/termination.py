"""When a search stops: one set of criteria for the GA, the islands and CMA-ES.

The criteria are :class:`~pamid.ga.engine.GAOptions`'s: a target fitness, a number of
generations, a wall-clock budget and a stall (no improvement beyond ``stall_tol`` for
``stall_generations`` generations). Each message starts with the criterion's name
(``target:``, ``generations:``, ``time:``, ``stall:``), which results and reports keep.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

__all__ = ["Termination"]


class Criteria(Protocol):
    """What :class:`Termination` reads of the search's options (a :class:`~pamid.ga.engine.GAOptions`)."""

    @property
    def target_fitness(self) -> float | None: ...
    @property
    def generations(self) -> int: ...
    @property
    def max_time_s(self) -> float | None: ...
    @property
    def stall_generations(self) -> int | None: ...
    @property
    def stall_tol(self) -> float: ...


@dataclass(frozen=True)
class Termination:
    """The stop criteria of a search, checked in the order target, generations, time, stall.

    Parameters
    ----------
    options : GAOptions
        ``target_fitness``, ``generations``, ``max_time_s``, ``stall_generations`` and
        ``stall_tol`` (fitness units, s, generations).
    """

    options: Criteria

    def reason(
        self, generation: int, best_fitness: float, elapsed_s: float, stall: int, *, settled: bool = True
    ) -> str | None:
        """Why the search stops after ``generation``, or None to go on.

        Parameters
        ----------
        generation : int
            Generations done.
        best_fitness : float
            The best fitness so far.
        elapsed_s : float
            The search's wall-clock time so far (s), a resumed run's earlier time included.
        stall : int
            Generations since the best last improved by more than ``stall_tol``.
        settled : bool
            Whether the target and the stall may end the search now (the islands check
            them only where the islands meet, so that the result does not depend on how
            they were run); the generations and the time always may.

        Returns
        -------
        str or None
            One line that starts with the criterion's name.
        """
        opt = self.options
        if settled and opt.target_fitness is not None and best_fitness >= opt.target_fitness:
            return (
                f"target: best fitness {best_fitness:.6g} reached the target {opt.target_fitness:.6g} "
                f"at generation {generation}"
            )
        if generation >= opt.generations:
            return f"generations: reached the maximum of {opt.generations} generations"
        if opt.max_time_s is not None and elapsed_s >= opt.max_time_s:
            return (
                f"time: wall-clock budget of {opt.max_time_s:.6g} s used up ({elapsed_s:.6g} s) "
                f"at generation {generation}"
            )
        if settled and opt.stall_generations is not None and stall >= opt.stall_generations:
            return (
                f"stall: best fitness did not improve by more than {opt.stall_tol:.6g} "
                f"for {stall} generations (at generation {generation})"
            )
        return None
