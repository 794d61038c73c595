"""ga.screen_generations through identify: a float32 search, float64 results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pamid import api
from pamid.errors import ConfigError


def test_a_screened_fit_reports_float64_numbers(tiny_config):
    over = {"ga": {"population": 16, "generations": 6, "screen_generations": 3}, "simulator": {"step_check": "off"}}
    r = api.identify(tiny_config, overrides=over)
    problem = api.build_problem(tiny_config, overrides=over)
    values = np.array([r.params[n] for n in problem.names])
    exact = problem.evaluate_params(values[None, :]).fitness[0]
    screened = problem.screening().evaluate_params(values[None, :]).fitness[0]
    assert r.fitness == exact != screened
    mean = np.asarray(r.history["mean"], dtype=float)
    assert np.all(np.isnan(mean[:3])) and not math.isnan(mean[3])  # generations 0-2 screened
    assert np.asarray(r.history["best"], dtype=float)[-1] <= r.fitness


def test_screening_is_refused_where_it_cannot_apply(tiny_config):
    with pytest.raises(ConfigError, match="screen_generations"):
        api.identify(tiny_config, overrides={"ga": {"screen_generations": 2, "islands": {"count": 2}}})


def test_tune_controller_refuses_screening(root):
    with pytest.raises(ConfigError, match="no float32 form"):
        api.tune_controller(root / "configs" / "tune-quick.yaml", overrides={"ga": {"screen_generations": 2}})
