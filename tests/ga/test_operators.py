"""Tests of the pure genetic operators (bounds, fixed genes, masks, distributions)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from pamid.errors import OptimizerError
from pamid.ga import polynomial_mutation, sbx_crossover, tournament_select

# Values in [0, 1] including the bounds, tiny numbers and values next to 1.
unit = st.one_of(
    st.floats(0.0, 1.0, allow_nan=False),
    st.sampled_from([0.0, 1.0, 5e-324, 1e-300, 1e-15, 1.0 - 1e-16, 0.5]),
)
eta = st.one_of(st.floats(0.0, 1e3, allow_nan=False), st.sampled_from([0.0, 1e6, 1e-12]))
prob = st.floats(0.0, 1.0, allow_nan=False)


@st.composite
def genome_pair(draw):
    m = draw(st.integers(1, 6))
    d = draw(st.integers(1, 5))
    p1 = draw(hnp.arrays(float, (m, d), elements=unit))
    # Half of the time make some genes identical in both parents.
    p2 = draw(hnp.arrays(float, (m, d), elements=unit))
    same = draw(hnp.arrays(bool, (m, d)))
    p2 = np.where(same, p1, p2)
    free = draw(hnp.arrays(bool, (d,)))
    return p1, p2, free


@settings(max_examples=150, deadline=None)
@given(genome_pair(), eta, prob, st.integers(0, 2**32 - 1))
def test_sbx_keeps_bounds_and_fixed_genes(pair, eta_c, pc, seed):
    p1, p2, free = pair
    p1_before, p2_before = p1.copy(), p2.copy()
    c1, c2, crossed = sbx_crossover(p1, p2, eta_c, pc, np.random.default_rng(seed), free)
    for c in (c1, c2):
        assert c.shape == p1.shape
        assert np.all(np.isfinite(c))
        assert np.all((c >= 0.0) & (c <= 1.0))
    # fixed genes are never touched, inputs never modified
    assert np.array_equal(c1[:, ~free], p1[:, ~free])
    assert np.array_equal(c2[:, ~free], p2[:, ~free])
    assert np.array_equal(p1, p1_before) and np.array_equal(p2, p2_before)
    # the mask says exactly which pairs changed
    changed = np.any(c1 != p1, axis=1) | np.any(c2 != p2, axis=1)
    assert np.array_equal(crossed, changed)


@settings(max_examples=150, deadline=None)
@given(
    hnp.arrays(float, st.tuples(st.integers(1, 6), st.integers(1, 5)), elements=unit),
    eta,
    prob,
    st.one_of(st.none(), st.floats(1e-6, 1.0)),
    st.integers(0, 2**32 - 1),
    st.data(),
)
def test_mutation_keeps_bounds_and_fixed_genes(x, eta_m, pm, gene_rate, seed, data):
    free = data.draw(hnp.arrays(bool, (x.shape[1],)))
    before = x.copy()
    y, mutated = polynomial_mutation(x, eta_m, pm, gene_rate, np.random.default_rng(seed), free)
    assert y.shape == x.shape
    assert np.all(np.isfinite(y))
    assert np.all((y >= 0.0) & (y <= 1.0))
    assert np.array_equal(y[:, ~free], x[:, ~free])
    assert np.array_equal(x, before)
    assert np.array_equal(mutated, np.any(y != x, axis=1))


def test_sbx_pc_zero_copies_parents_exactly():
    rng = np.random.default_rng(0)
    p1, p2 = rng.random((50, 4)), rng.random((50, 4))
    c1, c2, crossed = sbx_crossover(p1, p2, 15.0, 0.0, rng)
    assert np.array_equal(c1, p1) and np.array_equal(c2, p2)
    assert not crossed.any()


def test_sbx_crosses_about_pc_of_the_pairs_and_children_stay_near_parents():
    rng = np.random.default_rng(1)
    p1, p2 = rng.random((4000, 6)), rng.random((4000, 6))
    c1, c2, crossed = sbx_crossover(p1, p2, 15.0, 0.6, rng)
    # 6 genes each crossed with prob 1/2: a crossed pair changes with prob 1 - 2**-6
    assert abs(crossed.mean() - 0.6 * (1 - 2**-6)) < 0.03
    # SBX children lie (mostly) between/near their parents: per gene the child pair
    # mean stays close to the parent pair mean
    mid_parent = (p1 + p2) / 2
    mid_child = (c1 + c2) / 2
    assert np.median(np.abs(mid_child - mid_parent)[crossed]) < 0.02


def test_sbx_eta_controls_spread():
    rng = np.random.default_rng(2)
    p1 = np.full((20000, 1), 0.4)
    p2 = np.full((20000, 1), 0.6)
    spread = {}
    for e in (1.0, 30.0):
        c1, c2, _ = sbx_crossover(p1, p2, e, 1.0, rng)
        spread[e] = np.mean(np.abs(c2 - c1))
    # large eta keeps the children near the parents (|c2-c1| near 0.2)
    assert spread[30.0] < spread[1.0]
    assert abs(spread[30.0] - 0.2) < 0.02


def test_mutation_at_least_one_gene_and_gene_rate():
    rng = np.random.default_rng(3)
    x = rng.uniform(0.05, 0.95, (2000, 8))
    # tiny gene rate: exactly the one forced gene per row changes
    y, mutated = polynomial_mutation(x, 20.0, 1.0, 1e-12, rng)
    assert mutated.all()
    assert np.all(np.count_nonzero(y != x, axis=1) == 1)
    # default gene rate 1/d = 1/8: Binomial(8, 1/8) genes, plus one forced gene when
    # that is zero, so on average 1 + (7/8)**8 = 1.344 genes change
    y, mutated = polynomial_mutation(x, 20.0, 1.0, None, rng)
    n_changed = np.count_nonzero(y != x, axis=1)
    assert n_changed.min() >= 1
    assert abs(n_changed.mean() - (1 + (7 / 8) ** 8)) < 0.05
    # pm = 0 changes nothing, pm = 0.4 changes about 40 % of the rows
    y, mutated = polynomial_mutation(x, 20.0, 0.0, None, rng)
    assert np.array_equal(y, x) and not mutated.any()
    y, mutated = polynomial_mutation(x, 20.0, 0.4, None, rng)
    assert abs(mutated.mean() - 0.4) < 0.04


def test_mutation_respects_free_mask_and_forces_a_free_gene():
    rng = np.random.default_rng(4)
    x = rng.uniform(0.1, 0.9, (500, 5))
    free = np.array([False, True, False, False, True])
    y, mutated = polynomial_mutation(x, 20.0, 1.0, 1e-12, rng, free)
    assert mutated.all()
    assert np.array_equal(y[:, ~free], x[:, ~free])
    # no free gene at all: nothing can change
    y, mutated = polynomial_mutation(x, 20.0, 1.0, None, rng, np.zeros(5, bool))
    assert np.array_equal(y, x) and not mutated.any()


def test_mutation_eta_controls_step_size():
    rng = np.random.default_rng(5)
    x = np.full((20000, 1), 0.5)
    steps = {}
    for e in (2.0, 100.0):
        y, _ = polynomial_mutation(x, e, 1.0, None, rng)
        steps[e] = np.mean(np.abs(y - x))
    assert steps[100.0] < 0.2 * steps[2.0]


def test_tournament_picks_the_best_contestant():
    rng = np.random.default_rng(6)
    fit = np.arange(10.0)
    # size equal to a large number: almost always the best individual
    idx = tournament_select(fit, 1000, 50, rng)
    assert np.mean(idx == 9) > 0.99
    # size 1: uniform
    idx = tournament_select(fit, 10000, 1, rng)
    counts = np.bincount(idx, minlength=10)
    assert counts.min() > 850 and counts.max() < 1150
    # binary tournament: P(winner = i) = ((i+1)^2 - i^2) / 100
    idx = tournament_select(fit, 20000, 2, rng)
    share = np.bincount(idx, minlength=10) / 20000
    expected = (2 * np.arange(10) + 1) / 100
    assert np.max(np.abs(share - expected)) < 0.01


def test_tournament_is_invariant_to_monotone_rescaling():
    fit = np.random.default_rng(7).uniform(0.1, 3.0, 40)  # e.g. RMSE values
    a = tournament_select(1.0 / fit, 500, 3, np.random.default_rng(8))
    b = tournament_select(-fit, 500, 3, np.random.default_rng(8))
    c = tournament_select(-np.log(fit), 500, 3, np.random.default_rng(8))
    assert np.array_equal(a, b) and np.array_equal(a, c)


def test_tournament_treats_non_finite_as_worst():
    rng = np.random.default_rng(9)
    for bad in (np.inf, np.nan, -np.inf):
        idx = tournament_select(np.array([bad, 0.0]), 8000, 2, rng)
        # index 1 wins unless both contestants are index 0 (prob 1/4)
        assert abs(np.mean(idx == 1) - 0.75) < 0.03


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda r: tournament_select(np.array([]), 2, 2, r), "fitness must be a non-empty 1-D array"),
        (lambda r: tournament_select(np.ones(3), 2, 0, r), "tournament size must be an integer >= 1, got 0"),
        (lambda r: tournament_select(np.ones(3), 2, 2, 7), "rng must be a numpy.random.Generator, got int 7"),
        (lambda r: sbx_crossover(np.ones((2, 2)), np.ones((3, 2)), 15, 0.5, r), "same shape"),
        (
            lambda r: sbx_crossover(np.ones((2, 2)), np.ones((2, 2)), -1.0, 0.5, r),
            "eta must be a finite number >= 0, got -1.0",
        ),
        (
            lambda r: sbx_crossover(np.ones((2, 2)), np.ones((2, 2)), 15, 1.5, r),
            "pc must be a probability in [0, 1], got 1.5",
        ),
        (
            lambda r: polynomial_mutation(np.ones((2, 2)), 20, 0.4, 0.0, r),
            "gene_rate must be in (0, 1] or None, got 0.0",
        ),
        (
            lambda r: polynomial_mutation(np.ones((2, 2)), 20, 0.4, None, r, np.ones(3, bool)),
            "free_mask must be a boolean array of shape (2,)",
        ),
        (lambda r: polynomial_mutation(np.ones(2), 20, 0.4, None, r), "x must be a 2-D array"),
    ],
)
def test_operator_errors(call, message):
    with pytest.raises(OptimizerError) as err:
        call(np.random.default_rng(0))
    assert message in str(err.value)
