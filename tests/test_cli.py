"""The CLI end to end on a tiny budget (typer's CliRunner), and determinism of identify."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app

runner = CliRunner()


@pytest.fixture()
def tiny_config(tmp_path, root):
    """The quickstart on 3 s windows of both logs with a tiny GA budget."""
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 3.0]
    cfg["output_dir"] = str(tmp_path / "out")
    cfg["ga"] = {"population": 8, "generations": 3}
    p = tmp_path / "tiny.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_identify_end_to_end(tiny_config, tmp_path):
    res = runner.invoke(app, ["identify", str(tiny_config), "--quiet", "--seed", "3"])
    assert res.exit_code == 0, res.output
    out = tmp_path / "out"
    names = {p.name for p in out.iterdir()}
    assert {
        "params.yaml",
        "metrics.json",
        "history.parquet",
        "traces.parquet",
        "fit_short.png",
        "fit_long.png",
        "convergence.png",
        "summary.md",
    } <= names
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["logs"]) == {"short", "long"}
    for log in metrics["logs"].values():
        assert set(log["rmse"]) == set(log["fit_percent"]) == {"theta1", "p_left", "p_right"}
    rm = metrics["rmse"]
    assert metrics["fitness"] == pytest.approx(1.0 / (rm["theta1"] + rm["p_left"] + rm["p_right"]))
    hist = pd.read_parquet(out / "history.parquet")
    assert list(hist.columns) == ["generation", "best", "mean", "std", "evaluations", "elapsed_s"]
    assert hist["generation"].tolist() == [0, 1, 2, 3]
    assert np.all(np.diff(hist["best"]) >= 0)  # elitism
    traces = pd.read_parquet(out / "traces.parquet")
    assert list(traces.columns) == [
        "log",
        "time_s",
        "theta1_measured",
        "theta1_simulated",
        "p_left_measured",
        "p_left_simulated",
        "p_right_measured",
        "p_right_simulated",
    ]
    assert len(traces) == 2 * 301
    params = yaml.safe_load((out / "params.yaml").read_text())
    assert params["fitness"] == pytest.approx(metrics["fitness"])
    assert params["units"]["J_S"] == "kg mm^2"

    # the written parameters replay to the same metrics through simulate
    res = runner.invoke(
        app, ["simulate", str(tiny_config), "--params", str(out / "params.yaml"), "--out", str(tmp_path / "sim")]
    )
    assert res.exit_code == 0, res.output
    sim = json.loads((tmp_path / "sim" / "metrics.json").read_text())
    assert sim["fitness"] == pytest.approx(metrics["fitness"], rel=1e-12)

    # an existing output directory is not overwritten without --force
    res = runner.invoke(app, ["identify", str(tiny_config), "--quiet"])
    assert res.exit_code == 1
    assert "--force" in res.output and "Traceback" not in res.output


def test_plots_false_writes_the_same_results_without_the_figures(tiny_config, tmp_path, root):
    """``plots: false``: no PNG and no image link in summary.md, the same numbers, for identify,
    and for tune-controller and control."""
    cfg = yaml.safe_load(tiny_config.read_text())
    res = runner.invoke(app, ["identify", str(tiny_config), "--quiet", "--out", str(tmp_path / "with")])
    assert res.exit_code == 0, res.output
    off = tmp_path / "off.yaml"
    off.write_text(yaml.safe_dump({**cfg, "plots": False}))
    res = runner.invoke(app, ["identify", str(off), "--quiet", "--out", str(tmp_path / "without")])
    assert res.exit_code == 0, res.output
    with_, without = tmp_path / "with", tmp_path / "without"
    assert {p.name for p in with_.glob("*.png")} >= {"fit_short.png", "fit_long.png", "convergence.png"}
    assert not list(without.glob("*.png"))
    assert "](" in (with_ / "summary.md").read_text() and "](" not in (without / "summary.md").read_text()
    assert {p.name for p in without.iterdir()} == {p.name for p in with_.iterdir() if p.suffix != ".png"}
    assert (without / "params.yaml").read_text() == (with_ / "params.yaml").read_text()
    ctl = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    ctl.update(plots=False, output_dir=str(tmp_path / "tuned"))
    ctl["ga"].update(population=4, generations=1)
    ctl["scenarios"] = ctl["scenarios"][:1]
    p = tmp_path / "ctl.yaml"
    p.write_text(yaml.safe_dump(ctl))
    res = runner.invoke(app, ["tune-controller", str(p), "--quiet"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "tuned" / "gains.yaml").is_file() and not list((tmp_path / "tuned").glob("*.png"))
    res = runner.invoke(app, ["control", str(p), "--quiet", "--out", str(tmp_path / "ctl")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "ctl" / "metrics.json").is_file() and not list((tmp_path / "ctl").glob("*.png"))
    assert "](" not in (tmp_path / "ctl" / "summary.md").read_text()


def test_same_seed_same_history_and_different_seeds_differ(tiny_config):
    a = api.identify(tiny_config, overrides={"seed": 11})
    b = api.identify(tiny_config, overrides={"seed": 11})
    c = api.identify(tiny_config, overrides={"seed": 12})
    cols = ["generation", "best", "mean", "std", "evaluations"]
    pd.testing.assert_frame_equal(a.history[cols], b.history[cols])
    assert a.params == b.params
    assert a.params != c.params


def test_progress_callback_reports_and_can_stop(tiny_config):
    seen = []

    def progress(p):
        seen.append(p)
        return p.generation >= 1

    res = api.identify(tiny_config, progress=progress)
    assert [p.generation for p in seen] == [0, 1]
    assert not res.success and "callback" in res.message
    assert set(seen[-1].rmse) == {"theta1", "p_left", "p_right"}


def test_synth_writes_logs(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "synth-sample.yaml").read_text())
    cfg["duration_s"] = 1.0
    cfg["output_dir"] = str(tmp_path)
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["synth", str(p)])
    assert res.exit_code == 0, res.output
    df = pd.read_csv(tmp_path / "sample_short.csv")
    assert list(df.columns) == ["time_s", "valve_V", "theta1_deg", "p_left_kPa", "p_right_kPa"]
    assert len(df) == 100
    q = np.degrees(2 * np.pi / 8000)
    assert np.allclose(df.theta1_deg / q, np.round(df.theta1_deg / q), atol=1e-3)  # encoder quantum
    res = runner.invoke(app, ["synth", str(p)])
    assert res.exit_code == 1 and "file exists" in res.output


@pytest.mark.parametrize(
    "args, message",
    [
        (["identify", "nope.yaml"], "nope.yaml: config file not found"),
        (["simulate", "nope.yaml"], "nope.yaml: config file not found"),
        (["synth", "nope.yaml"], "nope.yaml: config file not found"),
    ],
)
def test_errors_are_one_line_exit_1(args, message):
    res = runner.invoke(app, args)
    assert res.exit_code == 1
    assert message in res.output
    assert "Traceback" not in res.output


def test_bad_log_is_one_line(tmp_path, tiny_config):
    cfg = yaml.safe_load(tiny_config.read_text())
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,valve_V,theta1_deg,p_left_kPa\n0,5,0,200\n0.01,5,0,200\n")
    cfg["experiments"] = [{"name": "bad", "log": str(bad)}]
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["identify", str(p), "--quiet"])
    assert res.exit_code == 1
    assert "p_right_kPa" in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1


@pytest.mark.parametrize("cmd", [[], ["identify"], ["simulate"], ["synth"]])
def test_help_explains_every_option(cmd):
    res = runner.invoke(app, cmd + ["--help"])
    assert res.exit_code == 0
    if cmd == ["identify"]:
        for opt in ("--out", "--seed", "--population", "--generations", "--quiet", "--force"):
            assert opt in res.output
    if cmd == ["simulate"]:
        assert "--params" in res.output


def test_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.startswith("pamid ")


def test_absolute_pressures_declared_gauge_are_caught(tmp_path, tiny_config):
    cfg = yaml.safe_load(tiny_config.read_text())
    log = pd.read_csv(cfg["experiments"][0]["log"])
    log["p_left_kPa"] += 101.3 + 300.0  # absolute values in a column declared gauge
    bad = tmp_path / "abs.csv"
    log.to_csv(bad, index=False)
    cfg["experiments"] = [{"name": "abs", "log": str(bad), "window": [0.0, 3.0]}]
    p = tmp_path / "abs.yaml"
    p.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["identify", str(p), "--quiet"])
    assert res.exit_code == 1
    assert "above the supply pressure 707 kPa" in res.output and "declared as gauge" in res.output


def test_a_pressure_a_little_above_the_supply_is_accepted(tmp_path, tiny_config):
    """A muscle squeezed by its antagonist rises above the supply (pamid synth's own plants
    do, by tens of kPa): 40 kPa above is a measurement, half an atmosphere is not."""
    cfg = yaml.safe_load(tiny_config.read_text())
    log = pd.read_csv(cfg["experiments"][0]["log"])
    k = int(log["p_left_kPa"][log["time_s"] <= 3.0].idxmax())
    for over, code in ((40.0, 0), (60.0, 1)):
        d = log.copy()
        d.loc[k, "p_left_kPa"] = 707.0 - 101.3 + over  # gauge: the supply plus `over`
        path = tmp_path / f"over{int(over)}.csv"
        d.to_csv(path, index=False)
        c = {**cfg, "experiments": [{"name": "over", "log": str(path), "window": [0.0, 3.0]}]}
        p = tmp_path / f"over{int(over)}.yaml"
        p.write_text(yaml.safe_dump(c))
        res = runner.invoke(app, ["identify", str(p), "--quiet", "--generations", "1"])
        assert res.exit_code == code, res.output
