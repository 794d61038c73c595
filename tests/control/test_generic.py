"""The generic closed loop: a PID on any model's input tracking one of its states.

The muscle bench (examples/muscle-bench, a user's Equations model with no adapter of its own)
is controlled by ``pamid control`` and tuned by ``pamid tune-controller``. The oracle is an
independent simulation: the bench's equations written out here, integrated by scipy's DOP853
between samples with the command held, and the discrete PID written out from its documented
law (parallel form, derivative through a first-order filter, clamping anti-windup, the integral
starting from the holding command).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.config.control import load_control_config
from pamid.errors import ConfigError

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "muscle-bench"
runner = CliRunner()


@pytest.fixture()
def bench(tmp_path) -> Path:
    dst = tmp_path / "muscle-bench"
    shutil.copytree(EXAMPLE, dst, ignore=shutil.ignore_patterns("logs", "runs", "__pycache__"))
    return dst


def _config(bench: Path, **changes) -> Path:
    cfg = yaml.safe_load((bench / "control.yaml").read_text())
    cfg["output_dir"] = str(bench / "runs" / "control")
    for dotted, value in changes.items():
        node = cfg
        *head, last = dotted.split(".")
        for k in head:
            node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
    path = bench / "test-control.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def _bench_rhs(truth: dict, p_atm: float, u_si: float):
    """The bench of examples/muscle-bench/README.md, written out (SI)."""
    m, c, fc, tau = truth["m"], truth["c"], truth["Fc"], truth["tau"]
    b, n = truth["b"] * 1e-3, truth["n"]
    l0, g, k_stop, v_c = 0.2, 9.81, 100e3, 5e-3

    def rhs(t, s):
        x, v, p = s
        length = l0 - x
        force = max(p - p_atm, 0.0) * max(3.0 * length**2 - b**2, 0.0) / (4.0 * math.pi * n**2)
        dv = (force + k_stop * max(-x, 0.0) - c * v - fc * math.tanh(v / v_c)) / m - g
        return [v, dv, (u_si - p) / tau]

    return rhs


def test_pid_on_a_user_model_matches_an_independent_simulation(bench):
    path = _config(
        bench,
        **{
            "plant.noise": 0.0,
            "simulation.duration_s": 2.0,
            "scenarios": [
                {
                    "name": "step",
                    "reference": {"kind": "step", "offset": 40, "times_s": [0.5], "levels": [50], "rise_s": 0.2},
                }
            ],
        },
    )
    gains = {"kp": 6.0, "ki": 60.0, "kd": 0.3, "tf": 0.02}
    res = api.control(path, gains)
    tr = res.traces
    assert list(tr.columns[:4]) == ["scenario", "time_s", "x_ref_mm", "x_mm"]
    assert res.unit == "mm" and res.metrics["scenarios"]["step"]["x"]["rmse_mm"] > 0

    cfg = load_control_config(path)
    truth = yaml.safe_load((bench / "truth.params.yaml").read_text())["parameters"]
    p_atm, ts = 101_300.0, 0.01
    lo, hi = 0.0, 600.0
    ref = tr["x_ref_mm"].to_numpy()
    # the plant starts on the reference at rest, its pressure at the initial command (the model's start)
    state = [ref[0] * 1e-3, 0.0, 280e3 + p_atm]
    integral, deriv, e_prev, started = 280.0 / gains["ki"], 0.0, 0.0, False
    xs, cmds = [], []
    for k in range(len(ref)):
        xs.append(state[0] * 1e3)
        e = ref[k] - state[0] * 1e3  # mm
        de = (e - e_prev) / ts if started else 0.0
        deriv += ts / (gains["tf"] + ts) * (de - deriv)
        e_prev, started = e, True
        trial = integral + e * ts
        u_try = gains["kp"] * e + gains["ki"] * trial + gains["kd"] * deriv
        if lo <= u_try <= hi:
            integral = trial
        u = min(max(gains["kp"] * e + gains["ki"] * integral + gains["kd"] * deriv, lo), hi)
        cmds.append(u)
        sol = solve_ivp(
            _bench_rhs(truth, p_atm, u * 1e3 + p_atm), (0.0, ts), state, method="DOP853", rtol=1e-11, atol=1e-12
        )
        state = list(sol.y[:, -1])
    assert cfg.simulation.sample_time_ms == 10.0
    np.testing.assert_allclose(tr["x_mm"].to_numpy(), xs, atol=2e-4)  # mm; RK4 at 2 ms against DOP853
    np.testing.assert_allclose(tr["command"].to_numpy(), cmds, atol=5e-3)  # kPa
    assert abs(xs[-1] - 50.0) < 1.0  # the loop settles on the step


def test_tune_controller_and_cli_on_a_user_model(bench):
    path = _config(bench, **{"ga.population": 12, "ga.generations": 3, "simulation.duration_s": 4.0})
    given = api.control(path)
    tuned = api.tune_controller(path)
    assert tuned.cost <= given.cost  # elitist, seeded with the config's gains
    assert set(tuned.gains) == {"kp", "ki", "kd", "tf"}
    r = runner.invoke(app, ["control", str(path), "--force", "--quiet"])
    assert r.exit_code == 0, r.output
    out = bench / "runs" / "control"
    assert (out / "control_steps.png").is_file() and (out / "traces.parquet").is_file()
    assert "x RMSE [mm]" in (out / "summary.md").read_text()


@pytest.mark.parametrize(
    ("change", "where", "words"),
    [
        ({"scenarios.0.theta2_deg": 30.0}, "scenarios[0].theta2_deg", "applies to model pam-arm"),
        ({"scenarios.0.reference.unit": "deg"}, "scenarios[0].reference.unit", "not a unit of the length x"),
        ({"plant.track": "v"}, "plant.track", "also a state"),
        ({"plant.drive": "p"}, "plant.drive", "a controller may drive"),
        ({"plant.command.unit": "mm"}, "plant.command.unit", "not a unit of the pressure p_cmd"),
        ({"controller.error_unit": "deg"}, "controller.error_unit", "remove error_unit"),
        ({"plant.command.range": [600, 0]}, "plant.command", "lower end must be below"),
    ],
)
def test_a_wrong_plant_setting_is_one_message_naming_it(bench, change, where, words):
    path = _config(bench, **change)
    with pytest.raises(ConfigError) as info:
        api.control(path)
    text = str(info.value)
    assert where in text and words in text and "\n" not in text
