"""Tests of the GA engine: determinism, evaluation accounting, elitism, fixed genes,
termination, callbacks, non-finite fitness, validation and resuming."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from pamid.errors import OptimizerError
from pamid.ga import HISTORY_KEYS, GAOptions, GAState, GeneticAlgorithm


def neg_sphere(x: np.ndarray) -> np.ndarray:
    return -np.sum((x - 0.3) ** 2, axis=1)


class Recorder:
    """Wraps a batch fitness function and records every call."""

    def __init__(self, fn=neg_sphere):
        self.fn = fn
        self.batches: list[np.ndarray] = []

    def __call__(self, x: np.ndarray) -> np.ndarray:
        assert isinstance(x, np.ndarray) and x.ndim == 2 and x.dtype == float
        self.batches.append(x.copy())
        return self.fn(x)

    @property
    def rows(self) -> int:
        return sum(b.shape[0] for b in self.batches)


def small(**kw) -> GAOptions:
    base = dict(population=30, generations=20)
    base.update(kw)
    return GAOptions(**base)


def run_ga(seed, fn=neg_sphere, dim=4, callback=None, **kw):
    ga = GeneticAlgorithm(fn, dim, small(**kw), rng=np.random.default_rng(seed))
    return ga, ga.run(callback)


def histories_equal(a: dict, b: dict) -> bool:
    return all(np.array_equal(np.asarray(a[k], float), np.asarray(b[k], float), equal_nan=True) for k in HISTORY_KEYS)


# --------------------------------------------------------------------------- defaults
def test_default_options_are_the_papers():
    opt = GAOptions()
    assert (opt.population, opt.generations, opt.pc, opt.pm, opt.elite) == (500, 1000, 0.6, 0.4, 1)
    assert (opt.tournament, opt.eta_c, opt.eta_m, opt.gene_rate) == (2, 15.0, 20.0, None)
    assert opt.stall_generations is None and opt.target_fitness is None and opt.max_time_s is None


# --------------------------------------------------------------------------- determinism
def test_same_seed_gives_identical_runs_and_different_seeds_differ():
    _, a = run_ga(123, generations=30)
    _, b = run_ga(123, generations=30)
    _, c = run_ga(124, generations=30)
    assert np.array_equal(a.x, b.x) and a.fitness == b.fitness
    assert a.evaluations == b.evaluations and a.message == b.message
    assert np.array_equal(a.state.population, b.state.population)
    assert np.array_equal(a.state.fitness, b.state.fitness)
    hist_a = {k: v for k, v in a.history.items() if k != "elapsed_s"}
    hist_b = {k: v for k, v in b.history.items() if k != "elapsed_s"}
    assert hist_a == hist_b
    assert not np.array_equal(a.x, c.x)
    assert a.history["best"] != c.history["best"]


def test_fake_clock_makes_the_whole_history_reproducible():
    def make():
        t = [0.0]

        def clock():
            t[0] += 0.25
            return t[0]

        ga = GeneticAlgorithm(neg_sphere, 3, small(generations=5), rng=np.random.default_rng(0), clock=clock)
        return ga.run()

    a, b = make(), make()
    assert a.history == b.history
    assert a.history["elapsed_s"] == pytest.approx([0.25 * (k + 1) for k in range(6)])


# --------------------------------------------------------------------------- evaluation accounting
def test_evaluate_called_once_per_generation_with_one_batch():
    rec = Recorder()
    ga = GeneticAlgorithm(rec, 5, small(generations=15), rng=np.random.default_rng(1))
    res = ga.run()
    assert len(rec.batches) == 16  # init + 15 generations (each has new children)
    assert rec.batches[0].shape == (30, 5)
    assert all(0 < b.shape[0] <= 29 for b in rec.batches[1:])  # never the elite
    assert res.evaluations == rec.rows == res.history["evaluations"][-1]
    assert res.history["evaluations"][0] == 30
    assert np.all(np.diff(res.history["evaluations"]) == [b.shape[0] for b in rec.batches[1:]])
    for b in rec.batches:
        assert np.all((b >= 0.0) & (b <= 1.0))


def test_no_genome_is_evaluated_twice_and_fitness_is_consistent():
    rec = Recorder()
    ga = GeneticAlgorithm(rec, 4, small(population=40, elite=3), rng=np.random.default_rng(2))
    state = ga.init()
    for _ in range(25):
        state = ga.step(state)
        # every member's fitness is exactly what evaluate said for its genome
        assert np.array_equal(state.fitness, neg_sphere(state.population))
    evaluated = [row.tobytes() for b in rec.batches for row in b]
    assert len(evaluated) == len(set(evaluated)) == state.evaluations
    # copies that were neither crossed nor mutated exist, and were not re-evaluated
    assert state.evaluations < 40 + 25 * 37


def test_unchanged_children_are_never_evaluated():
    # pc = pm = 0: every child is a copy of a parent, so nothing is evaluated after init
    rec = Recorder()
    ga = GeneticAlgorithm(rec, 3, small(pc=0.0, pm=0.0, elite=2), rng=np.random.default_rng(3))
    res = ga.run()
    assert len(rec.batches) == 1 and res.evaluations == 30
    # with pc = 0 and pm = 1 every non-elite child is new
    rec = Recorder()
    ga = GeneticAlgorithm(rec, 3, small(pc=0.0, pm=1.0, elite=2), rng=np.random.default_rng(3))
    res = ga.run()
    assert [b.shape[0] for b in rec.batches] == [30] + [28] * 20


def test_elites_survive_unchanged_and_are_not_re_evaluated():
    rec = Recorder()
    ga = GeneticAlgorithm(rec, 4, small(elite=3), rng=np.random.default_rng(4))
    state = ga.init()
    for _ in range(10):
        order = np.argsort(-state.fitness, kind="stable")[:3]
        top_x, top_f = state.population[order].copy(), state.fitness[order].copy()
        n_calls = len(rec.batches)
        new = ga.step(state)
        assert np.array_equal(new.population[:3], top_x)
        assert np.array_equal(new.fitness[:3], top_f)
        batch = rec.batches[n_calls]
        for row in top_x:
            assert not np.any(np.all(batch == row, axis=1))
        assert new.best_fitness >= state.best_fitness  # elitism: monotone best
        state = new


def test_step_returns_a_new_state_and_leaves_the_input_untouched():
    ga = GeneticAlgorithm(neg_sphere, 4, small(), rng=np.random.default_rng(5))
    s0 = ga.init()
    snapshot = dataclasses.replace(
        s0,
        population=s0.population.copy(),
        fitness=s0.fitness.copy(),
        best_x=s0.best_x.copy(),
        history={k: list(v) for k, v in s0.history.items()},
    )
    s1 = ga.step(s0)
    assert s1 is not s0 and s1.generation == 1
    assert np.array_equal(s0.population, snapshot.population)
    assert np.array_equal(s0.fitness, snapshot.fitness)
    assert np.array_equal(s0.best_x, snapshot.best_x)
    assert s0.history == snapshot.history and len(s1.history["best"]) == 2
    assert s0.generation == 0 and s0.evaluations == 30


# --------------------------------------------------------------------------- bounds, fixed genes, seeds
@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    pc=st.floats(0.0, 1.0),
    pm=st.floats(0.0, 1.0),
    eta_c=st.floats(0.0, 100.0),
    eta_m=st.floats(0.0, 100.0),
    elite=st.integers(0, 3),
    fixed_value=st.sampled_from([0.0, 1.0, 0.123]),
)
def test_population_never_leaves_the_cube_and_fixed_genes_never_change(seed, pc, pm, eta_c, eta_m, elite, fixed_value):
    # optimum outside the cube pushes the population onto the bounds
    def fn(x):
        return -np.sum((x - np.array([-1.0, 2.0, 0.5, 1.5, -0.2])) ** 2, axis=1)

    rec = Recorder(fn)
    opt = GAOptions(population=12, generations=8, pc=pc, pm=pm, eta_c=eta_c, eta_m=eta_m, elite=elite)
    ga = GeneticAlgorithm(rec, 5, opt, rng=np.random.default_rng(seed), fixed={2: fixed_value, 4: 0.75})
    state = ga.init()
    while ga.stop_reason(state) is None:
        state = ga.step(state)
        pop = state.population
        assert np.all((pop >= 0.0) & (pop <= 1.0))
        assert np.all(pop[:, 2] == fixed_value) and np.all(pop[:, 4] == 0.75)
    for b in rec.batches:
        assert np.all((b >= 0.0) & (b <= 1.0))
        assert np.all(b[:, 2] == fixed_value) and np.all(b[:, 4] == 0.75)
    assert state.best_x[2] == fixed_value and state.best_x[4] == 0.75


def test_initial_seeds_come_first_with_fixed_genes_applied():
    seeds = np.array([[0.1, 0.2, 0.3], [0.9, 0.8, 0.7]])
    rec = Recorder()
    ga = GeneticAlgorithm(rec, 3, small(), rng=np.random.default_rng(6), fixed={1: 0.5}, initial=seeds)
    state = ga.init()
    expected = seeds.copy()
    expected[:, 1] = 0.5
    assert np.array_equal(state.population[:2], expected)
    assert np.all(state.population[:, 1] == 0.5)
    assert len(rec.batches) == 1 and rec.batches[0].shape == (30, 3)
    # a seed at the optimum is kept by elitism
    opt_seed = np.array([0.3, 0.3, 0.3])
    ga = GeneticAlgorithm(neg_sphere, 3, small(), rng=np.random.default_rng(6), initial=opt_seed)
    res = ga.run()
    assert res.fitness == 0.0 and np.array_equal(res.x, opt_seed)


# --------------------------------------------------------------------------- termination
def test_stops_after_max_generations():
    ga, res = run_ga(7, generations=12)
    assert res.generations == 12 and res.state.generation == 12
    assert res.message.startswith("generations:") and "12" in res.message
    assert res.success
    assert res.history["generation"] == list(range(13))
    assert all(len(res.history[k]) == 13 for k in HISTORY_KEYS)
    assert res.history["best"] == sorted(res.history["best"])  # best so far: monotone


def test_zero_generations_only_evaluates_the_initial_population():
    rec = Recorder()
    res = GeneticAlgorithm(rec, 2, small(generations=0), rng=np.random.default_rng(0)).run()
    assert res.generations == 0 and res.evaluations == 30 and len(rec.batches) == 1


def test_stops_on_stall():
    # constant fitness: the best never improves, so it stalls after exactly 7 generations
    ga, res = run_ga(8, fn=lambda x: np.zeros(len(x)), generations=100, stall_generations=7)
    assert res.generations == 7 and res.state.stall == 7
    assert res.message.startswith("stall:") and res.success


def test_stall_tolerance_counts_small_improvements_as_none():
    _, strict = run_ga(9, generations=200, stall_generations=5)
    _, loose = run_ga(9, generations=200, stall_generations=5, stall_tol=1.0)
    # any improvement resets the strict counter; with tol = 1 (more than the whole
    # fitness range of the cube) nothing counts, so it stops after 5 generations
    assert loose.generations == 5 and loose.message.startswith("stall:")
    assert strict.generations > 5


def test_stops_at_target_fitness():
    _, res = run_ga(10, generations=500, target_fitness=-1e-3)
    assert res.message.startswith("target:") and res.success
    assert res.fitness >= -1e-3
    assert res.generations < 500
    assert res.history["best"][-2] < -1e-3  # it did not go on after reaching it


def test_stops_on_wall_clock_budget_with_a_fake_clock():
    now = [100.0]

    def clock():
        return now[0]

    def slow_fitness(x):  # every evaluation batch "takes" 1.5 s
        now[0] += 1.5
        return neg_sphere(x)

    opt = small(generations=1000, max_time_s=10.0)
    res = GeneticAlgorithm(slow_fitness, 3, opt, rng=np.random.default_rng(11), clock=clock).run()
    # init 1.5 s, then 1.5 s per generation: 1.5 * (g + 1) >= 10 first at g = 6
    assert res.generations == 6
    assert res.elapsed_s == pytest.approx(10.5)
    assert res.history["elapsed_s"] == pytest.approx([1.5 * (k + 1) for k in range(7)])
    assert res.message.startswith("time:") and res.success


def test_callback_sees_every_state_and_can_stop_the_run():
    seen = []

    def callback(state):
        seen.append((state.generation, state.best_fitness))
        return state.generation == 3

    _, res = run_ga(12, generations=50, callback=callback)
    assert [g for g, _ in seen] == [0, 1, 2, 3]
    assert res.generations == 3 and not res.success
    assert res.message.startswith("callback:") and "generation 3" in res.message
    # a callback that stops right after init
    _, res = run_ga(12, callback=lambda s: True)
    assert res.generations == 0 and res.message.startswith("callback:")
    # falsy return values (None) never stop
    _, res = run_ga(12, generations=4, callback=lambda s: None)
    assert res.generations == 4 and res.success


def test_resume_from_a_saved_state_and_rng_state_is_bitwise_identical():
    straight = GeneticAlgorithm(neg_sphere, 4, small(generations=10), rng=np.random.default_rng(13)).run()
    first = GeneticAlgorithm(neg_sphere, 4, small(generations=4), rng=np.random.default_rng(13))
    half = first.run()
    rng_state = first.rng.bit_generator.state
    rng = np.random.default_rng()
    rng.bit_generator.state = rng_state
    rest = GeneticAlgorithm(neg_sphere, 4, small(generations=10), rng=rng).run(state=half.state)
    assert np.array_equal(rest.x, straight.x)
    assert np.array_equal(rest.state.population, straight.state.population)
    assert rest.history["best"] == straight.history["best"]
    assert rest.evaluations == straight.evaluations and rest.generations == 10


def test_resume_rejects_a_state_of_another_shape():
    state = GeneticAlgorithm(neg_sphere, 4, small(), rng=np.random.default_rng(0)).init()
    other = GeneticAlgorithm(neg_sphere, 5, small(), rng=np.random.default_rng(0))
    with pytest.raises(OptimizerError, match=r"ga.state: state has population shape \(30, 4\)"):
        other.step(state)


# --------------------------------------------------------------------------- non-finite fitness
def test_non_finite_fitness_never_becomes_best_nor_poisons_statistics():
    def nasty(x):
        f = neg_sphere(x)
        f[x[:, 0] < 0.35] = np.nan
        f[x[:, 0] > 0.9] = np.inf
        f[(x[:, 1] > 0.5) & (x[:, 1] < 0.6)] = -np.inf
        return f

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ga = GeneticAlgorithm(nasty, 3, small(generations=40), rng=np.random.default_rng(14))
        res = ga.run()
    assert math.isfinite(res.fitness) and res.success
    assert 0.35 <= res.x[0] <= 0.9 and not 0.5 < res.x[1] < 0.6
    assert np.all(np.isfinite(res.history["best"]))
    assert np.all(np.isfinite(res.history["mean"])) and np.all(np.isfinite(res.history["std"]))
    assert np.all((res.state.fitness == -np.inf) | np.isfinite(res.state.fitness))
    # the stored statistics use only the finite values
    fit = res.state.fitness
    assert res.history["mean"][-1] == pytest.approx(fit[np.isfinite(fit)].mean())


def test_all_non_finite_fitness_does_not_crash():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, res = run_ga(15, fn=lambda x: np.full(len(x), np.nan), generations=3)
    assert res.fitness == -np.inf and not res.success
    assert "no individual had a finite fitness" in res.message
    assert all(math.isnan(v) for v in res.history["mean"] + res.history["std"])
    assert np.all((res.x >= 0) & (res.x <= 1))


# --------------------------------------------------------------------------- validation
@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"population": 0}, "ga.population: must be an integer >= 2, got 0 (the paper uses 500)"),
        ({"population": 2.5}, "ga.population: must be an integer >= 2, got 2.5"),
        ({"population": True}, "ga.population: must be an integer >= 2, got True"),
        ({"generations": -1}, "ga.generations: must be an integer >= 0, got -1"),
        ({"pc": 1.5}, "ga.pc: must be a probability between 0 and 1, got 1.5"),
        ({"pm": float("nan")}, "ga.pm: must be a probability between 0 and 1, got nan"),
        ({"pm": "0.4"}, "ga.pm: must be a probability between 0 and 1, got '0.4'"),
        ({"population": 10, "elite": 10}, "ga.elite: must be an integer with 0 <= elite < population (10), got 10"),
        ({"elite": -1}, "ga.elite: must be an integer with 0 <= elite < population (500), got -1"),
        (
            {"population": 10, "tournament": 11},
            "ga.tournament: must be an integer with 1 <= tournament <= population (10), got 11",
        ),
        ({"tournament": 0}, "ga.tournament: must be an integer with 1 <= tournament <= population (500), got 0"),
        ({"eta_c": -1.0}, "ga.eta_c: must be a finite number >= 0, got -1.0"),
        ({"eta_m": float("inf")}, "ga.eta_m: must be a finite number >= 0, got inf"),
        ({"gene_rate": 0.0}, "ga.gene_rate: must be a number in (0, 1] or null, got 0.0"),
        ({"stall_generations": 0}, "ga.stall_generations: must be an integer >= 1 or null, got 0"),
        ({"stall_tol": -0.1}, "ga.stall_tol: must be a finite number >= 0, got -0.1"),
        ({"target_fitness": float("nan")}, "ga.target_fitness: must be a finite number or null, got nan"),
        ({"max_time_s": 0}, "ga.max_time_s: must be a finite number of seconds > 0 or null, got 0"),
    ],
)
def test_option_validation_messages(kwargs, message):
    with pytest.raises(OptimizerError) as err:
        GAOptions(**kwargs)
    assert message in str(err.value)
    assert err.value.where == f"ga.{message.split(':')[0][3:]}"


def test_options_are_normalised_and_frozen():
    opt = GAOptions(population=np.int64(50), pc=1, max_time_s=5)
    assert type(opt.population) is int and type(opt.pc) is float and opt.max_time_s == 5.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        opt.population = 3  # type: ignore[misc]


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"rng": None}, "ga.rng: an explicit random generator is required, got rng=None"),
        ({"rng": 42}, "ga.rng: rng must be a numpy.random.Generator, got int 42"),
        ({"rng": np.random.RandomState(0)}, "ga.rng: rng must be a numpy.random.Generator, got RandomState"),
        ({"dim": 0}, "ga.dim: dim must be an integer >= 1, got 0"),
        ({"evaluate": 3}, "ga.evaluate: evaluate must be callable, got int"),
        ({"options": {"population": 3}}, "ga.options: options must be a GAOptions, got dict"),
        ({"fixed": {5: 0.5}}, "ga.fixed: fixed gene index must be an integer in [0, 2], got 5"),
        ({"fixed": {1: 1.5}}, "ga.fixed: fixed gene 1 has value 1.5, outside [0, 1]"),
        ({"fixed": [0.5]}, "ga.fixed: fixed must be a mapping gene index -> value, got list"),
        ({"initial": np.zeros((2, 4))}, "ga.initial: initial must have shape (k, 3), got (2, 4)"),
        ({"initial": np.zeros((31, 3))}, "ga.initial: initial has 31 seed genomes, more than the population (30)"),
        ({"initial": [[0.5, 2.0, 0.5]]}, "ga.initial: seed genome 0 gene 1 is 2.0, outside [0, 1]"),
    ],
)
def test_constructor_validation_messages(kwargs, message):
    args = {"evaluate": neg_sphere, "dim": 3, "options": small(), "rng": np.random.default_rng(0)}
    args.update(kwargs)
    with pytest.raises(OptimizerError) as err:
        GeneticAlgorithm(**args)
    assert message in str(err.value)


@pytest.mark.parametrize(
    "fn, message",
    [
        (
            lambda x: np.zeros(len(x) + 1),
            "ga.evaluate: evaluate must return shape (30,) for 30 genomes, got shape (31,)",
        ),
        (lambda x: np.zeros((len(x), 1)), "got shape (30, 1)"),
        (lambda x: ["a"] * len(x), "ga.evaluate: evaluate returned list, not an array of numbers"),
    ],
)
def test_bad_evaluate_output_is_reported(fn, message):
    ga = GeneticAlgorithm(fn, 3, small(), rng=np.random.default_rng(0))
    with pytest.raises(OptimizerError) as err:
        ga.init()
    assert message in str(err.value)


def test_state_is_a_plain_dataclass_with_documented_fields():
    fields = [f.name for f in dataclasses.fields(GAState)]
    assert fields == [
        "generation",
        "population",
        "fitness",
        "best_x",
        "best_fitness",
        "evaluations",
        "stall",
        "elapsed_s",
        "history",
    ]


@pytest.mark.parametrize(
    "population, elite, tournament, dim",
    [(2, 1, 2, 1), (2, 0, 1, 3), (3, 2, 3, 2), (5, 0, 5, 1)],
)
def test_tiny_configurations_work(population, elite, tournament, dim):
    rec = Recorder()
    opt = GAOptions(population=population, generations=10, elite=elite, tournament=tournament)
    res = GeneticAlgorithm(rec, dim, opt, rng=np.random.default_rng(16)).run()
    assert res.state.population.shape == (population, dim)
    assert res.generations == 10 and res.evaluations == rec.rows
    assert res.fitness == max(max(neg_sphere(b)) for b in rec.batches)  # best ever kept


def test_every_gene_fixed_evaluates_only_the_initial_population():
    rec = Recorder()
    ga = GeneticAlgorithm(rec, 2, small(), rng=np.random.default_rng(17), fixed={0: 0.1, 1: 0.2})
    res = ga.run()
    assert len(rec.batches) == 1 and res.evaluations == 30
    assert np.array_equal(res.x, [0.1, 0.2])


def test_without_elitism_the_best_ever_is_still_reported():
    rec = Recorder()
    opt = small(elite=0, generations=30, pm=1.0, eta_m=0.0)  # wild mutation: best is lost
    lost = []
    res = GeneticAlgorithm(rec, 3, opt, rng=np.random.default_rng(18)).run(
        lambda s: lost.append(s.fitness.max() < s.best_fitness)
    )
    assert any(lost)  # the population did lose its best individual at times
    best_ever = max(neg_sphere(b).max() for b in rec.batches)
    assert res.fitness == best_ever
    assert neg_sphere(res.x[None])[0] == best_ever
    assert res.history["best"] == sorted(res.history["best"])


def test_cutoff_quantile_passes_the_population_quantile():
    """With cutoff_quantile the children's batch comes with cutoff = that quantile of the
    current population's fitness; without it, evaluate is called as before."""
    from pamid.errors import OptimizerError

    seen = []

    def sphere(x, cutoff=None):
        seen.append(cutoff)
        return -np.sum((x - 0.3) ** 2, axis=1)

    opts = GAOptions(population=30, generations=3, cutoff_quantile=0.25)
    ga = GeneticAlgorithm(sphere, 4, opts, np.random.default_rng(0))
    state = ga.init()
    assert seen == [None]
    q = float(np.quantile(state.fitness, 0.25))
    state = ga.step(state)
    assert seen[-1] == pytest.approx(q)
    with pytest.raises(OptimizerError, match="cutoff"):
        GeneticAlgorithm(lambda x: -np.sum(x, axis=1), 4, opts, np.random.default_rng(0))
    with pytest.raises(OptimizerError, match="cutoff_quantile"):
        GAOptions(cutoff_quantile=1.0)


# ------------------------------------------------------------------ screening


def rounded(x: np.ndarray) -> np.ndarray:
    """A cheaper stand-in for neg_sphere: its value in float32, then a small bias."""
    return (neg_sphere(x).astype(np.float32) * np.float32(1.001)).astype(float)


def test_screened_generations_report_only_exact_fitness():
    """While screening, the reported best is always what ``evaluate`` says of the best
    genome; at generation K the population is ranked exactly and from then on the run is
    the plain GA; the exact evaluations are one batch of the initial best, at most one
    genome a generation, then the whole population once."""
    exact, screen = Recorder(), Recorder(rounded)
    K = 6
    opts = small(screen_generations=K, generations=12)
    ga = GeneticAlgorithm(exact, 4, opts, np.random.default_rng(3), screen=screen)
    state = ga.init()
    states = [state]
    while ga.stop_reason(state) is None:
        state = ga.step(state)
        states.append(state)
    for s in states:
        assert s.best_fitness == neg_sphere(s.best_x[None, :])[0]
        assert s.history["best"][-1] == s.best_fitness
    assert len(screen.batches) == K + 1  # the initial population and generations 1 .. K
    sizes = [b.shape[0] for b in exact.batches]
    k = sizes.index(opts.population)  # the ranking at generation K
    assert all(n == 1 for n in sizes[:k]) and 1 <= k <= K + 1
    after = states[K]
    assert np.array_equal(after.fitness, neg_sphere(after.population))
    assert all(math.isnan(m) for m in states[K - 1].history["mean"][1:K])
    assert not math.isnan(after.history["mean"][K])
    assert states[-1].evaluations == exact.rows + screen.rows


def test_screening_is_deterministic_and_resumes_bit_for_bit():
    def run(stop_at=None, resume=None):
        ga = GeneticAlgorithm(neg_sphere, 3, small(screen_generations=5), np.random.default_rng(11), screen=rounded)
        if resume is not None:
            state, rng_state = resume
            ga.rng.bit_generator.state = rng_state
        else:
            state = ga.init()
        while ga.stop_reason(state) is None and state.generation != stop_at:
            state = ga.step(state)
        return state, ga.rng.bit_generator.state

    whole, _ = run()
    mid = run(stop_at=3)  # in the screening
    resumed, _ = run(resume=(dataclasses.replace(mid[0]), mid[1]))
    assert np.array_equal(whole.population, resumed.population)
    for key in HISTORY_KEYS:
        if key != "elapsed_s":  # the clock's
            assert np.array_equal(whole.history[key], resumed.history[key], equal_nan=True), key
    assert whole.best_fitness == resumed.best_fitness and whole.evaluations == resumed.evaluations


def test_screening_needs_a_screen_objective():
    with pytest.raises(OptimizerError, match="screen_generations"):
        GeneticAlgorithm(neg_sphere, 3, small(screen_generations=2), np.random.default_rng(1))
    with pytest.raises(OptimizerError, match="screen_generations"):
        GAOptions(screen_generations=-1)
