"""The closed loop: the paper's HOSMC figure, the sampling-time trend, vectorised ==
per-candidate, payload and sensors, and the commands end to end."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.control import laws
from pamid.control.loop import run_loop


@pytest.mark.slow
def test_hosmc_paper_gains_track_within_the_independent_figure(root):
    res = api.control(root / "configs" / "hosmc-paper.yaml")
    short = res.metrics["scenarios"]["short"]["theta1"]["rmse_deg"]
    assert 0.015 <= short <= 0.03  # an independent implementation of docs/model.md: about 0.023 deg
    assert res.metrics["scenarios"]["long"]["theta1"]["rmse_deg"] < short


def _table6(tmp_path, ts_ms):
    cfg = {
        "controller": {"type": "hosmc", "gains": {"lambda": 12.5, "G": 150.0, "phi": 0.0}},
        "simulation": {"sample_time_ms": ts_ms, "step_ms": 1.0, "duration_s": 20.0},
        "scenarios": [
            {"name": "short", "reference": {"kind": "sine", "amplitude": 10, "unit": "deg", "frequency_hz": 0.1}}
        ],
    }
    p = tmp_path / f"t6_{ts_ms}.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return api.control(p).metrics["scenarios"]["short"]["theta1"]["rmse_deg"]


def test_sampling_20ms_is_worse_than_10ms_with_pure_switching(tmp_path):
    """The trend of the paper's Table 6 (HOSMC lambda 12.5, G 150, phi 0, +-10 deg sine)."""
    r10 = _table6(tmp_path, 10.0)
    r20 = _table6(tmp_path, 20.0)
    assert r20 > r10 > 0


@pytest.fixture()
def circle_cfg(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "circle.yaml").read_text())
    cfg["simulation"]["duration_s"] = 4.0
    cfg["output_dir"] = str(tmp_path / "circle")
    p = tmp_path / "circle.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_vectorised_loop_equals_per_candidate_runs(circle_cfg):
    from pamid.config.control import load_control_config
    from pamid.control.gains import spec_for, to_internal
    from pamid.control.problem import build_scenarios

    scen = build_scenarios(load_control_config(circle_cfg))[0]
    rng = np.random.default_rng(4)
    gains = np.column_stack([rng.uniform([5, 50, 0], [40, 2000, 2000]) for _ in range(6)])
    gains[:, 0] = [17.6953, 384.302, 776.93]
    together = run_loop(laws.hosmc, gains, scen.inputs, record=True)
    for i in range(gains.shape[1]):
        alone = run_loop(laws.hosmc, gains[:, [i]], scen.inputs, record=True)
        assert np.array_equal(alone.metrics[:, 0], together.metrics[:, i])
        assert np.array_equal(alone.traces[:, :, 0], together.traces[:, :, i], equal_nan=True)
    assert spec_for("hosmc").gains == ("lambda", "G", "phi")
    assert to_internal(spec_for("pid-standard"), [[2.0, 4.0, 0.5, 10.0]], "deg")[:, 0] == pytest.approx(
        [2.0, 0.5, 1.0, 0.05, 180 / math.pi]
    )


def test_circle_reports_contour_error_and_theta2(circle_cfg):
    res = api.control(circle_cfg)
    m = res.metrics["scenarios"]["circle"]
    assert set(m) >= {"theta1", "theta2", "contour", "saturation_fraction"}
    assert 0 < m["contour"]["rmse_mm"] <= m["contour"]["max_mm"] < 20
    # the contour error is the distance of the actual point from the circle (recomputed)
    tr = res.traces[res.traces.scenario == "circle"]
    ce = np.abs(np.hypot(tr.x_mm - 400.0, tr.y_mm) - 100.0)
    assert m["contour"]["max_mm"] == pytest.approx(ce.max(), rel=1e-9)
    assert m["contour"]["rmse_mm"] == pytest.approx(np.sqrt(np.mean(ce**2)), rel=1e-9)


def test_payload_changes_the_plant_not_the_controller(circle_cfg):
    res = api.control(circle_cfg)
    a, b = (res.traces[res.traces.scenario == s] for s in ("circle", "circle-payload"))
    assert not np.allclose(a.theta1_deg, b.theta1_deg)


def test_tune_controller_improves_on_table5_and_repeats(tmp_path, root):
    cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    cfg["simulation"]["duration_s"] = 4.0
    cfg["ga"] = {"population": 10, "generations": 4}
    cfg["controller"]["gains"] = {"lambda": 17.6953, "G": 384.302, "phi": 776.93}  # seeded with Table 5
    cfg["output_dir"] = str(tmp_path / "tune")
    p = tmp_path / "tune.yaml"
    p.write_text(yaml.safe_dump(cfg))
    table5 = api.control(p).cost
    a = api.tune_controller(p)
    b = api.tune_controller(p)
    assert a.cost <= table5  # elitism with Table 5 in the first population
    cols = ["generation", "best", "mean", "std", "evaluations"]
    assert a.gains == b.gains and a.history[cols].equals(b.history[cols])
    runner = CliRunner()
    res = runner.invoke(app, ["tune-controller", str(p), "--quiet", "--generations", "2"])
    assert res.exit_code == 0, res.output
    out = tmp_path / "tune"
    assert {
        "gains.yaml",
        "metrics.json",
        "history.parquet",
        "traces.parquet",
        "summary.md",
        "control_short.png",
        "control_long.png",
        "convergence.png",
    } <= {f.name for f in out.iterdir()}
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics["scenarios"]["short"]["theta1"]) == {"rmse_deg", "max_deg"}
    res = runner.invoke(app, ["control", str(p), "--gains", str(out / "gains.yaml"), "--out", str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    again = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert again["fitness"] == pytest.approx(metrics["fitness"], rel=1e-12)


def test_control_cli_prints_contour(circle_cfg):
    res = CliRunner().invoke(app, ["control", str(circle_cfg)])
    assert res.exit_code == 0, res.output
    assert "contour" in res.output


@pytest.mark.parametrize("kind", ["pid", "pid-standard", "smc2", "tsmc"])
def test_every_controller_type_runs(tmp_path, kind):
    cfg = {
        "controller": {"type": kind, "error_unit": "deg"} if kind.startswith("pid") else {"type": kind},
        "simulation": {"duration_s": 3.0},
        "scenarios": [{"name": "s", "reference": {"kind": "sine", "amplitude": 5, "unit": "deg"}}],
    }
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(cfg))
    res = api.control(p)
    assert res.metrics["scenarios"]["s"]["stable"]
    assert math.isfinite(res.cost)


def test_fixed_gain_outside_its_bounds_is_one_line(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(
        yaml.safe_dump({"controller": {"type": "hosmc", "fixed": {"lambda": 200.0}}, "scenarios": [{"name": "s"}]})
    )
    res = CliRunner().invoke(app, ["tune-controller", str(p), "--quiet", "--out", str(tmp_path / "o")])
    assert res.exit_code == 1
    assert "controller.fixed.lambda: fixed value 200.0 lies outside its bounds [0, 100]" in res.output


def test_unreachable_circle_names_the_scenario(tmp_path):
    p = tmp_path / "c.yaml"
    far = {"name": "far", "reference": {"kind": "circle", "centre_mm": [550, 0]}}
    p.write_text(yaml.safe_dump({"scenarios": [far]}))
    res = CliRunner().invoke(app, ["control", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 1
    assert "scenarios[0].reference (far): the circle leaves the reachable annulus" in res.output
    assert "[0, 600] mm" in res.output
