"""The RK4 step chosen per log by step doubling (:mod:`pamid.identification.steps`).

The hard case of the arm: the short configuration started from unequal muscle pressures
rings at about 13 Hz with a damping ratio near 0.003 (Table 4's B), and the fixed 5 ms step
puts about 0.1 deg of phase error on it. The reference is scipy's DOP853 at tight tolerances
(:func:`pamid.sim.reference.dop853_replay`), restarted at every sample."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.errors import ConfigError
from pamid.identification.steps import choose_steps, log_error, tolerances
from pamid.io.report import _step_line
from pamid.models.arm import ARM_PARAMS
from pamid.pipeline import problem as problem_mod
from pamid.sim.reference import dop853_replay

runner = CliRunner()
FORMAT = {
    "time": {"column": "time_s", "unit": "s"},
    "signals": {
        "command": {"column": "valve_V", "unit": "V", "neutral": 5, "span": 5, "hold": "zoh"},
        "theta1": {"column": "theta1_deg", "unit": "deg"},
        "p_left": {"column": "p_left_kPa", "unit": "kPa", "reference": "gauge"},
        "p_right": {"column": "p_right_kPa", "unit": "kPa", "reference": "gauge"},
    },
}
ATOL = np.array([1e-12, 1e-10, 1e-4, 1e-4])  # rad, rad/s, Pa, Pa


@pytest.fixture(scope="module")
def ringing(tmp_path_factory):
    """A 3 s log of the short arm (Table 4) that starts from 400 / 200 kPa absolute, and an
    identify config for it with the default simulator settings at a 5 ms step."""
    d = tmp_path_factory.mktemp("ringing")
    synth = {
        "seed": 7,
        "parameters": {},
        "sample_time_ms": 10,
        "duration_s": 3,
        "step_ms": 0.25,
        "initial_pressure_kPa": [400, 200],
        "excitation": {
            "kind": "pid",
            "reference": {"kind": "multisine", "amplitude": 6, "frequencies_hz": [0.2, 0.5]},
            "pid": {"kp": 0.2, "ki": 0.4, "kd": 0.0},
        },
        "sensors": {"encoder_counts_per_rev": 8000, "pressure_noise_kPa": 0.5},
        "format": FORMAT,
        "output_dir": str(d),
        "logs": [{"name": "short", "configuration": "short", "path": "ring.csv"}],
    }
    (d / "synth.yaml").write_text(yaml.safe_dump(synth))
    api.synth(d / "synth.yaml")
    cfg = {
        "seed": 1,
        "output_dir": str(d / "out"),
        "format": FORMAT,
        "experiments": [{"name": "ring", "log": str(d / "ring.csv"), "configuration": "short"}],
        "fitness": {"variant": "rmse", "units": {"theta1": "deg", "p_left": "kPa", "p_right": "kPa"}},
        "simulator": {"step_ms": 5},  # the step of the ringing above (the arm's default is 2.5 ms)
    }
    path = d / "ring.yaml"
    path.write_text(yaml.safe_dump(cfg))
    problem = api.build_problem(path)
    e = problem.experiments[0]
    c, _ = problem.model.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    ref = dop853_replay(problem.model, c, problem._initial_states(e, c), e.inputs, e.dt, rtol=1e-10, atol=ATOL)
    return path, problem, ref


def _seeded_at_the_truth():
    """identify overrides: a tiny GA whose first population holds Table 4, no polish, no uncertainty."""
    seeds = {p.name: {"initial": float(v)} for p, v in zip(ARM_PARAMS, ARM_PARAMS.defaults, strict=True)}
    return {
        "ga": {"population": 16, "generations": 4, "polish": {"enabled": False}},
        "uncertainty": {"enabled": False},
        "parameters": seeds,
    }


def _errors(traces, ref):
    """Worst |simulated - DOP853| of theta1 (deg) and of the pressures (kPa)."""
    th = float(np.max(np.abs(traces["theta1_simulated"].to_numpy() - np.degrees(ref[:, 0]))))
    p = max(
        float(np.max(np.abs(traces[f"{s}_simulated"].to_numpy() - ref[:, j] / 1e3)))
        for j, s in ((1, "p_left"), (2, "p_right"))
    )
    return th, p


def test_the_log_starts_from_unequal_pressures_and_rings(ringing):
    _, problem, ref = ringing
    e = problem.experiments[0]
    assert e.measured[0, 1] - e.measured[0, 2] > 150e3  # Pa: the muscles start 200 kPa apart
    # the free response in the first 0.5 s swings back and forth (several sign changes of omega)
    dth = np.diff(ref[:50, 0])
    assert np.sum(np.diff(np.sign(dth)) != 0) >= 6


def test_default_settings_stay_within_0_01_deg_and_0_5_kpa_of_dop853(ringing):
    path, _, ref = ringing
    fixed = api.simulate(path, overrides={"simulator": {"step_check": "off"}})
    th5, p5 = _errors(fixed.traces, ref)
    assert th5 > 0.01  # the fixed 5 ms step does not follow the ringing
    auto = api.simulate(path)
    th, p = _errors(auto.traces, ref)
    assert th <= 0.01 and p <= 0.5, (th, p)
    lg = auto.step_check["logs"]["ring"]
    assert lg["within"] and lg["step_ms"] < 5.0
    assert auto.step_check["tolerance"] == {"theta1": 0.01, "p_left": 0.5, "p_right": 0.5}
    assert auto.step_check["units"] == {"theta1": "deg", "p_left": "kPa", "p_right": "kPa"}
    # the reported estimate is an estimate of this error (Richardson, RK4: the same order)
    assert 0.3 * th <= lg["error"]["theta1"] <= 3 * th


def test_the_step_doubling_estimate_tracks_the_true_error(ringing):
    _, problem, ref = ringing
    values = ARM_PARAMS.defaults.copy()
    for sub in (2, 4, 8):  # 5, 2.5, 1.25 ms
        est = log_error(problem, 0, values, sub)
        y, status = problem.trace(0, values, sub)
        assert status == 0
        true = np.max(np.abs(y - ref), axis=0)
        assert np.all(est <= 2.0 * true) and np.all(est >= 0.5 * true), (sub, est, true)


def test_choose_steps_halves_only_what_it_must(ringing):
    _, problem, _ = ringing
    tol = tolerances(problem)
    assert tol == pytest.approx([math.radians(0.01), 500.0, 500.0])
    ch = choose_steps(problem, ARM_PARAMS.defaults, tol)
    n = ch.substeps[0]
    assert ch.changed and ch.within == [True]
    # the step before it was over the tolerance: the choice is the longest step that passes
    assert np.any(log_error(problem, 0, ARM_PARAMS.defaults, n // 2) > tol)
    loose = tolerances(problem, {"theta1": 1.0})  # 1 deg: 5 ms is enough
    assert choose_steps(problem, ARM_PARAMS.defaults, loose).substeps == problem.substeps


def test_identify_refines_at_the_shorter_step(ringing):
    path, _, ref = ringing
    over = _seeded_at_the_truth()  # the GA's best rings like the plant did
    plain = api.identify(path, overrides={**over, "simulator": {"step_check": "off"}})
    r = api.identify(path, overrides=over)
    sc = r.step_check
    assert sc["refined"] and sc["nfev"] > 0 and sc["logs"]["ring"]["within"]
    assert sc["logs"]["ring"]["step_ms"] < 5.0
    # the result is scored at the chosen step: re-simulating it with those steps gives its fitness
    again = api.simulate(path, r.params)  # simulate chooses the same steps for the same set
    assert again.step_check["logs"] == sc["logs"]
    assert again.fitness == r.fitness
    # the local re-optimisation starts from the GA's best: never worse than it at the chosen step
    check = api.simulate(path, plain.params, overrides={"simulator": {"step_ms": sc["logs"]["ring"]["step_ms"]}})
    assert r.fitness >= check.fitness * (1 - 1e-12)
    assert r.evaluations == plain.evaluations + sc["nfev"]
    line = _step_line(sc)[0]
    assert f"ring {sc['logs']['ring']['step_ms']:.4g} ms [theta1 " in line and "re-optimised locally" in line


def test_a_passing_check_leaves_the_result_bit_identical(root, tmp_path):
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    for e in cfg["experiments"]:
        e["log"] = str(root / "data" / e["log"].split("/")[-1])
        e["window"] = [0.0, 3.0]
    cfg["ga"] = {"population": 8, "generations": 3, "polish": {"enabled": False}}
    cfg["uncertainty"] = {"enabled": False}
    p = tmp_path / "q.yaml"
    p.write_text(yaml.safe_dump(cfg))
    on = api.identify(p)
    off = api.identify(p, overrides={"simulator": {"step_check": "off"}})
    assert on.step_check["refined"] is False
    assert all(lg["within"] and lg["substeps"] == 2 for lg in on.step_check["logs"].values())
    assert on.params == off.params and on.fitness == off.fitness
    assert on.traces.equals(off.traces)


def test_the_tolerance_is_checked(ringing, tmp_path):
    path, _, _ = ringing
    with pytest.raises(ConfigError, match="unknown signal 'theta'"):
        api.simulate(path, overrides={"simulator": {"tolerance": {"theta": 0.01}}})
    bad = tmp_path / "bad.yaml"
    data = yaml.safe_load(path.read_text())
    data["simulator"] = {"tolerance": {"theta1": -1}}
    bad.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["simulate", str(bad), "--out", str(tmp_path / "b")])
    assert res.exit_code == 1 and "tolerance" in res.output and "Traceback" not in res.output


def test_simulate_warns_when_no_step_meets_the_tolerance(ringing, tmp_path):
    path, _, _ = ringing
    tight = tmp_path / "tight.yaml"
    data = yaml.safe_load(path.read_text())
    data["simulator"] = {"tolerance": {"theta1": 1e-15}}
    tight.write_text(yaml.safe_dump(data))
    res = runner.invoke(app, ["simulate", str(tight), "--out", str(tmp_path / "t"), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "log ring: the RK4 error estimate stays above the tolerance" in res.output
    quiet = runner.invoke(app, ["simulate", str(path), "--out", str(tmp_path / "q"), "--quiet"])
    assert "RK4 error" not in quiet.output
    metrics = (tmp_path / "t" / "metrics.json").read_text()
    assert '"within": false' in metrics


def test_a_set_unstable_at_the_longest_step_is_simulated_at_a_shorter_one(ringing):
    path, _, _ = ringing
    light = {"J_S": 200.0}  # kg mm^2: unstable at 5 ms steps (docs/model.md section 11)
    fixed = api.simulate(path, light, overrides={"simulator": {"step_check": "off"}})
    assert fixed.metrics["logs"]["ring"]["status"] == "unstable" and fixed.step_check is None
    auto = api.simulate(path, light)
    lg = auto.step_check["logs"]["ring"]
    assert auto.metrics["logs"]["ring"]["status"] == "ok" and lg["within"] and lg["step_ms"] < 5.0
    assert auto.fitness > 0


def test_a_tolerance_typo_is_refused_before_any_search(ringing):
    path, _, _ = ringing
    with pytest.raises(ConfigError, match="did you mean 'theta1'"):
        api.build_problem(path, overrides={"simulator": {"tolerance": {"theta": 0.01}}})


def test_the_step_check_settings_do_not_block_a_resume(ringing):
    from pamid.config import load_identify_config
    from pamid.ga.checkpoint import fingerprint

    path, _, _ = ringing
    a = load_identify_config(path)
    b = load_identify_config(path, {"simulator": {"step_check": "check", "tolerance": {"theta1": 0.1}}})
    c = load_identify_config(path, {"simulator": {"step_ms": 2.5}})
    assert fingerprint(a, []) == fingerprint(b, []) != fingerprint(c, [])


def test_check_mode_shortens_the_step_without_re_optimising(ringing):
    path, _, _ = ringing
    over = _seeded_at_the_truth()
    off = api.identify(path, overrides={**over, "simulator": {"step_check": "off"}})
    chk = api.identify(path, overrides={**over, "simulator": {"step_check": "check"}})
    sc = chk.step_check
    assert sc["mode"] == "check" and sc["refined"] is False and sc["nfev"] == 0
    assert sc["logs"]["ring"]["step_ms"] < 5.0 and chk.evaluations == off.evaluations
    assert chk.params == off.params  # the GA's result, only re-scored
    again = api.simulate(path, chk.params)
    assert again.step_check["logs"] == sc["logs"] and again.fitness == chk.fitness


def test_logs_with_different_sample_times_get_their_own_steps(ringing, tmp_path):
    """The ringing log at 10 ms and a copy decimated to 20 ms in one config: each log's step is
    chosen as it is for that log alone, and step x substeps is its own sample time."""
    import pandas as pd

    path, _, _ = ringing
    cfg = yaml.safe_load(path.read_text())
    df = pd.read_csv(cfg["experiments"][0]["log"])
    df.iloc[::2].to_csv(tmp_path / "ring20.csv", index=False)
    both = {**cfg, "experiments": [*cfg["experiments"], {"name": "ring20", "log": str(tmp_path / "ring20.csv")}]}
    alone = {**cfg, "experiments": both["experiments"][1:]}
    paths = []
    for name, c in (("both", both), ("alone", alone)):
        paths.append(tmp_path / f"{name}.yaml")
        paths[-1].write_text(yaml.safe_dump(c))
    sc = api.simulate(paths[0]).step_check
    logs = sc["logs"]
    assert set(logs) == {"ring", "ring20"}
    for name, dt_ms in (("ring", 10.0), ("ring20", 20.0)):
        assert logs[name]["step_ms"] * logs[name]["substeps"] == pytest.approx(dt_ms)
        assert logs[name]["step_ms"] <= 5.0 and logs[name]["within"]
    single = api.simulate(paths[1]).step_check["logs"]["ring20"]
    assert logs["ring20"]["substeps"] == single["substeps"]
    assert logs["ring20"]["error"] == pytest.approx(single["error"], rel=1e-12)
    # the ringing needs a step shorter than 5 ms on both logs
    assert logs["ring"]["substeps"] > 2 and logs["ring20"]["substeps"] > 4


def test_the_re_optimisation_at_the_shorter_step_uses_the_polish_step_sizes(ringing, monkeypatch):
    import importlib

    polish_module = importlib.import_module("pamid.ga.polish")  # the module (pamid.ga.polish is also its function)
    seen = []
    real = polish_module.polish

    def spy(*args, **kwargs):  # check_steps imports polish when it runs: it gets this one
        seen.append((kwargs.get("method"), kwargs.get("sigma0")))
        return real(*args, **kwargs)

    monkeypatch.setattr(polish_module, "polish", spy)
    path, problem, _ = ringing
    polish = {"enabled": True, "method": "CMA-ES", "maxiter": 1, "sigma0": [0.2, 0.05]}
    cfg = problem_mod._as_config(path, {"ga": {"polish": polish}})
    _, _, info = api.check_steps(cfg, problem, ARM_PARAMS.defaults.copy(), refine=True)  # the truth rings
    assert info["refined"] and seen and all(s == ("CMA-ES", [0.2, 0.05]) for s in seen)


def test_the_re_optimisation_at_the_shorter_step_runs_the_least_squares_polish(ringing):
    """With ``ga.polish.method: least-squares`` the re-optimisation gets the problem's residual
    vector (it was refused for want of one) and improves the ringing truth's fit at the
    shorter step, as the other methods do."""
    path, problem, _ = ringing
    cfg = problem_mod._as_config(path, {"ga": {"polish": {"enabled": True, "method": "least-squares", "maxiter": 20}}})
    values = ARM_PARAMS.defaults.copy()
    finer, refined, info = api.check_steps(cfg, problem, values, refine=True)  # the truth rings
    assert info["refined"] and info["nfev"] > 0
    before = float(finer.evaluate_params(values[None, :]).fitness[0])
    after = float(finer.evaluate_params(refined[None, :]).fitness[0])
    assert after >= before
