"""Configs and commands for models other than the arm (pam-joint, cascaded-tanks), on synthetic
logs made here: the column mapping alone maps a log onto a model's signals."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.config import load_identify_config
from pamid.errors import ConfigError, PamidError
from pamid.models.tanks import TANKS_PARAMS, TanksModel
from pamid.sim.replay import replay

runner = CliRunner()
TRUE = {
    "k1": 0.06,
    "k2": 0.05,
    "k3": 0.04,
    "k4": 0.05,
    "k5": 0.3,
    "h1": 8.0,
    "h2": 9.0,
    "gain": 1.0,
    "offset": 0.4,
    "x1_0": 4.0,
    "x2_0": 3.0,
}

TANKS_FORMAT = {
    "time": {"column": "t_s", "unit": "s"},
    "signals": {"u": {"column": "pump_V", "unit": "V", "hold": "zoh"}, "y": {"column": "level_V", "unit": "V"}},
}


def _tanks_truth(u):
    m = TanksModel()
    c, valid = m.pack(TANKS_PARAMS.from_dict(TRUE)[None, :])
    return replay(m, c, valid, m.initial_state({}, {}, c), u[:, None], 4.0, 4, record=True).traces[:, 0, 0]


@pytest.fixture()
def tanks_case(tmp_path):
    rng = np.random.default_rng(5)
    u = np.repeat(rng.uniform(1.0, 5.0, 20), 15)[:300]
    y = _tanks_truth(u)
    t = np.arange(300) * 4.0
    pd.DataFrame({"t_s": t, "pump_V": u, "level_V": y}).to_csv(tmp_path / "est.csv", index=False)
    pd.DataFrame({"t_s": t, "pump_V": u}).to_csv(tmp_path / "inputs_only.csv", index=False)
    cfg = {
        "model": "cascaded-tanks",
        "seed": 1,
        "output_dir": "out",
        "format": TANKS_FORMAT,
        "experiments": [{"log": "est.csv"}],
        "simulator": {"step_ms": 1000},
        "ga": {"population": 20, "generations": 3},
    }
    (tmp_path / "tanks.yaml").write_text(yaml.safe_dump(cfg))
    (tmp_path / "truth.yaml").write_text(yaml.safe_dump(TRUE))
    return tmp_path, u, y


def test_simulate_the_truth_reproduces_the_log(tanks_case):
    d, u, y = tanks_case
    res = api.simulate(d / "tanks.yaml", d / "truth.yaml")
    assert res.model == "cascaded-tanks" and res.signals == ("y",) and res.units == {"y": "V"}
    assert res.rmse["y"] < 1e-5  # the CSV's float precision
    assert np.allclose(res.traces["y_simulated"], y, atol=1e-5)


def test_cli_simulate_an_inputs_only_log(tanks_case):
    d, u, y = tanks_case
    out = d / "sim"
    r = runner.invoke(
        app,
        [
            "simulate",
            str(d / "tanks.yaml"),
            "--params",
            str(d / "truth.yaml"),
            "--log",
            str(d / "inputs_only.csv"),
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    assert "n/a (no measured outputs" in r.output
    sim = pd.read_csv(out / "simulated.csv")
    assert list(sim.columns) == ["t_s", "level_V"]  # the config's own columns and units
    np.testing.assert_allclose(sim["level_V"], y, atol=1e-6)
    tr = pd.read_parquet(out / "traces.parquet")
    assert tr["y_measured"].isna().all() and len(tr) == 300
    # nothing measured, no tolerance of the model's own: 1 % of the simulated level's spread
    import json

    sc = json.loads((out / "metrics.json").read_text())["step_check"]
    assert sc["tolerance"]["y"] == pytest.approx(0.01 * np.std(sim["level_V"]), rel=1e-3)
    assert set(sc["logs"]["inputs_only"]["error"]) == {"y"}
    # the simulated file reads back through the same config as a measured log
    sim["pump_V"] = u
    sim.to_csv(d / "roundtrip.csv", index=False)
    back = api.simulate(d / "tanks.yaml", d / "truth.yaml", log=d / "roundtrip.csv")
    assert back.rmse["y"] < 1e-6


def test_identify_writes_a_params_file_for_its_model(tanks_case):
    d, _, _ = tanks_case
    r = runner.invoke(app, ["identify", str(d / "tanks.yaml"), "--quiet"])
    assert r.exit_code == 0, r.output
    doc = yaml.safe_load((d / "out" / "params.yaml").read_text())
    assert doc["model"] == "cascaded-tanks" and set(doc["parameters"]) == set(TANKS_PARAMS.names)
    assert doc["units"]["k4"] == "1/s"
    # the identified set replayed with half the step it was scored at (the step check's choice)
    import json

    metrics = json.loads((d / "out" / "metrics.json").read_text())
    sc = metrics["step_check"]
    step = sc["logs"]["est"]["step_ms"]
    assert sc["step_ms"] == step <= 1000 and sc["fitness"] == pytest.approx(metrics["fitness"], rel=1e-12)
    half = api.simulate(
        d / "tanks.yaml", doc["parameters"], overrides={"simulator": {"step_ms": step / 2, "step_check": "off"}}
    )
    assert sc["fitness_half_step"] == pytest.approx(half.fitness, rel=1e-9)
    assert sc["relative_change"] == pytest.approx(abs(half.fitness - sc["fitness"]) / sc["fitness"], rel=1e-6)
    summary = (d / "out" / "summary.md").read_text()
    assert f"Step check: with half the RK4 step (at most {step / 2:g} ms)" in summary
    assert "RK4 step per log, chosen by step doubling" in summary and f"est {step:.4g} ms" in summary
    # a params file of another model is refused, naming both
    with pytest.raises(ConfigError, match="for model 'cascaded-tanks', the config's model is 'pam-arm'"):
        api.load_params(d / "out" / "params.yaml", model="pam-arm")


def test_dead_time_shifts_the_commands(tmp_path):
    t = np.arange(100) * 0.01
    p1 = np.where(t >= 0.5, 2.0, 0.0)
    pd.DataFrame({"time_s": t, "p1": p1, "p2": 0.0 * t, "th": 0.0 * t}).to_csv(tmp_path / "j.csv", index=False)
    fmt = {
        "signals": {
            "p1_cmd": {"column": "p1", "unit": "bar", "reference": "gauge", "hold": "zoh"},
            "p2_cmd": {"column": "p2", "unit": "bar", "reference": "gauge", "hold": "zoh"},
            "theta": {"column": "th", "unit": "rad"},
        }
    }
    base = {"model": "pam-joint", "format": fmt, "experiments": [{"log": "j.csv"}]}
    for ms, k in ((0, 50), (30, 53), (34, 53), (36, 54)):
        (tmp_path / "j.yaml").write_text(yaml.safe_dump({**base, "constants": {"dead_time_ms": ms}}))
        e = api.build_problem(tmp_path / "j.yaml").experiments[0]
        first = int(np.argmax(e.inputs[:, 0] > 2e5))
        assert first == k, ms  # rounded to whole 10 ms samples
        assert e.inputs[0, 0] == pytest.approx(101_300.0)  # gauge bar -> absolute Pa


def test_joint_log_units_are_checked(tmp_path):
    pd.DataFrame({"time_s": [0, 0.01, 0.02], "p1": [0, 1, 1], "p2": [0, 0, 0], "th": [0, 0, 0]}).to_csv(
        tmp_path / "j.csv", index=False
    )
    fmt = {
        "signals": {
            "p1_cmd": {"column": "p1", "unit": "V"},
            "p2_cmd": {"column": "p2", "unit": "bar", "reference": "gauge"},
            "theta": {"column": "th", "unit": "rad"},
        }
    }
    (tmp_path / "j.yaml").write_text(
        yaml.safe_dump({"model": "pam-joint", "format": fmt, "experiments": [{"log": "j.csv"}]})
    )
    with pytest.raises(ConfigError, match=r"signal 'p1_cmd' of model pam-joint is a pressure, but its unit 'V'"):
        api.build_problem(tmp_path / "j.yaml")


@pytest.mark.parametrize(
    "extra, message",
    [
        ({}, r"format: model pam-joint needs a column mapping"),
        (
            {"format": {"signals": {}}, "constants": {"p_supply_kPa": 700}},
            r"constants\.p_supply_kPa: unknown key 'p_supply_kPa' \(constants of model pam-joint: p_atm_kPa, force_law",
        ),
        (
            {"format": {"signals": {}}, "parameters": {"J_S": {"fixed": 1}}},
            r"unknown parameter 'J_S'.*known \(pam-joint\)",
        ),
        (
            {"format": {"signals": {}}, "fitness": {"units": {"theta1": "deg"}}},
            r"unknown signal 'theta1' of model pam-joint",
        ),
        ({"format": {"signals": {}}, "fitness": {"units": {"theta": "kPa"}}}, r"unit 'kPa' for theta"),
        (
            {
                "format": {"signals": {}},
                "constants": {"force_law": "chou-hannaford"},
                "parameters": {"k": {"fixed": 1.3}},
            },
            r"force_law chou-hannaford fixes k at 1",
        ),
        (
            {"format": {"signals": {}}, "experiments": [{"log": "x.csv", "configuration": "long"}]},
            r"experiments\[0\]\.configuration: applies to model pam-arm only, not pam-joint",
        ),
        ({"format": {"signals": {}}, "muscles": {"left": "b"}}, r"muscles: applies to model pam-arm only"),
        (
            {"model": ["cascaded-tanks"]},
            r"model: model must be a model name \(pam-arm, pam-joint, cascaded-tanks\) or "
            r"\{python: path/to/file.py:ClassName\}",
        ),
        ({"model": "pam-jiont"}, r"unknown model 'pam-jiont'; did you mean 'pam-joint'\?"),
    ],
)
def test_joint_config_errors(tmp_path, extra, message):
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({"model": "pam-joint", "experiments": [{"log": "x.csv"}], **extra}))
    with pytest.raises(ConfigError, match=message):
        load_identify_config(tmp_path / "c.yaml")


def test_chou_hannaford_holds_k_at_one(tmp_path):
    (tmp_path / "c.yaml").write_text(
        yaml.safe_dump(
            {
                "model": "pam-joint",
                "experiments": [{"log": "x.csv"}],
                "format": {"signals": {}},
                "constants": {"force_law": "chou-hannaford"},
            }
        )
    )
    cfg = load_identify_config(tmp_path / "c.yaml")
    lower, upper, fixed, _ = cfg.bounds()
    assert fixed == {"k": 1.0}
    assert cfg.build_model().p_atm == pytest.approx(101_300.0)
    i = cfg.spec.index("k")
    assert lower[i] <= 1.0 <= upper[i]  # the fixed value lies inside the searched range


def test_progress_reports_the_polish(tanks_case):
    d, _, _ = tanks_case
    seen = []
    polish = {"enabled": True, "method": "Powell", "maxiter": 2}
    res = api.identify(d / "tanks.yaml", overrides={"ga": {"polish": polish}}, progress=seen.append)
    phases = [p.phase for p in seen]
    assert phases[:3] == ["ga"] * 3 and phases[-1] == "polish"
    polish = [p for p in seen if p.phase == "polish"]
    assert [p.generation for p in polish] == list(range(1, len(polish) + 1))  # one call per evaluation
    assert polish[-1].best_fitness == pytest.approx(res.polish["fitness_after"])


def test_simulate_names_a_missing_parameter_file(tanks_case):
    d, _, _ = tanks_case
    r = runner.invoke(app, ["simulate", str(d / "tanks.yaml"), "--params", str(d / "nope.yaml"), "--out", str(d / "s")])
    assert r.exit_code == 1 and "parameter file not found" in r.output and "Traceback" not in r.output


def test_a_nonuniform_log_file_points_to_the_first_experiment(tanks_case):
    d, u, y = tanks_case
    df = pd.read_csv(d / "inputs_only.csv")
    df.loc[5:, "t_s"] += 1.5  # one 5.5 s interval among 4 s ones
    df.to_csv(d / "jitter.csv", index=False)
    with pytest.raises(PamidError, match=r"non-uniform sampling.*config's first experiment: set `resample: true`"):
        api.simulate(d / "tanks.yaml", d / "truth.yaml", log=d / "jitter.csv")


def test_joint_friction_constant_selects_the_dahl_model(tmp_path):
    from pamid.models.elbow import ElbowDahlModel, ElbowModel

    base = {"model": "pam-joint", "experiments": [{"log": "x.csv"}], "format": {"signals": {}}}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(base))
    assert type(load_identify_config(tmp_path / "c.yaml").build_model()) is ElbowModel
    (tmp_path / "d.yaml").write_text(yaml.safe_dump({**base, "constants": {"friction": "dahl"}}))
    m = load_identify_config(tmp_path / "d.yaml").build_model()
    assert isinstance(m, ElbowDahlModel) and m.states[-1] == "z"


def test_the_tanks_options_bring_their_parameters_into_a_config(tanks_case):
    """With ``constants.outflow: power`` a config may bound a1 and a3 (and simulate, identify
    and the fingerprint know them); without it they are unknown names, in one line."""
    from pamid.ga.checkpoint import fingerprint, fingerprint_settings

    d, _, _ = tanks_case
    base = yaml.safe_load((d / "tanks.yaml").read_text())
    plain = load_identify_config(d / "tanks.yaml")
    assert plain.spec.names == TANKS_PARAMS.names
    # the options at their defaults are hashed as such
    assert fingerprint_settings(plain)["constants.outflow"] == "torricelli"
    power = {**base, "constants": {"outflow": "power"}, "parameters": {"a3": {"lower": 0.2, "upper": 0.8}}}
    (d / "power.yaml").write_text(yaml.safe_dump(power))
    cfg = load_identify_config(d / "power.yaml")
    assert cfg.spec.names == (*TANKS_PARAMS.names, "a1", "a3")
    lower, upper = cfg.bounds()[:2]
    assert (lower[-2], upper[-2], lower[-1], upper[-1]) == (0.05, 1.0, 0.2, 0.8)
    assert fingerprint(cfg) != fingerprint(plain)
    # the textbook truth with a1 = a3 = 0.5 (a params file without them, filled with their defaults) replays the log
    res = api.simulate(d / "power.yaml", d / "truth.yaml", defaults=True)
    assert res.rmse["y"] < 1e-5
    # a name of an option that is off is refused
    (d / "bad.yaml").write_text(yaml.safe_dump({**base, "parameters": {"a1": {"lower": 0.2, "upper": 0.8}}}))
    with pytest.raises(ConfigError, match="unknown parameter 'a1'"):
        load_identify_config(d / "bad.yaml")
    # synth knows the options' parameters too
    synth = {
        "model": "cascaded-tanks",
        "constants": {"outflow": "power", "pump": "threshold"},
        "seed": 2,
        "output_dir": str(d / "synth"),
        "format": TANKS_FORMAT,
        "parameters": {**TRUE, "a1": 0.6, "a3": 0.3, "u0": 0.5},
        "duration_s": 400.0,
        "sample_time_ms": 4000,
        "step_ms": 1000,
        "inputs": {"u": {"kind": "steps", "amplitude": 1.5, "offset": 2.5, "hold_s": [40.0, 80.0]}},
        "logs": [{"name": "a", "path": "a.csv"}],
    }
    (d / "synth.yaml").write_text(yaml.safe_dump(synth))
    r = runner.invoke(app, ["synth", str(d / "synth.yaml"), "--quiet"])
    assert r.exit_code == 0, r.output
    # the log replays through an identify config with the same options and values
    both = {**base, "constants": synth["constants"], "experiments": [{"log": "synth/a.csv"}]}
    (d / "both.yaml").write_text(yaml.safe_dump(both))
    (d / "truth_opt.yaml").write_text(yaml.safe_dump(synth["parameters"]))
    assert api.simulate(d / "both.yaml", d / "truth_opt.yaml").rmse["y"] < 1e-5
    assert api.simulate(d / "both.yaml", d / "truth.yaml", defaults=True).rmse["y"] > 0.1  # the textbook model does not
    no_opts = {k: v for k, v in synth.items() if k != "constants"}
    (d / "synth_bad.yaml").write_text(yaml.safe_dump(no_opts))
    r = runner.invoke(app, ["synth", str(d / "synth_bad.yaml"), "--quiet"])
    assert r.exit_code == 1 and "unknown parameter 'a1'" in r.output
