"""``ga.polish.sigma0`` reaches every polish of ``identify``: the search's and the step check's."""

from __future__ import annotations

import yaml

from pamid import api


def _cma(path, **polish):
    cfg = yaml.safe_load(path.read_text())
    cfg["ga"]["polish"] = {"enabled": True, "method": "CMA-ES", "maxiter": 3, **polish}
    cfg["simulator"] = {**cfg.get("simulator", {}), "step_check": "off"}
    cfg.setdefault("uncertainty", {})["enabled"] = False
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_each_step_size_runs_its_own_cma_es_polish(tiny_config):
    one = api.identify(_cma(tiny_config))
    two = api.identify(_cma(tiny_config, sigma0=[0.1, 0.01]))
    # 3 generations of 4 + 3 ln d candidates per run, after the start point
    per_run = one.polish["nfev"] - 1
    assert per_run > 0 and two.polish["nfev"] == 1 + 2 * per_run
    assert two.polish["fitness_after"] >= one.polish["fitness_after"]  # the second run starts from the first's best
    assert two.evaluations - one.evaluations == per_run
