"""Every config shipped in configs/ validates with the loader of its command."""

from __future__ import annotations

import pytest
import yaml

from pamid.config import load_identify_config, load_synth_config
from pamid.config.control import load_control_config
from tests.conftest import ROOT

CONFIGS = sorted(p for p in (ROOT / "configs").glob("*.yaml") if not p.name.endswith(".params.yaml"))


def test_the_shipped_configs_are_all_found():
    names = {p.stem for p in CONFIGS}
    assert {"quickstart", "paper", "fast", "tune-quick", "synth-sample", "hosmc-paper"} <= names


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.stem)
def test_a_shipped_config_validates(path):
    doc = yaml.safe_load(path.read_text())
    if "scenarios" in doc:
        cfg = load_control_config(path)
        assert cfg.scenarios
    elif "excitation" in doc:
        cfg = load_synth_config(path)
        assert cfg.duration_s > 0
    else:
        cfg = load_identify_config(path)
        assert cfg.experiments and cfg.ga.population >= 2
