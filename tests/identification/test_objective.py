"""``ga.objective: noise``: the search and its polish maximise the fitness of each signal's
RMSE over its noise level; the result is reported in the config's fitness."""

from __future__ import annotations

import pytest
import yaml

from pamid import api
from pamid.config.control import load_control_config
from pamid.errors import ConfigError


def _with(path, **ga):
    cfg = yaml.safe_load(path.read_text())
    cfg["ga"].update(ga)
    cfg["simulator"] = {**cfg.get("simulator", {}), "step_check": "off"}
    cfg.setdefault("uncertainty", {})["enabled"] = False
    path.write_text(yaml.safe_dump(cfg))
    return path


def _noise_fitness(path, params):
    return api.simulate(path, params, overrides={"fitness": {"variant": "noise"}}).fitness


def test_the_search_maximises_the_noise_fitness_and_reports_the_fitness(tiny_config):
    path = _with(tiny_config, objective="noise")
    r = api.identify(path)
    # the search's history is in the objective's units: its best is the noise fitness of the result
    assert float(r.history["best"].max()) == _noise_fitness(path, r.params)
    # the reported fitness is the config's (the paper's sum of RMSEs), not the objective's
    assert r.fitness == pytest.approx(1.0 / sum(r.rmse.values()), rel=1e-12)
    assert r.fitness != float(r.history["best"].max())
    plain = api.identify(_with(tiny_config, objective="fitness"))
    assert float(plain.history["best"].max()) == plain.fitness  # the fitness itself


def test_the_polish_maximises_the_noise_fitness_too(tiny_config):
    path = _with(tiny_config, objective="noise", polish={"enabled": True, "method": "Nelder-Mead", "maxiter": 5})
    r = api.identify(path)
    unpolished = api.identify(path, overrides={"ga": {"polish": {"enabled": False}}})
    assert r.polish["fitness_before"] == _noise_fitness(path, unpolished.params)
    assert r.polish["fitness_after"] == _noise_fitness(path, r.params) >= r.polish["fitness_before"]
    assert r.evaluations == unpolished.evaluations + r.polish["nfev"]


def test_tuning_refuses_the_noise_objective(root, tmp_path):
    cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    cfg["ga"]["objective"] = "noise"
    p = tmp_path / "tune.yaml"
    p.write_text(yaml.safe_dump(cfg))
    with pytest.raises(ConfigError, match="objective"):
        load_control_config(p)
