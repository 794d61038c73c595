"""Shared fixtures: paths of the shipped sample and configs; the order the test files run in."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"

#: the longest test files with a cold numba cache (2-core AMD EPYC, ``-n 2 --dist loadfile``),
#: longest first; they run before every other file, so that the two workers finish together
#: (xdist's default order, by number of tests, ran the long files of few tests last). Files
#: that compile the same kernel are kept apart at the start, where both workers begin at
#: once: one would wait for the other's compile lock. Only the order changes: every test runs.
SLOW_FILES = (
    "test_reproduce.py",  # the nominal and realistic plants' closed-loop kernels
    "control/test_elbow.py",  # the elbow's replay and closed-loop kernels
    "reliability/test_run_folder.py",  # pamid subprocesses (the arm's replay kernel)
    "reliability/test_env.py",  # pamid subprocesses, one compile into a temporary cache
    "sim/test_layout.py",  # a second vector width, the two-axis plant's replay kernel
    "sim/test_replay.py",  # DOP853 on the whole sample
    "control/test_loop.py",  # every controller type (most kernels loaded, made by test_reproduce)
    "test_cli_json.py",
    "compute/test_dask.py",
    "sim/test_single.py",  # the float32 kernel
    "identification/test_other_models.py",  # the tanks' kernels
    "reliability/test_run_folder_ownership.py",
    "reliability/test_fuzz.py",
    "reliability/test_resume.py",
    "ga/test_cmaes.py",
    "examples/test_muscle_bench.py",  # a user model's kernel
    "identification/test_steps.py",
    "reliability/test_determinism.py",
    "models/test_elbow.py",
    "control/test_laws.py",
)


def pytest_configure(config):
    # xdist (-n 2 --dist loadfile) would reorder the files by their number of tests
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    rank = {f"tests/{name}": i for i, name in enumerate(SLOW_FILES)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::", 1)[0], len(rank)))  # stable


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
    generations, no polish) and no figures (``plots: false``); results in ``tmp_path / "out"``."""
    import yaml

    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 3.0]
    cfg["output_dir"] = str(tmp_path / "out")
    cfg["ga"] = {"population": 8, "generations": 3, "polish": {"enabled": False}}
    cfg["plots"] = False
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p
