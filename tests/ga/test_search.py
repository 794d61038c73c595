"""pamid.ga.search and pamid.ga.termination: one search loop for every optimizer.

Known optima (a sphere in the unit cube), hand-set criteria and the bit-for-bit equality of
an interrupted-and-resumed search with an uninterrupted one.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pamid.errors import CheckpointError, OptimizerError
from pamid.ga import GAOptions
from pamid.ga.islands import IslandOptions
from pamid.ga.search import METHODS, Checkpointer, Objective, Optimizer, Polish, Search
from pamid.ga.termination import Termination


def sphere(x):
    return -np.sum((x - 0.3) ** 2, axis=1)


def test_the_criteria_in_their_order():
    opt = GAOptions(population=4, generations=10, target_fitness=-0.01, max_time_s=5.0, stall_generations=3)
    t = Termination(opt)
    assert t.reason(2, -1.0, 1.0, 0) is None
    assert t.reason(2, -0.005, 1.0, 0).startswith("target: best fitness -0.005 reached the target -0.01")
    assert t.reason(10, -0.005, 9.0, 9).startswith("target:")  # the target first
    assert t.reason(10, -1.0, 9.0, 9) == "generations: reached the maximum of 10 generations"
    assert t.reason(4, -1.0, 6.0, 9).startswith("time: wall-clock budget of 5 s used up (6 s) at generation 4")
    assert t.reason(4, -1.0, 1.0, 3).startswith("stall: best fitness did not improve by more than 0")
    # the islands settle the target and the stall only where they meet
    assert t.reason(4, -0.005, 1.0, 3, settled=False) is None
    assert t.reason(10, -0.005, 1.0, 3, settled=False).startswith("generations:")


def test_every_method_finds_the_optimum_and_is_registered_by_name():
    assert set(METHODS) == {"ga", "islands", "cma-es"}
    opt = GAOptions(population=24, generations=40)
    for optimizer in (
        Optimizer.of("ga", opt),
        Optimizer.of("ga", opt, IslandOptions(count=2, migration_every=5)),
        Optimizer.of("cma-es", opt),
    ):
        run = Search(optimizer, Objective(sphere, 3)).run(seed=4)
        assert np.allclose(run.x, 0.3, atol=0.03), (optimizer.method, run.x)
        assert run.evaluations == run.ga.evaluations and run.polish is None


def test_refused_combinations_are_one_line():
    opt = GAOptions(population=4, generations=2)
    with pytest.raises(OptimizerError, match="unknown search method 'de'"):
        Optimizer.of("de", opt)
    with pytest.raises(OptimizerError, match="CMA-ES runs without islands"):
        Optimizer.of("cma-es", opt, IslandOptions())
    screened = GAOptions(population=4, generations=2, screen_generations=1)
    with pytest.raises(OptimizerError, match="screens the GA of one population"):
        Search(Optimizer.of("ga", screened, IslandOptions()), Objective(sphere, 3))


@pytest.mark.parametrize("islands", [None, IslandOptions(count=2, migration_every=4)])
def test_a_stopped_and_resumed_search_is_the_uninterrupted_one(tmp_path, islands):
    """Stopped by its progress callback after 7 generations (checkpoints every 3: at 3 and 6,
    and none at 7), resumed from the folder: the whole run's result, bit for bit."""
    opt = GAOptions(population=12, generations=20)
    optimizer = Optimizer.of("ga", opt, islands)
    whole = Search(optimizer, Objective(sphere, 3)).run(seed=9)
    ck = tmp_path / "run" / "checkpoint"
    part = Search(
        optimizer, Objective(sphere, 3), checkpointer=Checkpointer(ck, 3, "fp"), progress=lambda p: p.generation >= 7
    ).run(seed=9)
    assert part.ga.generations == 7 and part.ga.message.startswith("callback:")
    saved = json.loads((ck / "checkpoint.json").read_text())["generation"]
    assert saved == 6  # in this process the islands report every generation too
    again = Search(optimizer, Objective(sphere, 3), checkpointer=Checkpointer(ck, 3, "fp", resume=ck)).run(seed=9)
    assert np.array_equal(again.x, whole.x) and again.ga.fitness == whole.ga.fitness
    assert again.ga.evaluations == whole.ga.evaluations
    # another run's checkpoint, or one beyond the run's generations, is refused in one line
    with pytest.raises(CheckpointError, match="different run"):
        Search(optimizer, Objective(sphere, 3), checkpointer=Checkpointer(None, 3, "other", resume=ck)).run(seed=9)
    short = Optimizer.of("ga", GAOptions(population=12, generations=2), islands)
    with pytest.raises(CheckpointError, match="beyond the run's maximum of 2 generations"):
        Search(short, Objective(sphere, 3), checkpointer=Checkpointer(None, 3, "fp", resume=ck)).run(seed=9)


def test_the_polish_starts_from_the_best_and_is_counted():
    opt = GAOptions(population=10, generations=5)
    run = Search(Optimizer.of("ga", opt), Objective(sphere, 3), polish=Polish("Powell", maxiter=400)).run(seed=2)
    assert run.polish["fitness_before"] == run.ga.fitness <= run.polish["fitness_after"]
    assert np.allclose(run.x, 0.3, atol=1e-3) and run.evaluations == run.ga.evaluations + run.polish["nfev"]
