"""Real measurements from ../shared/data (not part of the repository): the committed parameter
files of configs/laas-elbow.yaml and configs/cascaded-tanks.yaml replay the shared runs.

Skipped, with the reason, where the shared data are absent (a fresh clone elsewhere)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.config import load_identify_config

from ..conftest import ROOT, SHARED_DATA

pytestmark = pytest.mark.skipif(not SHARED_DATA.is_dir(), reason=f"shared measurements not found at {SHARED_DATA}")

ELBOW = ROOT / "configs" / "laas-elbow.yaml"
TANKS = ROOT / "configs" / "cascaded-tanks.yaml"
HELD_OUT = [
    ("multisinwave3wn2", (7.3, 123.6)),
    ("simwithinitpres3step", (8.6, 99.4)),
    ("opensimulationstepval2", (24.8, 38.8)),
]


def linear_model_rmse(theta, dp_bar, dt):
    """The authors' H(s) = 207.1 / (s^3 + 10.73 s^2 + 84.23 s + 366), offset fitted (rad)."""
    from scipy import signal

    _, y, _ = signal.lsim(([207.1], [1.0, 10.73, 84.23, 366.0]), dp_bar, np.arange(len(theta)) * dt, interp=False)
    return float(np.sqrt(np.mean((y + np.mean(theta - y) - theta) ** 2)))


@pytest.mark.parametrize("run, window", HELD_OUT)
def test_elbow_params_predict_a_run_not_used_for_fitting(run, window):
    cfg = load_identify_config(ELBOW)
    assert run not in {e.log.stem for e in cfg.experiments}
    exp = cfg.experiments[0].model_copy(
        update={"log": SHARED_DATA / "laas-elbow" / f"{run}.csv", "name": run, "window": window}
    )
    res = api.simulate(cfg.model_copy(update={"experiments": [exp]}), ROOT / "configs" / "laas-elbow.params.yaml")
    assert res.metrics["logs"][run]["status"] == "ok"
    # measured (benchmarks/validation.py): 0.058, 0.045, 0.030 rad (three of the harder held-out
    # runs; docs/validation.md), the published linear model does 0.53, 0.60, 0.82 rad
    assert res.rmse["theta"] < 0.1
    theta = res.traces["theta_measured"].to_numpy()
    t = res.traces["time_s"].to_numpy()
    d = pd.read_csv(SHARED_DATA / "laas-elbow" / f"{run}.csv")
    idx = np.clip(np.searchsorted(d["time_s"].to_numpy(), t, side="right") - 1, 0, len(d) - 1)
    dp = (d["p1_cmd_bar"] - d["p2_cmd_bar"]).to_numpy()[idx]
    assert res.rmse["theta"] < linear_model_rmse(theta, dp, float(np.median(np.diff(t)))) / 4


def _validation_script():
    """benchmarks/validation.py as a module: the held-out windows and replay of docs/validation.md."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("pamid_validation", ROOT / "benchmarks" / "validation.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_elbow_held_out_median_meets_the_target():
    """The elbow's target: simulation RMSE at most 0.03 rad on the runs not used for fitting (their
    median; measured 0.0281 on the 18 held-out runs, docs/validation.md)."""
    rows = _validation_script().elbow(plots=None)
    errors = [r["pamid_rmse_rad"] for r in rows if not r["used_for_fit"]]
    assert len(errors) == 18 and all(r["status"] == "ok" for r in rows)
    assert np.median(errors) <= 0.03


def test_tanks_params_fit_the_estimation_record():
    res = api.simulate(TANKS, ROOT / "configs" / "cascaded-tanks.params.yaml")
    assert res.rmse["y"] < 0.25  # V; the best linear model reaches 0.75 V on the test record
    assert res.metrics["logs"]["estimation"]["fit_percent"]["y"] > 88


def test_tanks_cli_simulates_the_test_input(tmp_path):
    out = tmp_path / "test"
    r = CliRunner().invoke(
        app,
        [
            "simulate",
            str(TANKS),
            "--params",
            str(ROOT / "configs" / "cascaded-tanks.params.yaml"),
            "--log",
            str(SHARED_DATA / "cascaded-tanks" / "test_input.csv"),
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    sim = pd.read_csv(out / "simulated.csv")
    assert list(sim.columns) == ["time_s", "y_V"] and len(sim) == 1024
    assert sim["y_V"].between(0, 12).all()
    assert pd.read_parquet(out / "traces.parquet")["y_simulated"].notna().all()
