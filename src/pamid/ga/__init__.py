"""Generic real-coded genetic algorithm in the unit cube (problem-agnostic).

The engine maximises a batch fitness function ``evaluate(genomes (n, d)) -> (n,)``
over genomes in ``[0, 1]^d`` with tournament selection, bounded simulated binary
crossover, bounded polynomial mutation and elitism; :func:`polish` refines the
result locally with :func:`scipy.optimize.minimize`. See ``docs/ga.md``.
"""

from pamid.ga.checkpoint import load_checkpoint, save_checkpoint
from pamid.ga.engine import HISTORY_KEYS, GAOptions, GAResult, GAState, GeneticAlgorithm
from pamid.ga.operators import polynomial_mutation, sbx_crossover, tournament_select
from pamid.ga.polish import POLISH_METHODS, PolishResult, polish

__all__ = [
    "load_checkpoint",
    "save_checkpoint",
    "GAOptions",
    "GAState",
    "GAResult",
    "GeneticAlgorithm",
    "HISTORY_KEYS",
    "tournament_select",
    "sbx_crossover",
    "polynomial_mutation",
    "polish",
    "PolishResult",
    "POLISH_METHODS",
]
