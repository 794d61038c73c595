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
    assert model.p_atm == pytest.approx(101_300.0)
    # the truth is valid, and the synth start (no x given) is the static equilibrium
    truth = yaml.safe_load((EXAMPLE / "truth.params.yaml").read_text())["parameters"]
    spec = model.params
    c, valid = model.pack(spec.to_si(spec.from_dict(truth))[None, :])
    assert bool(valid[0])
    x0 = model.initial_state({"p_cmd": 401_300.0}, {}, c)
    dx = x0 * math.nan
    type(model).derivative(x0, np.array([[401_300.0]]), c, dx, slice(None))
    assert 0.0 < x0[0, 0] < model.L0 - truth["b"] * 1e-3 / math.sqrt(3.0)  # lifted, not beyond full contraction
    assert abs(dx[1, 0]) < 1e-9 and dx[0, 0] == 0.0 and dx[2, 0] == 0.0
    # a braid too short to reach the rest length is invalid
    bad = spec.from_dict({**truth, "b": 190.0})
    assert not bool(model.pack(spec.to_si(bad)[None, :])[1][0])


def test_broken_copy_names_file_and_function(tmp_path):
    src = (EXAMPLE / "model.py").read_text()
    line = "    dx[2, w] = (u[0, w] - p) * c[INV_TAU, w]\n"
    assert line in src
    broken = tmp_path / "broken_model.py"
    broken.write_text(src.replace(line, line.replace("dx[2, w]", "dx[5, w]")))
    with pytest.raises(ModelError) as info:
        load_python_model(f"{broken}:MuscleBench")
    msg = info.value.one_line()
    assert "\n" not in msg
    assert str(broken) in msg and "bench_derivative" in msg
    assert "index" in msg and "3 states" in msg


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
    assert "    stop = c[KSTOP, w] * maximum(-pos, 0.0)\n" in src
    src = src.replace(
        "    stop = c[KSTOP, w] * maximum(-pos, 0.0)\n",
        "    stop = c[KSTOP, w] * maximum(-pos, 0.0) + undecorated(pos)\n",
        1,
    )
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
    assert "\n" not in msg and f"{path}:" in msg and ": bench_derivative" in msg
    assert "Untyped global name 'undecorated'" in msg
    line = int(msg.split(f"{path}:")[1].split(":")[0])
    assert "undecorated(pos)" in path.read_text().splitlines()[line - 1]
