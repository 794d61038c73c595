"""``pamid control`` and ``pamid tune-controller`` against the training envelope of the plant's
params.yaml: one warning line naming the signal and by how much, the same under
``envelope_excursions`` in metrics.json, nothing inside the envelope or without one.

The amounts are checked against values computed here from the files themselves: the training
logs' columns (data/*.csv) and the run's traces.parquet."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from pamid.cli import app
from pamid.identification.diagnostics import training_envelope
from pamid.models.arm import ARM_PARAMS

runner = CliRunner()
WARNING = "outside the training envelope"


def _arm_params(path, envelope):
    doc = {"model": "pam-arm", "parameters": ARM_PARAMS.as_dict(ARM_PARAMS.defaults)}
    if envelope is not None:
        doc["envelope"] = envelope
    path.write_text(yaml.safe_dump(doc))
    return path


def _arm_config(tmp_path, parameters, scenarios, name="arm.yaml"):
    cfg = {
        "seed": 0,
        "output_dir": str(tmp_path / "runs"),
        "controller": {"type": "pid"},
        "plant": {"parameters": parameters},
        "simulation": {"sample_time_ms": 10, "step_ms": 2, "duration_s": 1.0},
        "scenarios": scenarios,
        "ga": {"population": 4, "generations": 1},
    }
    p = tmp_path / name
    p.write_text(yaml.safe_dump(cfg))
    return p


def _warnings(output: str) -> list[str]:
    return [ln for ln in output.splitlines() if WARNING in ln]


@pytest.fixture(scope="module")
def sample_envelope(root):
    """The envelope that identify records for the shipped sample (its training logs)."""
    from pamid.api import build_problem

    return training_envelope(build_problem(root / "configs" / "quickstart.yaml"))


def test_arm_control_names_the_signals_that_leave_the_envelope(tmp_path, root, sample_envelope):
    params = _arm_params(tmp_path / "params.yaml", sample_envelope)
    cfg = _arm_config(
        tmp_path,
        str(params),
        [
            {
                "name": "wide",
                "theta2_deg": 90,
                "tau_load_Nm": 0.2,
                "reference": {"kind": "sine", "amplitude": 0.3, "unit": "rad", "frequency_hz": 0.25},
            }
        ],
    )
    res = runner.invoke(app, ["control", str(cfg), "--out", str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    (line,) = _warnings(res.output)
    assert (
        "scenario wide: theta1 reaches" in line and "tau_load reaches 0.2, 0.2 above the training range [0, 0]" in line
    )
    m = json.loads((tmp_path / "c" / "metrics.json").read_text())
    got = {(x["signal"], x["side"]): x for x in m["envelope_excursions"]}
    # the training range of theta1: the sample logs' own column, read here
    logs = [pd.read_csv(root / "data" / f) for f in ("sample_short.csv", "sample_long.csv")]
    th_max = max(float(df["theta1_deg"].max()) for df in logs)
    ref = pd.read_parquet(tmp_path / "c" / "traces.parquet")["theta1_ref_deg"]
    assert got[("theta1", "above")]["by"] == pytest.approx(ref.max() - th_max, rel=1e-9)
    assert got[("theta1", "above")]["range"][1] == pytest.approx(th_max, rel=1e-12)
    assert ref.max() == pytest.approx(math.degrees(0.3), rel=1e-3)
    assert got[("tau_load", "above")]["by"] == pytest.approx(0.2) and got[("tau_load", "above")]["scenario"] == "wide"
    assert ("theta2", "above") not in got and ("theta2", "below") not in got  # 90 deg lies inside [0, 180]
    # what the pid commands: whatever leaves the training range of u_cmd is named with its amount
    u = pd.read_parquet(tmp_path / "c" / "traces.parquet")["u_cmd"]
    lo, hi = sample_envelope["inputs"]["u_cmd"]
    if u.max() > hi:
        assert got[("u_cmd", "above")]["by"] == pytest.approx(u.max() - hi, rel=1e-9)
    else:
        assert ("u_cmd", "above") not in got


def test_arm_control_inside_the_envelope_or_without_one_says_nothing(tmp_path, root, sample_envelope):
    wide = {
        "inputs": {k: [-1e9, 1e9] for k in sample_envelope["inputs"]},
        "outputs": {k: [-1e9, 1e9] for k in sample_envelope["outputs"]},
        "units": sample_envelope["units"],
        "model_names": sample_envelope["model_names"],
    }
    scen = [{"name": "small", "reference": {"kind": "sine", "amplitude": 0.05, "unit": "rad", "frequency_hz": 0.25}}]
    for label, parameters in (
        ("inside", str(_arm_params(tmp_path / "wide.yaml", wide))),
        ("no envelope", str(_arm_params(tmp_path / "plain.yaml", None))),
        ("a mapping", {"J_S": 15000.0}),
    ):
        cfg = _arm_config(tmp_path, parameters, scen, name=f"{label}.yaml".replace(" ", "-"))
        out = tmp_path / label.replace(" ", "-")
        res = runner.invoke(app, ["control", str(cfg), "--out", str(out)])
        assert res.exit_code == 0, res.output
        assert _warnings(res.output) == [], label
        m = json.loads((out / "metrics.json").read_text())
        if label == "inside":
            assert m["envelope_excursions"] == []
        else:
            assert "envelope_excursions" not in m, label


def test_tune_controller_warns_and_records(tmp_path, sample_envelope):
    params = _arm_params(tmp_path / "params.yaml", sample_envelope)
    cfg = _arm_config(
        tmp_path,
        str(params),
        [{"name": "loaded", "tau_load_Nm": -0.1, "reference": {"kind": "sine", "amplitude": 0.05, "unit": "rad"}}],
    )
    res = runner.invoke(app, ["tune-controller", str(cfg), "--quiet", "--out", str(tmp_path / "t")])
    assert res.exit_code == 0, res.output
    (line,) = _warnings(res.output)
    assert "scenario loaded: tau_load reaches -0.1, 0.1 below the training range [0, 0]" in line
    m = json.loads((tmp_path / "t" / "metrics.json").read_text())
    (x,) = [x for x in m["envelope_excursions"] if x["signal"] == "tau_load"]
    assert x["side"] == "below" and x["by"] == pytest.approx(0.1) and x["value"] == pytest.approx(-0.1)


def test_joint_control_checks_the_pressure_commands_and_the_reference(tmp_path, root):
    base = yaml.safe_load((root / "configs" / "laas-elbow.params.yaml").read_text())
    base["envelope"] = {
        "inputs": {"p1_cmd": [250.0, 380.0], "p2_cmd": [150.0, 500.0]},
        "outputs": {"theta": [0.7, 1.0]},
        "units": {"p1_cmd": "kPa", "p2_cmd": "kPa", "theta": "rad"},
        "model_names": {"theta": "theta"},
    }
    params = tmp_path / "joint.params.yaml"
    params.write_text(yaml.safe_dump(base))
    cfg = yaml.safe_load((root / "configs" / "elbow-pid.yaml").read_text())
    cfg["plant"]["parameters"] = str(params)
    cfg["output_dir"] = str(tmp_path / "runs")
    cfg["simulation"]["duration_s"] = 3.0
    cfg["scenarios"] = cfg["scenarios"][:1]  # the sine, 30 to 70 deg
    p = tmp_path / "joint.yaml"
    p.write_text(yaml.safe_dump(cfg))
    res = runner.invoke(app, ["control", str(p), "--out", str(tmp_path / "j")])
    assert res.exit_code == 0, res.output
    (line,) = _warnings(res.output)
    assert "scenario sine: theta reaches" in line
    m = json.loads((tmp_path / "j" / "metrics.json").read_text())
    got = {(x["signal"], x["side"]): x for x in m["envelope_excursions"]}
    tr = pd.read_parquet(tmp_path / "j" / "traces.parquet")
    theta = np.radians(tr["theta_ref_deg"])
    assert got[("theta", "below")]["by"] == pytest.approx(0.7 - theta.min(), rel=1e-9)
    assert got[("theta", "above")]["by"] == pytest.approx(theta.max() - 1.0, rel=1e-9)
    p1 = tr["p1_cmd_bar"] * 100.0 + 101.3  # kPa absolute
    for side, by in (("below", 250.0 - p1.min()), ("above", p1.max() - 380.0)):
        if by > 0:
            assert got[("p1_cmd", side)]["by"] == pytest.approx(by, rel=1e-9)
        else:
            assert ("p1_cmd", side) not in got
    assert any(k[0] == "p1_cmd" for k in got)  # the 30-70 deg sine needs more than 380 kPa or less than 250
    p2 = tr["p2_cmd_bar"] * 100.0 + 101.3
    assert p2.min() >= 150.0 and p2.max() <= 500.0 and not any(k[0] == "p2_cmd" for k in got)
