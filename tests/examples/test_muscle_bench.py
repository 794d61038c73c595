"""examples/muscle-bench: a user's own model file, end to end as the README runs it.

The folder is copied to a temporary one (without generated logs and runs) and its three
commands run there through the CLI: ``pamid synth synth.yaml``, ``pamid identify
identify.yaml`` and ``pamid simulate identify.yaml --params truth.params.yaml``. Every
identified parameter must lie within 2 % of the truth that made the logs.
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from pamid.cli import app
from pamid.errors import ModelError
from pamid.models.registry import load_python_model

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "muscle-bench"

runner = CliRunner()


@pytest.fixture()
def bench(tmp_path, monkeypatch) -> Path:
    """A copy of the example folder, as a user would copy it, and the current directory."""
    dst = tmp_path / "muscle-bench"
    shutil.copytree(EXAMPLE, dst, ignore=shutil.ignore_patterns("logs", "runs", "__pycache__"))
    monkeypatch.chdir(dst)
    return dst


def test_model_loads_and_checks():
    desc = load_python_model(f"{EXAMPLE / 'model.py'}:MuscleBench")
    assert desc.name == "muscle-bench"
    assert desc.inputs == ("p_cmd",) and desc.outputs == ("x", "p")
    assert desc.units() == {"x": "mm", "p": "kPa"}
    assert set(desc.constants.model_fields) == {"L0_mm", "p_atm_kPa", "g_m_s2", "k_stop_N_mm", "v_coulomb_mm_s"}
    assert desc.params.names == ("m", "c", "Fc", "tau", "b", "n")
    model = desc.default_model()
    assert model.p_atm == pytest.approx(101_300.0) and model.L0 == pytest.approx(0.2)
    # the truth is valid, and the synth start (no x given) is the static equilibrium
    truth = yaml.safe_load((EXAMPLE / "truth.params.yaml").read_text())["parameters"]
    spec = model.params
    c, valid = model.pack(spec.to_si(spec.from_dict(truth))[None, :])
    assert bool(valid[0])
    x0 = model.initial_state({"p_cmd": 401_300.0}, {}, c)
    dx = x0 * math.nan
    type(model).derivative(x0, np.array([[401_300.0]]), c, dx, slice(None))
    assert 0.0 < x0[0, 0] < model.L0 - truth["b"] * 1e-3 / math.sqrt(3.0)  # lifted, not beyond full contraction
    assert x0[2, 0] == 401_300.0 and x0[1, 0] == 0.0
    assert abs(dx[1, 0]) < 1e-9 and dx[0, 0] == 0.0 and dx[2, 0] == 0.0
    # a braid too short to reach the rest length is invalid
    bad = spec.from_dict({**truth, "b": 190.0})
    assert not bool(model.pack(spec.to_si(bad)[None, :])[1][0])


def test_broken_copy_names_file_and_function(tmp_path):
    """An equation function that returns too few derivatives: one line naming the file, the
    line and the function, at load time."""
    src = (EXAMPLE / "model.py").read_text()
    line = "(u.p_cmd - x.p) / p.tau)\n"
    assert line in src
    broken = tmp_path / "broken_model.py"
    broken.write_text(src.replace(", " + line, ")\n"))
    with pytest.raises(ModelError) as info:
        load_python_model(f"{broken}:MuscleBench")
    msg = info.value.one_line()
    assert "\n" not in msg
    assert str(broken) in msg and "MuscleBench.rhs" in msg
    assert "returns 2 values for 3 states" in msg
    line_no = int(msg.split(f"{broken}:")[1].split(":")[0])
    assert "return (x.v" in broken.read_text().splitlines()[line_no - 1]


def test_an_unknown_state_is_named_with_its_line(tmp_path):
    src = (EXAMPLE / "model.py").read_text().replace("friction = p.c * x.v", "friction = p.c * x.velocity", 1)
    broken = tmp_path / "typo_model.py"
    broken.write_text(src)
    with pytest.raises(ModelError) as info:
        load_python_model(f"{broken}:MuscleBench")
    msg = info.value.one_line()
    assert "x.velocity: no such state" in msg and "known: x, v, p" in msg
    line_no = int(msg.split(f"{broken}:")[1].split(":")[0])
    assert "x.velocity" in broken.read_text().splitlines()[line_no - 1]


def test_the_generated_kernels_match_the_equations(tmp_path):
    """The generated lane kernels give the equations' own numbers (an independent numpy
    transcription of the docstring's equations), on a population of states."""
    model = load_python_model(f"{EXAMPLE / 'model.py'}:MuscleBench").default_model()
    truth = yaml.safe_load((EXAMPLE / "truth.params.yaml").read_text())["parameters"]
    spec = model.params
    th = spec.to_si(spec.from_dict(truth))
    c, valid = model.pack(np.repeat(th[None, :], 3, axis=0))
    assert valid.all()
    x = np.array([[0.01, -0.002, 0.05], [0.1, -0.3, 0.0], [3.0e5, 2.2e5, 4.5e5]])
    u = np.array([[3.5e5, 2.0e5, 4.2e5]])
    dx = np.empty_like(x)
    type(model).derivative(x, u, c, dx, slice(None))
    m, cv, fc, tau, b, n = th
    length = 0.2 - x[0]
    force = np.maximum(x[2] - 101_300.0, 0) * np.maximum(3 * length**2 - b**2, 0) / (4 * math.pi * n**2)
    acc = (force + 1e5 * np.maximum(-x[0], 0) - m * 9.81 - cv * x[1] - fc * np.tanh(x[1] / 5e-3)) / m
    assert np.allclose(dx[0], x[1], rtol=1e-15) and np.allclose(dx[1], acc, rtol=1e-12)
    assert np.allclose(dx[2], (u[0] - x[2]) / tau, rtol=1e-15)
    y = np.empty((2, 3))
    type(model).output(x, c, y, slice(None))
    assert np.array_equal(y, x[[0, 2]])
    assert list(type(model).check(x, c, slice(None))) == [True, True, True]
    x[2, 1] = -1.0
    assert list(type(model).check(x, c, slice(None))) == [True, False, True]


@pytest.mark.slow
def test_synth_identify_recovers_truth(bench):
    res = runner.invoke(app, ["synth", "synth.yaml"])
    assert res.exit_code == 0, res.output
    assert (bench / "logs" / "steps.csv").is_file() and (bench / "logs" / "multisine.csv").is_file()

    res = runner.invoke(app, ["identify", "identify.yaml", "--quiet"])
    assert res.exit_code == 0, res.output
    found = yaml.safe_load((bench / "runs" / "identify" / "params.yaml").read_text())
    assert found["model"] == "muscle-bench"
    assert math.isfinite(found["fitness"]) and found["fitness"] > 0
    truth = yaml.safe_load((bench / "truth.params.yaml").read_text())["parameters"]
    assert set(found["parameters"]) == set(truth)
    errors = {k: found["parameters"][k] / v - 1.0 for k, v in truth.items()}
    assert all(abs(e) < 0.02 for e in errors.values()), errors

    # the truth replayed through the same fitness: the identified set fits the noisy logs as
    # well (noise-level RMSEs: 0.05 mm and 0.5 kPa, weighted 10 : 1, so a fitness near 1)
    res = runner.invoke(app, ["simulate", "identify.yaml", "--params", "truth.params.yaml", "--out", "runs/truth"])
    assert res.exit_code == 0, res.output
    at_truth = json.loads((bench / "runs" / "truth" / "metrics.json").read_text())["fitness"]
    assert math.isfinite(at_truth) and 0.9 < at_truth <= found["fitness"] * (1 + 1e-9)

    # the first samples estimated per log (simulator.initial_state: estimate): the model's
    # start takes the per-candidate arrays; a short polish from the truth keeps the fit and
    # puts each log's first x and p within a few noise levels of the measured ones
    from pamid import api

    truth_si = {k: float(v) for k, v in truth.items()}
    est = api.identify(
        "identify.yaml",
        overrides={
            "simulator": {"initial_state": "estimate", "initial_signals": ["x", "p"]},
            "parameters": {k: {"initial": v} for k, v in truth_si.items() if k != "m"},
            "ga": {"population": 8, "generations": 2, "polish": {"enabled": True, "maxiter": 200}},
            "output_dir": "runs/estimate",
        },
    )
    assert math.isfinite(est.fitness) and est.fitness > 0.9 * at_truth
    first = np.loadtxt(bench / "logs" / "steps.csv", delimiter=",", skiprows=1, max_rows=1)
    header = (bench / "logs" / "steps.csv").read_text().splitlines()[0].split(",")
    x_first, p_first = first[header.index("x_mm")], first[header.index("p_kPa")]
    start = est.initial_state["steps"]
    # fitness units: mm and kPa absolute (the log's pressures are gauge)
    assert abs(start["x"] - x_first) < 0.5 and abs(start["p"] - (p_first + 101.3)) < 5.0, start


def test_config_naming_a_model_file_loads_from_any_working_directory(tmp_path, monkeypatch):
    """The model file is found against the config's folder, also when the config is loaded
    from elsewhere, validated again (an assignment) or merged with overrides."""
    from pamid.config import load_identify_config
    from pamid.pipeline.problem import _as_config

    monkeypatch.chdir(tmp_path)
    cfg = load_identify_config(EXAMPLE / "identify.yaml")
    assert cfg.model_name == "muscle-bench" and cfg.model.python == f"{EXAMPLE / 'model.py'}:MuscleBench"
    cfg.output_dir = tmp_path / "elsewhere"  # re-validates the whole config
    over = _as_config(cfg, {"ga": {"generations": 3}})
    assert over.ga.generations == 3 and over.build_model().name == "muscle-bench"


def test_a_kernel_numba_cannot_compile_is_one_line_naming_the_file_and_function(tmp_path):
    """A plain Python helper called from a kernel (no @kernel) runs in numpy form but not in
    numba: the compile error becomes one line with the file, the line and the function."""
    from pamid.sim.replay import replay

    src = (EXAMPLE / "model.py").read_text()
    assert "        friction = p.c * x.v + " in src
    src = src.replace("        friction = p.c * x.v + ", "        friction = undecorated(x.x) + p.c * x.v + ", 1)
    src += "\n\ndef undecorated(z):\n    return 0.0 * z\n"
    path = tmp_path / "uncompilable.py"
    path.write_text(src)
    desc = load_python_model(f"{path}:MuscleBench")  # the numpy-form check passes
    model = desc.default_model()
    c, valid = model.pack(model.params.to_si(model.params.defaults)[None, :])
    x0 = model.initial_state({"p_cmd": 300_000.0}, {}, c)
    with pytest.raises(ModelError) as info:
        replay(model, c, valid, x0, np.full((20, 1), 300_000.0), 0.01, 2)
    msg = str(info.value)
    assert "\n" not in msg and f"{path}:" in msg and ": rhs" in msg
    assert "Untyped global name 'undecorated'" in msg
    line = int(msg.split(f"{path}:")[1].split(":")[0])  # the user's own line, not generated code's
    assert "undecorated(x.x)" in path.read_text().splitlines()[line - 1]
