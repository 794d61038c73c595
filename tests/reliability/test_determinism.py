"""Same seed, same result: across numba thread counts and across the two backends."""

from __future__ import annotations

import numba
import numpy as np
import pytest
import yaml

from pamid import api

HISTORY = ["generation", "best", "mean", "std", "evaluations"]


@pytest.fixture()
def tiny(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 1.0]
    cfg["ga"] = {"population": 8, "generations": 3}
    cfg["seed"] = 21
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_one_and_two_threads_give_identical_results(tiny):
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = api.identify(tiny)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = api.identify(tiny)
    finally:
        numba.set_num_threads(before)
    assert one.params == two.params
    assert one.history[HISTORY].equals(two.history[HISTORY])


def test_numba_and_numpy_backends_give_the_same_run(tiny):
    fast = api.identify(tiny)
    slow = api.identify(tiny, overrides={"simulator": {"backend": "numpy"}})
    # the same decisions (the GA compares fitness values that agree to ~1e-12)
    assert fast.history["evaluations"].tolist() == slow.history["evaluations"].tolist()
    for k in ("best", "mean", "std"):
        assert np.allclose(fast.history[k], slow.history[k], rtol=1e-9, atol=0)
    for name in fast.params:
        assert fast.params[name] == pytest.approx(slow.params[name], rel=1e-12)


@pytest.mark.parametrize(
    "settings",
    [
        {"population": 10, "generations": 4, "cutoff_quantile": 0.5},  # the early stop of the shipped configs
        {
            "population": 8,
            "generations": 4,
            "cutoff_quantile": 0.5,
            "islands": {"count": 2, "migration_every": 2, "migrants": 1, "restart_after": 2},
        },
    ],
)
def test_the_backends_agree_with_every_shipped_setting(tiny, settings):
    """Same seed, same run on both backends with the early stop on (one population and islands)."""
    fast = api.identify(tiny, overrides={"ga": settings})
    slow = api.identify(tiny, overrides={"ga": settings, "simulator": {"backend": "numpy"}})
    assert fast.history["evaluations"].tolist() == slow.history["evaluations"].tolist()
    for k in ("best", "mean", "std"):
        assert np.allclose(fast.history[k], slow.history[k], rtol=1e-9, atol=0), k
    for name in fast.params:
        assert fast.params[name] == pytest.approx(slow.params[name], rel=1e-12)
