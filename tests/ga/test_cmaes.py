"""CMA-ES with IPOP restarts as the global search: known optima, determinism, the restarts'
growing populations, termination, and a resume that is bit-identical because the checkpoint
replays the told fitness values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from pamid import api
from pamid.errors import CheckpointError, ConfigError, OptimizerError
from pamid.ga import GAOptions
from pamid.ga.cmaes import CMAOptions, CMASearch
from pamid.ga.search import Checkpointer, Objective, Optimizer, Search

CENTRE = np.array([0.3, 0.7, 0.45, 0.2, 0.6])


def sphere(x):
    """Maximised: minus the squared distance from CENTRE (optimum 0 there)."""
    return -np.sum((np.asarray(x) - CENTRE[: x.shape[1]]) ** 2, axis=1)


def rastrigin(x):
    """Maximised: minus Rastrigin on [-5.12, 5.12]^d (global optimum 0 at the centre, local
    optima at every other integer point)."""
    z = (np.asarray(x) - 0.5) * 10.24
    return -(10 * z.shape[1] + np.sum(z * z - 10 * np.cos(2 * np.pi * z), axis=1))


def test_it_finds_a_sphere_optimum_with_fixed_genes_held():
    opt = GAOptions(population=2, generations=2000, target_fitness=-1e-12)
    fixed = {4: 0.6}
    r = CMASearch(sphere, 5, opt, CMAOptions(), seed=3, fixed=fixed).run()
    assert r.message.startswith("target:") and r.success
    assert r.x[4] == 0.6
    assert np.max(np.abs(r.x[:4] - CENTRE[:4])) < 1e-5


def test_restarts_find_rastrigins_global_optimum_where_one_run_does_not():
    """Rastrigin in 4-D: a single small run ends in a local optimum for most seeds; IPOP's
    larger restarts reach the global one (fitness 0)."""
    opt = GAOptions(population=2, generations=20000, target_fitness=-1e-8)
    ones = [CMASearch(rastrigin, 4, opt, CMAOptions(restarts=0), seed=s).run().fitness for s in range(5)]
    ipop = [CMASearch(rastrigin, 4, opt, CMAOptions(restarts=9), seed=s).run() for s in range(5)]
    assert sum(f > -1e-8 for f in ones) <= 2
    assert all(r.fitness > -1e-8 for r in ipop)
    assert all(np.max(np.abs(r.x - 0.5)) < 1e-4 for r in ipop)


def test_each_generation_is_one_call_and_restarts_grow_the_population():
    sizes = []

    def f(x):
        sizes.append(x.shape[0])
        return sphere(x)

    opt = GAOptions(population=2, generations=100000)
    r = CMASearch(f, 3, opt, CMAOptions(popsize=6, restarts=2, incpopsize=2), seed=1).run()
    assert r.message.startswith("restarts:")
    assert sorted(set(sizes)) == [6, 12, 24]
    # the runs follow each other: all of the first, then the second, then the third
    assert sizes == sorted(sizes)
    assert r.evaluations == sum(sizes) and r.generations == len(sizes)
    assert len(r.history["best"]) == len(sizes)
    assert all(a <= b for a, b in zip(r.history["best"], r.history["best"][1:], strict=False))


def test_a_creeping_run_ends_by_restart_tol():
    """With restart_after 10 and restart_tol 0.5 a run ends once ten generations gain less
    than half of its best's magnitude; on the sphere each run then ends long before CMA-ES's
    own criteria would end it."""
    sizes = []

    def f(x):
        sizes.append(x.shape[0])
        return sphere(x) - 1.0  # best near -1: "rose by at most 0.5" is a clear test

    opt = GAOptions(population=2, generations=10**6)
    CMASearch(f, 3, opt, CMAOptions(popsize=6, restarts=2, restart_after=10, restart_tol=0.5), seed=1).run()
    runs = [sum(1 for s in sizes if s == n) for n in (6, 12, 24)]
    # the first ten generations gain more (from a random start), the eleventh less: it ends there
    assert runs == [11, 11, 11], runs
    sizes.clear()
    CMASearch(f, 3, opt, CMAOptions(popsize=6, restarts=2), seed=1).run()
    assert min(sum(1 for s in sizes if s == n) for n in (6, 12, 24)) > 40
    with pytest.raises(OptimizerError, match="restart_tol"):
        CMAOptions(restart_tol=1.0)


def _same_history(a, b) -> bool:
    return all(a[k] == b[k] for k in a if k != "elapsed_s")


def test_same_seed_same_result_other_seed_other_path():
    opt = GAOptions(population=2, generations=150)
    a = CMASearch(rastrigin, 4, opt, CMAOptions(), seed=11).run()
    b = CMASearch(rastrigin, 4, opt, CMAOptions(), seed=11).run()
    c = CMASearch(rastrigin, 4, opt, CMAOptions(), seed=12).run()
    assert np.array_equal(a.x, b.x) and _same_history(a.history, b.history)
    assert not np.array_equal(a.x, c.x)


def test_initial_genome_is_the_first_mean():
    seen = []

    def f(x):
        seen.append(x.copy())
        return sphere(x)

    opt = GAOptions(population=2, generations=1)
    CMASearch(f, 3, opt, CMAOptions(sigma0=1e-6), seed=1, initial=np.array([[0.9, 0.1, 0.5]])).run()
    assert np.max(np.abs(seen[0] - [0.9, 0.1, 0.5])) < 1e-4


def test_termination_criteria_and_non_finite_fitness():
    opt = GAOptions(population=2, generations=7)
    r = CMASearch(sphere, 3, opt, CMAOptions(), seed=1).run()
    assert r.message.startswith("generations:") and r.generations == 7
    r = CMASearch(sphere, 3, GAOptions(population=2, generations=10**6, stall_generations=5), CMAOptions(), seed=1)
    assert r.run().message.startswith(("stall:", "restarts:"))
    r = CMASearch(sphere, 3, GAOptions(population=2, generations=10**6, max_time_s=0.2), CMAOptions(), seed=1).run()
    assert r.message.startswith(("time:", "restarts:"))

    def half_nan(x):
        f = sphere(x)
        f[::2] = np.nan
        return f

    r = CMASearch(half_nan, 3, GAOptions(population=2, generations=50), CMAOptions(), seed=1).run()
    assert math.isfinite(r.fitness) and r.success
    r = CMASearch(lambda x: np.full(x.shape[0], np.nan), 3, GAOptions(population=2, generations=5), CMAOptions(), 1)
    out = r.run()
    assert not out.success and "no individual had a finite fitness" in out.message


def test_bad_options_are_refused():
    with pytest.raises(OptimizerError, match="sigma0"):
        CMAOptions(sigma0=0)
    with pytest.raises(OptimizerError, match="incpopsize"):
        CMAOptions(incpopsize=0.5)
    with pytest.raises(OptimizerError, match="restart_after"):
        CMAOptions(restart_tol=0.1)
    with pytest.raises(OptimizerError, match="unit cube"):
        CMASearch(sphere, 3, GAOptions(population=2), CMAOptions(), 1, initial=np.array([[0.5, 2.0, 0.5]]))
    with pytest.raises(OptimizerError, match="shape"):
        CMASearch(sphere, 3, GAOptions(population=2), CMAOptions(), 1, initial=np.array([[0.5, 0.5]]))
    with pytest.raises(OptimizerError, match="2 free genes"):
        CMASearch(sphere, 2, GAOptions(population=2), CMAOptions(), 1, fixed={0: 0.5})
    with pytest.raises(OptimizerError, match="islands"):
        from pamid.ga.islands import IslandOptions

        Optimizer.of("cma-es", GAOptions(population=4, generations=2), islands=IslandOptions())


@pytest.mark.parametrize(
    "after_restart, cma",
    [
        (False, CMAOptions(popsize=6, restarts=5)),
        (True, CMAOptions(popsize=6, restarts=5)),
        (True, CMAOptions(popsize=6, restarts=5, restart_after=10, restart_tol=0.01)),
    ],
)
def test_a_resumed_run_is_bit_identical(tmp_path, after_restart, cma):
    """Stopped (early, or a few generations into the second run), checkpointed and resumed:
    the result of one uninterrupted run, bit for bit."""
    opt = GAOptions(population=2, generations=1500)
    whole = CMASearch(sphere, 3, opt, cma, seed=5).run()
    sizes = np.diff([0, *whole.history["evaluations"]])
    first_restart = int(np.argmax(sizes > 6))  # generations of the first run
    assert first_restart > 0
    stop_at = first_restart + 3 if after_restart else 3
    ck = tmp_path / "ck"
    first = _cma(opt, cma, Checkpointer(ck, 1, "fp"), progress=lambda p: p.generation >= stop_at)
    part = first.run(5).ga
    assert part.generations == stop_at and first.engine.last.restart == int(after_restart)
    again = _cma(opt, cma, Checkpointer(ck, 1, "fp", resume=ck)).run(5).ga
    assert np.array_equal(again.x, whole.x) and again.fitness == whole.fitness
    assert _same_history(again.history, whole.history) and again.evaluations == whole.evaluations
    # another run's checkpoint is refused
    with pytest.raises(CheckpointError, match="different run"):
        _cma(opt, cma, Checkpointer(None, 1, "other", resume=ck)).run(5)


def _cma(opt, cma, checkpointer, progress=None):
    """A CMA-ES :class:`~pamid.ga.search.Search` of the sphere in 3 genes."""
    return Search(Optimizer("cma-es", opt, cma=cma), Objective(sphere, 3), checkpointer=checkpointer, progress=progress)


def _rewrite_npz(ck, change):
    """Apply ``change(arrays)`` to a checkpoint's npz and make its json name the new file."""
    import hashlib
    import io

    meta = json.loads((ck / "checkpoint.json").read_text())
    with np.load(ck / meta["npz"]) as z:
        arrays = {k: z[k] for k in z.files}
    change(arrays)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    blob = buf.getvalue()
    (ck / meta["npz"]).write_bytes(blob)
    meta["npz_sha256"] = hashlib.sha256(blob).hexdigest()
    (ck / "checkpoint.json").write_text(json.dumps(meta))


def test_a_damaged_checkpoint_is_refused(tmp_path):
    opt = GAOptions(population=2, generations=10)
    ck = tmp_path / "ck"

    def resume():
        _cma(opt, CMAOptions(), Checkpointer(None, 5, "fp", resume=ck)).run(5)

    def write():
        _cma(opt, CMAOptions(), Checkpointer(ck, 5, "fp")).run(5)

    write()
    meta = json.loads((ck / "checkpoint.json").read_text())
    meta["generation"] = 11
    (ck / "checkpoint.json").write_text(json.dumps(meta))
    with pytest.raises(CheckpointError, match="told"):
        resume()
    write()
    _rewrite_npz(ck, lambda a: a.update(history_best=a["history_best"][:3]))
    with pytest.raises(CheckpointError, match="history_best"):
        resume()
    # other fitness values in the first generation: the strategy asks for other candidates
    write()
    _rewrite_npz(ck, lambda a: a["told"].__setitem__(slice(0, 5), a["told"][0:5][::-1] - 1.0))
    with pytest.raises(CheckpointError, match="does not replay"):
        resume()


def test_a_cma_signals_file_in_the_working_directory_changes_nothing(tmp_path, monkeypatch):
    """The cma package reads ``cma_signals.in`` from the working directory unless told not to."""
    opt = GAOptions(population=2, generations=60)
    a = CMASearch(rastrigin, 4, opt, CMAOptions(), seed=2).run()
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cma_signals.in").write_text("{'maxiter': 5}\n")
    b = CMASearch(rastrigin, 4, opt, CMAOptions(), seed=2).run()
    assert np.array_equal(a.x, b.x) and a.generations == b.generations == 60


def test_the_population_growth_stops_at_its_limit():
    from pamid.ga.cmaes import MAX_POPSIZE

    s = CMASearch(sphere, 3, GAOptions(population=2), CMAOptions(restarts=100, incpopsize=10), seed=1)
    assert s.popsize(0) == 7 and s.popsize(1) == 70 and s.popsize(100) == MAX_POPSIZE


@pytest.fixture()
def short_config(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 2.0]
    cfg["ga"] = {
        "method": "cma-es",
        "generations": 12,
        "checkpoint_every": 2,
        "polish": {"enabled": True, "maxiter": 5},
    }
    cfg["seed"] = 4
    cfg["output_dir"] = str(tmp_path / "out")
    p = tmp_path / "run.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_identify_with_cma_es_resumes_bit_identically(short_config, tmp_path):
    whole = api.identify(short_config)
    assert whole.generations == 12 and whole.polish is not None
    ck = tmp_path / "ck"
    api.identify(short_config, progress=lambda p: p.phase == "ga" and p.generation >= 5, checkpoint_dir=ck)
    again = api.identify(short_config, resume=ck)
    assert again.params == whole.params and again.fitness == whole.fitness
    assert again.evaluations == whole.evaluations
    # a GA config does not resume a CMA-ES checkpoint
    cfg = yaml.safe_load(short_config.read_text())
    cfg["ga"]["method"] = "ga"
    short_config.write_text(yaml.safe_dump(cfg))
    with pytest.raises(CheckpointError):
        api.identify(short_config, resume=ck)


def test_config_refuses_islands_with_cma_es(short_config):
    cfg = yaml.safe_load(short_config.read_text())
    cfg["ga"]["islands"] = {"count": 2}
    short_config.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="not islands"):
        api.identify(short_config)
