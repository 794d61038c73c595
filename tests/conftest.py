"""Shared fixtures: paths of the shipped sample and configs."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def quickstart() -> Path:
    return ROOT / "configs" / "quickstart.yaml"


@pytest.fixture(scope="session")
def sample_problem(quickstart):
    """The identification problem of the shipped sample (both logs)."""
    from pamid.api import build_problem

    return build_problem(quickstart)


@pytest.fixture()
def tiny_config(tmp_path, root) -> Path:
    """The quickstart on 3 s windows of both logs with a tiny GA budget (population 8, 3
    generations, no polish); results in ``tmp_path / "out"``."""
    import yaml

    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 3.0]
    cfg["output_dir"] = str(tmp_path / "out")
    cfg["ga"] = {"population": 8, "generations": 3, "polish": {"enabled": False}}
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p
