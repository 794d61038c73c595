"""Trust in a fit, end to end on the shipped sample: validation logs (never fitted, scored),
``pamid assess`` from the command line, ``pamid simulate`` with several ``--log`` files, and
what the analysis says about the sample's parameters (docs/model.md section 12).

Budgets are tiny (3 s windows, 8 x 3 GA); the numbers are checked against values computed
here from the written traces."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.io.report import write_identification
from pamid.models.arm import ARM_PARAMS
from pamid.pipeline import problem as problem_mod

runner = CliRunner()


def _tiny(root, tmp_path, validation=None, name="tiny.yaml", **extra):
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 3.0]
    if validation is not None:
        cfg["validation"] = validation
    cfg["output_dir"] = str(tmp_path / "out")
    cfg["ga"] = {"population": 8, "generations": 3, "polish": {"enabled": False}}
    cfg.update(extra)
    p = tmp_path / name
    p.write_text(yaml.safe_dump(cfg))
    return p


def _rmse(frame, signal):
    return float(np.sqrt(np.mean((frame[f"{signal}_simulated"] - frame[f"{signal}_measured"]) ** 2)))


def test_validation_logs_are_never_fitted_and_are_scored(root, tmp_path):
    long_log = str(root / "data" / "sample_long.csv")
    v1 = [{"name": "held", "log": long_log, "configuration": "long", "window": [5.0, 8.0]}]
    v2 = [
        {"name": "held", "log": long_log, "configuration": "long", "window": [10.0, 14.0]},
        {
            "name": "other",
            "log": str(root / "data" / "sample_short.csv"),
            "configuration": "short",
            "window": [12.0, 15.0],
        },
    ]
    off = {"uncertainty": {"enabled": False}}
    plain = api.identify(_tiny(root, tmp_path, None, "a.yaml", **off))
    r1 = api.identify(_tiny(root, tmp_path, v1, "b.yaml", **off))
    r2 = api.identify(_tiny(root, tmp_path, v2, "c.yaml", **off))
    # the validation logs change nothing of the fit
    assert r1.params == plain.params == r2.params
    assert r1.fitness == plain.fitness == r2.fitness
    assert r1.history["best"].tolist() == plain.history["best"].tolist() == r2.history["best"].tolist()
    assert plain.validation is None and set(r2.validation["logs"]) == {"held", "other"}
    # scored: the same numbers as replaying the held-out window with the identified set
    out = write_identification(
        r1, tmp_path / "run", force=True, config=problem_mod._as_config(_tiny(root, tmp_path, v1, "b.yaml"))
    )
    m = json.loads((out / "metrics.json").read_text())
    val = m["validation"]
    assert set(val) == {"fitness", "rmse", "logs", "residual_tests", "step_check"}
    held = _tiny(root, tmp_path, None, "held.yaml")
    cfg = yaml.safe_load(held.read_text())
    cfg["experiments"] = v1
    held.write_text(yaml.safe_dump(cfg))
    sim = api.simulate(held, r1.params)
    frame = sim.traces[sim.traces["log"] == "held"]
    for s in ("theta1", "p_left", "p_right"):
        assert val["logs"]["held"]["rmse"][s] == pytest.approx(_rmse(frame, s), rel=1e-9)
    assert val["fitness"] == pytest.approx(sim.fitness, rel=1e-12)
    assert val["fitness"] == pytest.approx(
        1.0 / sum(_rmse(frame, s) for s in ("theta1", "p_left", "p_right")), rel=1e-9
    )
    assert set(val["residual_tests"]["held"]) == {"pass", "band", "signals"}
    # ... and in the summary's train / validation table
    summary = (out / "summary.md").read_text()
    rows = [ln for ln in summary.splitlines() if ln.startswith("| validation | held |")]
    assert len(rows) == 1 and f"| {val['logs']['held']['rmse']['theta1']:.4g} |" in rows[0]
    assert sum(ln.startswith("| train |") for ln in summary.splitlines()) == 2


def test_assess_cli_writes_uncertainty_json(root, tmp_path):
    cfg = _tiny(root, tmp_path)
    params = tmp_path / "table4.yaml"
    values = ARM_PARAMS.as_dict(ARM_PARAMS.defaults)
    params.write_text(yaml.safe_dump({"model": "pam-arm", "parameters": values}))
    res = runner.invoke(app, ["assess", str(cfg), "--params", str(params), "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    out = tmp_path / "a"
    assert {"uncertainty.json", "metrics.json", "correlation.png", "profiles.png", "summary.md"} <= {
        p.name for p in out.iterdir()
    }
    doc = json.loads((out / "uncertainty.json").read_text())
    assert set(doc) == {"parameters", "correlation", "undetermined"}
    names = list(doc["parameters"])
    assert names == list(ARM_PARAMS.names)  # every parameter is free in the quick start
    lo, hi, _, _ = problem_mod._as_config(cfg).bounds()
    for i, n in enumerate(names):
        d = doc["parameters"][n]
        assert set(d) == {"value", "std", "ci95", "profile_ci95", "determined", "regular", "at_bound"}
        # Cr sets where the flow function switches: never reported determined (docs/uncertainty.md)
        assert d["regular"] == (n != "Cr") and (d["regular"] or not d["determined"])
        assert d["value"] == pytest.approx(values[n], rel=1e-12)
        if d["std"] is None:  # along an undetermined direction: the whole search range
            assert d["ci95"] == [lo[i], hi[i]] and not d["determined"]
        else:
            assert d["ci95"][0] == pytest.approx(max(d["value"] - 1.959963984540054 * d["std"], lo[i]), rel=1e-9)
            assert d["ci95"][1] == pytest.approx(min(d["value"] + 1.959963984540054 * d["std"], hi[i]), rel=1e-9)
        if d["profile_ci95"] is not None:
            assert lo[i] <= d["profile_ci95"][0] <= d["profile_ci95"][1] <= hi[i]
    corr = np.array(doc["correlation"]["matrix"], dtype=float)
    assert doc["correlation"]["names"] == names and corr.shape == (9, 9)
    np.testing.assert_allclose(corr, corr.T, atol=1e-12)
    np.testing.assert_allclose(np.diag(corr), 1.0, atol=1e-9)
    assert {"parameters": ["Cf", "Gain"], "description": "only Cf x Gain is determined, not Cf and Gain apart"} in doc[
        "undetermined"
    ]
    assert "only Cf x Gain is determined" in res.output
    assert "Cr: the valve's flow function switches" in res.output and "irregular" in res.output
    # the metrics: the same fitness as a replay of the same set
    m = json.loads((out / "metrics.json").read_text())
    assert m["fitness"] == pytest.approx(api.simulate(cfg, params).fitness, rel=1e-12)
    # into its default folder, a second assessment replaces the first one's set; a folder
    # holding anything else is refused
    for _ in range(2):
        res = runner.invoke(app, ["assess", str(cfg), "--params", str(params), "--no-profiles"])
        assert res.exit_code == 0, res.output
    default = tmp_path / "out-assess"
    assert (default / "uncertainty.json").exists()
    (default / "notes.txt").write_text("mine")
    res = runner.invoke(app, ["assess", str(cfg), "--params", str(params), "--no-profiles"])
    assert res.exit_code == 1 and (default / "notes.txt").read_text() == "mine"


def test_assess_cli_missing_params_is_one_line(root, tmp_path):
    res = runner.invoke(
        app,
        [
            "assess",
            str(_tiny(root, tmp_path)),
            "--params",
            str(tmp_path / "missing.yaml"),
            "--out",
            str(tmp_path / "a"),
        ],
    )
    assert res.exit_code == 1
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ")
    assert "missing.yaml: parameter file not found" in lines[0] and "Traceback" not in res.output
    assert not (tmp_path / "a").exists()  # refused before anything was made


def test_simulate_several_logs_at_once(root, tmp_path):
    """Two --log files in one run score as each alone; the same stem twice gets two names; a
    params.yaml with an envelope is checked per log."""
    df = pd.read_csv(root / "data" / "sample_short.csv")
    a, b = tmp_path / "a" / "run.csv", tmp_path / "b" / "run.csv"
    for path, part in ((a, df.iloc[:400]), (b, df.iloc[800:1200])):
        path.parent.mkdir()
        part = part.copy()
        part["time_s"] -= part["time_s"].iloc[0]
        part.to_csv(path, index=False)
    cfg = _tiny(root, tmp_path)
    problem = api.build_problem(cfg)
    from pamid.identification.diagnostics import training_envelope

    env = training_envelope(problem)  # the 3 s windows: run b (8-12 s) reaches further
    params = tmp_path / "params.yaml"
    params.write_text(
        yaml.safe_dump({"model": "pam-arm", "parameters": ARM_PARAMS.as_dict(ARM_PARAMS.defaults), "envelope": env})
    )
    res = runner.invoke(
        app,
        [
            "simulate",
            str(cfg),
            "--params",
            str(params),
            "--log",
            str(a),
            "--log",
            str(b),
            "--out",
            str(tmp_path / "s"),
            "--quiet",
        ],
    )
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "s" / "metrics.json").read_text())
    assert list(m["logs"]) == ["run-1", "run-2"]
    for name, path in (("run-1", a), ("run-2", b)):
        alone = api.simulate(cfg, params, log=path)
        (only,) = alone.metrics["logs"].values()
        for s in ("theta1", "p_left", "p_right"):
            assert m["logs"][name]["rmse"][s] == pytest.approx(only["rmse"][s], rel=1e-12)
    tr = pd.read_parquet(tmp_path / "s" / "traces.parquet")
    assert tr.groupby("log", sort=False).size().to_dict() == {"run-1": 400, "run-2": 400}
    pooled = {
        s: float(np.sqrt(np.mean((tr[f"{s}_simulated"] - tr[f"{s}_measured"]) ** 2)))
        for s in ("theta1", "p_left", "p_right")
    }
    assert m["fitness"] == pytest.approx(1.0 / sum(pooled.values()), rel=1e-9)
    # the envelope, per log: theta1 of run-2 against the training windows' range, as read here
    th_max = max(
        float(pd.read_csv(root / "data" / f)["theta1_deg"].iloc[:301].max())
        for f in ("sample_short.csv", "sample_long.csv")
    )
    got = {(x["log"], x["signal"], x["side"]): x for x in m["envelope_excursions"]}
    b_max = float(df["theta1_deg"].iloc[800:1200].max())
    assert b_max > th_max and got[("run-2", "theta1", "above")]["by"] == pytest.approx(b_max - th_max, rel=1e-6)
    assert not any(k[0] == "run-1" and k[1] == "theta1" for k in got)  # inside: 0-4 s of the same run
    (line,) = [ln for ln in res.output.splitlines() if "outside the training envelope" in ln]
    assert "log run-2: theta1 reaches" in line


def test_shipped_sample_cf_gain_undetermined_and_js_weak(sample_problem):
    """docs/model.md section 12: on the shipped sample the valve never saturates, so only Cf x Gain
    is determined, and the slow, damped excitation barely shows J_S. At the sample's truth (the
    paper's Table 4, from which it was made) the analysis must say both."""
    from pamid.identification.uncertainty import assess

    a = assess(sample_problem, sample_problem.spec.defaults, profiles=False)
    i = {n: k for k, n in enumerate(a.names)}
    assert {
        "parameters": ["Cf", "Gain"],
        "description": "only Cf x Gain is determined, not Cf and Gain apart",
    } in a.undetermined
    assert not a.determined[i["Cf"]] and not a.determined[i["Gain"]]
    assert math.isinf(a.std[i["Cf"]]) and math.isinf(a.std[i["Gain"]])
    assert a.correlation[i["Cf"], i["Gain"]] == pytest.approx(-1.0, abs=1e-6)  # the product: opposite in the cube
    assert a.determined[i["J_S"]] and a.weak[i["J_S"]]
    assert "J_S is weakly determined" in " ".join(a.notes())
    # well determined: the muscle geometry, relative 95 % half-width below 1 %
    for n in ("L0", "b"):
        assert a.determined[i[n]] and not a.weak[i[n]] and 1.96 * a.std[i[n]] / a.values[i[n]] < 0.01
