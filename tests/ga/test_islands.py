"""The island model: determinism whatever the grouping of islands into batches, migration,
restarts and the archive of distinct bests."""

from __future__ import annotations

import numpy as np
import pytest

from pamid.errors import OptimizerError
from pamid.ga import GAOptions
from pamid.ga.islands import ARCHIVE_DISTANCE, IslandOptions, IslandSearch, advance


def rastrigin(x, cutoff=None):
    """Maximised: minus Rastrigin on [-5.12, 5.12]^d (global optimum 0 at the centre)."""
    z = (np.asarray(x) - 0.5) * 10.24
    return -(10 * z.shape[1] + np.sum(z * z - 10 * np.cos(2 * np.pi * z), axis=1))


def one_by_one(search):
    """An executor that runs every island as its own group (as on Dask workers)."""

    def run(groups, generations):
        return [
            [
                p
                for isl in g
                for p in advance(search.evaluate, search.options, search.dim, search.fixed, [isl], generations)
            ]
            for g in groups
        ]

    return run


def test_result_does_not_depend_on_grouping_or_step_size():
    opt = GAOptions(population=16, generations=37)
    isl = IslandOptions(count=3, migration_every=5, migrants=2, restart_after=10, archive=2)
    a = IslandSearch(rastrigin, 4, opt, isl, seed=7).run()
    b_search = IslandSearch(rastrigin, 4, opt, isl, seed=7)
    b_search.executor = one_by_one(b_search)
    b = b_search.run(per_generation=False)
    assert np.array_equal(a.x, b.x) and a.fitness == b.fitness
    assert a.evaluations == b.evaluations and a.generations == b.generations == 37
    for k in ("generation", "best", "mean", "std", "evaluations"):
        assert a.history[k] == b.history[k], k
    assert len(a.history["best"]) == 38


def test_cutoff_is_per_island_and_reaches_evaluate_as_an_array():
    seen = []

    def f(x, cutoff=None):
        seen.append(None if cutoff is None else np.asarray(cutoff).copy())
        return rastrigin(x)

    opt = GAOptions(population=10, generations=3, cutoff_quantile=0.5)
    IslandSearch(f, 3, opt, IslandOptions(count=2, migration_every=2), seed=1).run()
    arrays = [c for c in seen if c is not None]
    assert arrays and all(c.ndim == 1 for c in arrays)
    # two islands, two different cutoffs in one batch
    assert any(np.unique(c).size == 2 for c in arrays)


def test_ring_migration_moves_the_best_into_the_next_island():
    opt = GAOptions(population=8, generations=1)
    isl = IslandOptions(count=2, migration_every=1, migrants=1, restart_after=None)
    search = IslandSearch(rastrigin, 2, opt, isl, seed=3)
    s0 = search.init()
    s1 = search.step(s0, 1)
    # before migration (re-run the advance by hand), each island's best; after it, island 1
    # holds island 0's best and vice versa
    raw = advance(rastrigin, opt, 2, {}, list(zip(s0.islands, s0.rngs, strict=True)), 1)
    for i, j in ((0, 1), (1, 0)):
        best_i = raw[i][0].population[np.argmax(raw[i][0].fitness)]
        assert any(np.array_equal(best_i, row) for row in s1.islands[j].population)


def test_stagnant_islands_restart_but_not_the_holder_of_the_best():
    def flat(x):
        return np.zeros(x.shape[0])  # nothing ever improves

    opt = GAOptions(population=6, generations=40)
    isl = IslandOptions(count=3, migration_every=5, migrants=1, restart_after=10)
    search = IslandSearch(flat, 2, opt, isl, seed=0)
    res = search.run()
    st = search.last
    assert st.restarts >= 2
    assert st.started[0] == 0  # island 0 holds the (tied) best: never restarted
    assert max(st.started) > 0
    # every restart evaluated a whole new population
    assert res.evaluations >= 3 * 6 + st.restarts * 6


def test_archive_keeps_distinct_members_best_first():
    opt = GAOptions(population=12, generations=30)
    isl = IslandOptions(count=4, migration_every=5, migrants=1, archive=3)
    search = IslandSearch(rastrigin, 3, opt, isl, seed=5)
    res = search.run()
    st = search.last
    assert 1 <= st.archive_f.size <= 3
    assert np.all(np.diff(st.archive_f) <= 0)
    assert res.fitness == st.archive_f[0]
    for i in range(st.archive_f.size):
        for j in range(i):
            assert np.abs(st.archive_x[i] - st.archive_x[j]).max() > ARCHIVE_DISTANCE


def test_the_simulator_gives_the_same_island_run_whatever_the_grouping(sample_problem):
    """The arm's identification objective, with the early stop on: the islands evaluated in
    one batch or one by one (as Dask workers do) give the same run bit for bit."""
    opt = GAOptions(population=12, generations=6, cutoff_quantile=0.5)
    isl = IslandOptions(count=3, migration_every=3, migrants=1, restart_after=3)
    p = sample_problem
    a = IslandSearch(p.evaluate, p.dim, opt, isl, seed=11, fixed=p.ga_fixed()).run()
    s = IslandSearch(p.evaluate, p.dim, opt, isl, seed=11, fixed=p.ga_fixed())
    s.executor = one_by_one(s)
    b = s.run(per_generation=False)
    assert np.array_equal(a.x, b.x) and a.fitness == b.fitness
    assert a.history["best"] == b.history["best"] and a.history["mean"] == b.history["mean"]


def test_invalid_island_options_are_one_line_errors():
    with pytest.raises(OptimizerError, match="count"):
        IslandOptions(count=0)
    with pytest.raises(OptimizerError, match="topology"):
        IslandOptions(topology="star")
    with pytest.raises(OptimizerError, match="migrants"):
        IslandSearch(rastrigin, 2, GAOptions(population=4), IslandOptions(migrants=4), seed=0)


def test_tune_controller_runs_islands_and_checkpoints_them(tmp_path, root):
    """tune-controller with ga.islands: a run resumed from its island checkpoint equals the
    uninterrupted run (the checkpoint at generation 2, the run to 4)."""
    from pamid import api

    over = {
        "ga": {
            "population": 6,
            "generations": 4,
            "checkpoint_every": 2,
            "islands": {"count": 2, "migration_every": 2, "migrants": 1, "restart_after": 2},
        }
    }
    whole = api.tune_controller(root / "configs" / "tune-quick.yaml", overrides=over)
    ck = tmp_path / "ck"
    api.tune_controller(
        root / "configs" / "tune-quick.yaml", overrides={"ga": {**over["ga"], "generations": 2}}, checkpoint_dir=ck
    )
    resumed = api.tune_controller(root / "configs" / "tune-quick.yaml", overrides=over, resume=ck)
    assert resumed.gains == whole.gains and resumed.cost == whole.cost
    assert resumed.history["best"].tolist() == whole.history["best"].tolist()


def test_a_run_without_any_finite_fitness_ends_with_a_message_not_an_error():
    def nothing(x):
        return np.full(x.shape[0], np.nan)

    seen = []
    res = IslandSearch(
        nothing, 2, GAOptions(population=4, generations=3), IslandOptions(count=2, migration_every=2), seed=0
    ).run(lambda st: seen.append(st.best_x.shape))
    assert not res.success and "no individual had a finite fitness" in res.message
    assert res.x.shape == (2,) and seen and all(s == (2,) for s in seen)


def creeping(x, cutoff=None):
    """Maximised: rises by a hair with the first gene only (an island creeping up a poor
    basin), never enough for a relative tolerance of 1e-3."""
    return 1.0 + 1e-6 * np.asarray(x)[:, 0]


def test_restart_tol_restarts_an_island_that_only_creeps():
    opt = GAOptions(population=6, generations=60)
    base = dict(count=3, migration_every=5, migrants=0, restart_after=10)
    plain = IslandSearch(creeping, 2, opt, IslandOptions(**base), seed=3)
    plain.run()
    tol = IslandSearch(creeping, 2, opt, IslandOptions(**base, restart_tol=1e-3), seed=3)
    tol.run()
    # the creeping best improves now and then, so the plain rule restarts less often;
    # with the relative tolerance every island but the holder restarts every 10 generations
    assert tol.last.restarts > plain.last.restarts
    assert tol.last.restarts >= 2 * (60 // 10 - 1)

    # a rise above the tolerance is not stagnation: on a sphere whose optimum is 0 every
    # island's best keeps rising by far more than 1e-3 of itself; a tolerance of 0.9 of the
    # best restarts them
    def sphere(x, cutoff=None):
        return -np.sum((np.asarray(x) - 0.3) ** 2, axis=1)

    def restarts(tol):
        s = IslandSearch(
            sphere, 3, GAOptions(population=20, generations=40), IslandOptions(**base, restart_tol=tol), seed=3
        )
        s.run()
        return s.last.restarts

    assert restarts(1e-3) == 0
    assert restarts(0.9) > 0


def test_restart_tol_zero_keeps_no_trail_and_saves_none(tmp_path):
    import json

    from pamid.ga.checkpoint import save_island_checkpoint

    opt = GAOptions(population=6, generations=40)
    isl = IslandOptions(count=3, migration_every=5, migrants=0, restart_after=10)
    search = IslandSearch(lambda x: np.zeros(x.shape[0]), 2, opt, isl, seed=3)  # nothing improves
    search.run()
    assert search.last.restarts > 0 and not any(search.last.trail)
    save_island_checkpoint(tmp_path, search.last, "fp")
    assert "trail" not in json.loads((tmp_path / "checkpoint.json").read_text())


def test_restart_tol_is_validated_and_its_trail_survives_a_checkpoint(tmp_path):
    from pamid.ga.checkpoint import load_island_checkpoint, save_island_checkpoint

    with pytest.raises(OptimizerError, match="restart_tol"):
        IslandOptions(restart_tol=1.5)
    with pytest.raises(OptimizerError, match="restart_tol"):
        IslandOptions(restart_tol=-0.1)
    opt = GAOptions(population=6, generations=40)
    isl = IslandOptions(count=3, migration_every=5, migrants=1, restart_after=10, restart_tol=1e-3)
    whole = IslandSearch(creeping, 2, opt, isl, seed=4)
    full = whole.run()
    first = IslandSearch(creeping, 2, GAOptions(population=6, generations=15), isl, seed=4)
    first.run()
    assert any(first.last.trail)
    save_island_checkpoint(tmp_path, first.last, "fp")
    state, _ = load_island_checkpoint(tmp_path, "fp")
    assert state.trail == first.last.trail
    resumed = IslandSearch(creeping, 2, opt, isl, seed=4).run(state=state)
    assert np.array_equal(resumed.x, full.x) and resumed.fitness == full.fitness
    assert whole.last.restarts > 0


def test_an_identify_config_without_ga_runs_the_default_search(tmp_path, root):
    """No ga: section: islands, restarts with restart_tol, a CMA-ES polish of the archive;
    overrides shrink it key by key and keep the rest."""
    import yaml

    from pamid import api
    from pamid.config.search import DEFAULT_SEARCH

    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    del cfg["ga"]
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 2.0]
    cfg["output_dir"] = str(tmp_path / "out")
    cfg["uncertainty"] = {"enabled": False}
    path = tmp_path / "noga.yaml"
    path.write_text(yaml.safe_dump(cfg))
    over = {"ga": {"population": 6, "generations": 10, "islands": {"count": 3}, "polish": {"maxiter": 2}}}
    res = api.identify(path, overrides=over)
    assert res.generations == 10 and len(res.history) == 11
    assert res.polish is not None and res.polish["method"] == "CMA-ES"
    assert 1 <= res.polish["starts"] <= DEFAULT_SEARCH["islands"]["archive"]
    # three islands of 6 evaluated at generation 0
    assert res.history["evaluations"].iloc[0] == 3 * 6
