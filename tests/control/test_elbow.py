"""The pressure-regulated joint (``model: pam-joint``) in closed loop: the plant against the
open-loop replay and against scipy with the command held, the joint's PID and sliding-mode
laws by hand, tuning, the commands end to end and one-line config errors.

The schedule law below ignores the measurement and returns gains[0] (bar of differential
pressure) for the first gains[2] samples, then gains[1], so the plant's inputs are known
exactly: p1_cmd = p_atm + p0 + u / 2 bar, p2_cmd = p_atm + p0 - u / 2 bar. It is at module
level so that its kernel is cached (keyed by its source, see loop.kernel_for).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from numba.extending import register_jitable
from scipy.integrate import solve_ivp
from typer.testing import CliRunner

from pamid import api
from pamid.cli import app
from pamid.config.control import load_control_config
from pamid.control import laws
from pamid.control.loop import run_loop
from pamid.control.plants import elbow as JP
from pamid.control.problem import build_scenarios
from pamid.models import elbow as E
from pamid.models.elbow import ELBOW_PARAMS, ElbowDahlModel, elbow_dahl_rhs
from pamid.sim.replay import replay

U_FIRST, U_AFTER, N_FIRST = 0.8, -0.6, 150  # bar of p1 - p2; samples of the first level


@register_jitable
def held_differential(y, ref, state, gains, ch, ts):
    """Ignores the measurement: ``gains[0]`` for the first ``gains[2]`` samples, then
    ``gains[1]`` (state[0] counts the samples)."""
    state[0] = state[0] + 1.0
    if state[0] <= gains[2]:
        return gains[0]
    return gains[1]


def _config(root, tmp_path, name="elbow-smc", **changes):
    cfg = yaml.safe_load((root / "configs" / f"{name}.yaml").read_text())
    cfg["plant"]["parameters"] = str(root / "configs" / "laas-elbow.params.yaml")
    cfg["output_dir"] = str(tmp_path / "out")
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(cfg.get(key), dict):
            cfg[key].update(value)
        else:
            cfg[key] = value
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


@pytest.fixture(scope="module")
def held(tmp_path_factory, root):
    """The sine scenario (3 s) run with the held schedule: (scenario, traces (T, 6))."""
    path = _config(root, tmp_path_factory.mktemp("held"), simulation={"duration_s": 3.0})
    scen = build_scenarios(load_control_config(path))[0]
    gains = np.array([[U_FIRST], [U_AFTER], [N_FIRST]])
    r = run_loop(held_differential, gains, scen.inputs, record=True)
    assert r.status[0] == 0
    return scen, r.traces[:, :, 0]


def _held_inputs(inp):
    """The absolute pressure commands (T, 2) of the schedule, as the adapter makes them."""
    k = np.arange(inp.ref.shape[0])
    u = np.where(k < N_FIRST, U_FIRST, U_AFTER)
    p0, patm = inp.params[JP.JP0], inp.c_plant[E.PATM]
    return np.column_stack([patm + p0 + u * E.DP_PER_BAR, patm + p0 - u * E.DP_PER_BAR])


@pytest.mark.slow
def test_closed_loop_plant_equals_the_open_loop_replay(held):
    """The same held inputs through pamid's open-loop replay (the identification's simulator)
    give the closed loop's angle to rounding (measured: bit for bit)."""
    scen, tr = held
    inp = scen.inputs
    u = _held_inputs(inp)
    assert np.array_equal(tr[:, 1], np.where(np.arange(len(u)) < N_FIRST, U_FIRST, U_AFTER))  # not a stale kernel
    np.testing.assert_array_equal(tr[:, 2], u[:, 0] - inp.c_plant[E.PATM])
    model = ElbowDahlModel(omega_c=0.02, p_atm=101_300.0)
    r = replay(model, inp.c_plant[:, None], np.array([True]), inp.x0[:, None], u, inp.ts, inp.substeps, record=True)
    assert r.status[0] == 0
    np.testing.assert_allclose(tr[:, 0], r.traces[:, 0, 0], rtol=0, atol=1e-12)  # measured: equal bit for bit


@pytest.mark.slow
def test_closed_loop_plant_matches_scipy_with_the_command_held(held):
    """DOP853 (rtol 1e-10) on the joint's right-hand side, interval by interval with the
    commands held: the loop's RK4 at 2.5 ms agrees to 1e-6 rad and 0.3 Pa (measured: 2.1e-7 rad,
    0.063 Pa on p1, whose regulator is rate-limited after the second command, and 2e-5 Pa on p2)."""
    scen, tr = held
    inp = scen.inputs
    u = _held_inputs(inp)
    c = inp.c_plant

    def f(_t, x, uk):
        dx = np.empty(5)
        elbow_dahl_rhs(x, uk, c, dx)
        return dx

    x = inp.x0.copy()
    states = np.empty((len(u), 5))
    for k in range(len(u)):
        states[k] = x
        if k + 1 == len(u):
            break
        sol = solve_ivp(
            f, (0.0, inp.ts), x, method="DOP853", rtol=1e-10, atol=[1e-12, 1e-10, 1e-4, 1e-4, 1e-12], args=(u[k],)
        )
        assert sol.success
        x = sol.y[:, -1]
    assert math.degrees(np.ptp(states[:, 0])) > 5.0  # the joint moves
    # the regulators' exhaust rate limit (rexdp dpmax) acts on the second command's step
    assert np.max(np.abs(np.diff(states[:, 2]))) / inp.ts == pytest.approx(c[E.DPMAX] * c[E.REXDP], rel=1e-3)
    assert np.max(np.abs(tr[:, 0] - states[:, 0])) < 1e-6
    assert np.max(np.abs(tr[:, 4] - states[:, 2])) < 0.3
    assert np.max(np.abs(tr[:, 5] - states[:, 3])) < 0.3


@pytest.mark.slow
def test_the_initial_state_is_at_rest_on_its_holding_pressures(held):
    scen, _ = held
    inp = scen.inputs
    x0, c = inp.x0, inp.c_plant
    torque = E.muscle_torque(x0[0], x0[2], x0[3], c) - c[E.MGL] * math.sin(x0[0] + c[E.OFF])
    assert abs(torque) < 1e-9
    assert (x0[2] - x0[3]) / 1e5 == pytest.approx(inp.hold, rel=1e-12)
    assert inp.command_range == pytest.approx((-3.8, 3.8))  # 2 min(2.1 - 0, 4 - 2.1) bar


@pytest.fixture(scope="module")
def params():
    """The identified parameters, SI, by name."""
    vals = ELBOW_PARAMS.from_dict(api.load_params(_root() / "configs" / "laas-elbow.params.yaml", ELBOW_PARAMS))
    return dict(zip(ELBOW_PARAMS.names, ELBOW_PARAMS.to_si(vals), strict=True))


@pytest.fixture(scope="module")
def ch(params):
    """The controller's own joint constants (the identified set, Dahl options), p0 = 2.1 bar and
    the Dahl flag, then the loop's tail: command range +-3.8 bar, holding command 0.3 bar."""
    c, ok = ElbowDahlModel(omega_c=0.02).pack(np.array([[params[n] for n in ELBOW_PARAMS.names]]))
    assert ok[0]
    return np.concatenate([c[:, 0], [2.1e5, 1.0, -3.8, 3.8, 0.3]])


def _root():
    return Path(__file__).resolve().parents[2]


def test_joint_smc_by_hand(ch, params):
    """The sliding-mode law of docs/controllers.md section 8, written out from the parameter
    values (not from the packed rows' helpers)."""
    p = params
    lam, G, phi, lead, ts, p0, wc = 12.0, 40.0, 0.8, 0.15, 0.01, 2.1e5, 0.02
    gains = np.array([lam, G, phi, lead])

    def dahl(z, v):  # z' = v - |v| z / zh over ts, v held
        zs = p["zh"] * math.copysign(1.0, v)
        return zs + (z - zs) * math.exp(-abs(v) * ts / p["zh"])

    def friction(v, z):
        return (p["Fc"] + 2 * p["Fp"] * p0) * z / p["zh"] + p["Fs"] * math.exp(-((v / p["ws"]) ** 2)) * math.tanh(
            v / wc
        )

    def differential(theta, torque):  # bar, from Tondu's law at p0 +- d / 2
        a, b = 3 / math.tan(p["alpha0"]) ** 2, 1 / math.sin(p["alpha0"]) ** 2
        eps1 = p["eps0"] + p["R"] * (theta - p["theta0"]) / p["l0"]
        eps2 = p["eps0"] + p["deps2"] - p["R"] * (theta - p["theta0"]) / p["l0"]
        g1, g2 = (max(a * (1 - p["k"] * eps) ** 2 - b, 0.0) for eps in (eps1, eps2))
        ra = p["R"] * math.pi * p["r0"] ** 2
        return 2 * (torque / ra - (p0 - p["pth"]) * (g1 - g2)) / (g1 + g2) / 1e5

    def by_hand(theta, omega, ref, z):
        e, de = theta - ref[0], omega - ref[1]
        s = de + lam * e
        sw = s / phi if abs(s) <= phi else math.copysign(1.0, s)
        acc = ref[2] - lam * de - G * sw
        f = friction(ref[1], z)
        torque = p["J"] * acc + p["B"] * omega + f + p["mgl"] * math.sin(theta + p["offset"])
        t_ref = p["J"] * ref[2] + p["B"] * ref[1] + f + p["mgl"] * math.sin(ref[0] + p["offset"])
        return differential(theta, torque), differential(ref[0], t_ref), torque

    st = np.zeros(8)
    y1, ref1 = np.array([0.9, 0.2, 2.3e5, 1.9e5]), np.array([0.92, 0.25, -1.1, 3.0])  # outside the layer
    z1 = dahl(0.0, ref1[1])
    d1, r1, torque = by_hand(y1[0], y1[1], ref1, z1)
    u1 = laws.joint_smc(y1, ref1, st, gains, ch, ts)
    assert u1 == pytest.approx(d1, rel=1e-12)  # no lead on the first sample
    assert st[2] == pytest.approx(z1, rel=1e-12)
    # the differential pressure gives the model's torque at p0 +- d / 2 (both above pth here)
    assert E.muscle_torque(y1[0], p0 + d1 * 0.5e5, p0 - d1 * 0.5e5, ch) == pytest.approx(torque, rel=1e-12)
    y2, ref2 = np.array([0.905, 0.21, 2.3e5, 1.9e5]), np.array([0.925, 0.24, -1.2, 3.0])  # inside: s / phi
    z2 = dahl(z1, ref2[1])
    d2, r2, _ = by_hand(y2[0], y2[1], ref2, z2)
    u2 = laws.joint_smc(y2, ref2, st, gains, ch, ts)
    assert u2 == pytest.approx(d2 + lead * (r2 - r1) / ts, rel=1e-12)
    # the smooth Coulomb friction when the controller's model has no Dahl state
    smooth = ch.copy()
    smooth[laws.EL_DAHL] = 0.0
    f = (p["Fc"] + 2 * p["Fp"] * p0 + p["Fs"] * math.exp(-((0.25 / p["ws"]) ** 2))) * math.tanh(0.25 / wc)
    assert laws.joint_friction(0.25, 0.0, smooth) == pytest.approx(f, rel=1e-12)


def test_pid_on_the_joint_by_hand(ch):
    """bar of p1 - p2 per rad; the integral starts from the holding command (ch's last row,
    0.3 bar) and is held at the command range (+-3.8 bar)."""
    kp, ki, kd, tf, ts = 4.0, 16.0, 0.4, 0.01, 0.01
    st = np.zeros(8)
    g = np.array([kp, ki, kd, tf, 1.0])
    y = np.array([0.9, 0.0, 2.2e5, 2.0e5])
    u1 = laws.pid(y, np.array([0.92, 0, 0, 0]), st, g, ch, ts)
    e1 = 0.02
    assert u1 == pytest.approx(kp * e1 + ki * (0.3 / ki + e1 * ts), rel=1e-12)  # bumpless: 0.3 bar + kp e
    u2 = laws.pid(y, np.array([0.93, 0, 0, 0]), st, g, ch, ts)
    e2 = 0.03
    d = (ts / (tf + ts)) * (e2 - e1) / ts
    assert u2 == pytest.approx(kp * e2 + ki * (0.3 / ki + (e1 + e2) * ts) + kd * d, rel=1e-12)
    # anti-windup at the joint's range, not the arm's [-1, 1]: 2 bar is inside, 5 bar beyond
    st = np.zeros(8)
    laws.pid(y, np.array([0.9 + 2.0 / kp, 0, 0, 0]), st, np.array([kp, ki, 0.0, tf, 1.0]), ch, ts)
    assert st[0] > 0.3 / ki
    st = np.zeros(8)
    for _ in range(3):
        laws.pid(y, np.array([0.9 + 5.0 / kp, 0, 0, 0]), st, np.array([kp, ki, 0.0, tf, 1.0]), ch, ts)
    assert st[0] == pytest.approx(0.3 / ki, rel=1e-15)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["elbow-pid", "elbow-smc"])
def test_tuned_gains_beat_the_defaults(tmp_path, root, name):
    from pamid.control.plants.elbow import joint_closed_loop

    cfg = yaml.safe_load((root / "configs" / f"{name}.yaml").read_text())
    spec = joint_closed_loop().controllers[cfg["controller"]["type"]]
    # the defaults in the first population
    seeded = {**cfg["controller"], "gains": dict(zip(spec.gains, spec.defaults, strict=True))}
    p = _config(
        root, tmp_path, name, simulation={"duration_s": 6.0}, ga={"population": 16, "generations": 6}, controller=seeded
    )
    default = api.control(p)
    assert default.gains == dict(zip(spec.gains, spec.defaults, strict=True))
    for m in default.metrics["scenarios"].values():
        assert m["stable"] and set(m) >= {"theta", "saturation_fraction", "control_effort", "pressure_bar"}
    tuned = api.tune_controller(p)
    assert tuned.cost < default.cost
    again = api.control(p, tuned.gains)
    assert again.cost == pytest.approx(tuned.cost, rel=1e-12)


def test_commands_write_metrics_and_plots(tmp_path, root):
    p = _config(root, tmp_path, "elbow-pid", simulation={"duration_s": 4.0}, ga={"population": 8, "generations": 2})
    runner = CliRunner()
    res = runner.invoke(app, ["tune-controller", str(p), "--quiet"])
    assert res.exit_code == 0, res.output
    assert "fitness (weighted theta RMSE)" in res.output
    out = tmp_path / "out"
    assert {
        "gains.yaml",
        "metrics.json",
        "traces.parquet",
        "summary.md",
        "history.parquet",
        "convergence.png",
        "control_sine.png",
        "control_steps.png",
    } <= {f.name for f in out.iterdir()}
    res = runner.invoke(app, ["control", str(p), "--gains", str(out / "gains.yaml"), "--out", str(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    assert "theta RMSE" in res.output and "saturated" in res.output
    m = json.loads((tmp_path / "c" / "metrics.json").read_text())
    for name in ("sine", "steps"):
        s = m["scenarios"][name]
        assert set(s["theta"]) == {"rmse_deg", "max_deg"} and 0 <= s["saturation_fraction"] <= 1
        assert 0 <= s["pressure_bar"]["p1_min"] <= s["pressure_bar"]["p1_max"] <= 4.0
    import pandas as pd

    tr = pd.read_parquet(tmp_path / "c" / "traces.parquet")
    assert {"theta_ref_deg", "theta_deg", "dp_cmd_bar", "p1_cmd_bar", "p2_cmd_bar", "p1_bar", "p2_bar"} <= set(
        tr.columns
    )
    assert (tmp_path / "c" / "control_sine.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "change, message",
    [
        (
            {"theta2_controller": {"kp": 2.0}},
            "theta2_controller: applies to model pam-arm only, not pam-joint; remove it",
        ),
        ({"controller": {"type": "hosmc"}}, "controller.type: unknown controller type 'hosmc' for model pam-joint"),
        ({"controller": {"type": "tsmc"}}, "use one of pid, pid-standard, smc"),
        ({"controller": {"gains": {"lambda": 3.0}}}, "controller.gains: unknown gain 'lambda' for pid"),
        ({"plant": {"mean_presure_bar": 2.0}}, "plant.mean_presure_bar: unknown key"),
        ({"plant": {"mean_pressure_bar": 4.5}}, "plant: mean_pressure_bar 4.5 must lie inside regulator_bar [0, 4]"),
        ({"plant": {"parameters": "missing.params.yaml"}}, "parameter file not found"),
        ({"scenarios": [{"name": "s", "payload_kg": 1.0}]}, "scenarios[0].payload_kg: applies to model pam-arm only"),
        (
            {
                "scenarios": [
                    {"name": "low", "reference": {"kind": "sine", "offset": -20, "amplitude": 5, "unit": "deg"}}
                ]
            },
            "scenarios[0].reference (low): the joint cannot be held at -25.0 deg",
        ),
        (
            {"scenarios": [{"name": "c", "reference": {"kind": "circle"}}]},
            "a circle reference needs a plant with two axes",
        ),
        (
            {"constants": {"dead_time_ms": 20}},
            "constants.dead_time_ms: the closed loop does not model the regulator dead time",
        ),
        (
            {"model": "cascaded-tanks", "constants": None, "plant": None},
            "model: cascaded-tanks cannot be controlled: it has no closed-loop adapter",
        ),
    ],
)
def test_config_errors_are_one_line(tmp_path, root, change, message):
    cfg = yaml.safe_load(_config(root, tmp_path, "elbow-pid").read_text())
    for key, value in change.items():
        if value is None:
            cfg.pop(key, None)
        elif isinstance(value, dict) and isinstance(cfg.get(key), dict):
            cfg[key].update(value)
        else:
            cfg[key] = value
    if change.get("plant", {}) and "parameters" in change["plant"]:
        cfg["plant"]["parameters"] = str(tmp_path / "missing.params.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text(yaml.safe_dump(cfg))
    res = CliRunner().invoke(app, ["control", str(p), "--out", str(tmp_path / "o")])
    assert res.exit_code == 1, res.output
    assert message in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1, res.output
