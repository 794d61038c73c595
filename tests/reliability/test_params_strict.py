"""Parameter files are read as strictly as configs: a declared unit is honoured or refused, a
boolean is not a number, a value outside the model's physical validity is refused naming the
bound, one outside the config's search range is a warning, a missing parameter is an error
unless ``--defaults`` fills it, a huge integer and a malformed ``envelope:`` are one line; a
user's model file that exits at import is one line naming the file."""

from __future__ import annotations

import pytest
import yaml

from pamid import api
from pamid.errors import ConfigError, ModelError
from pamid.models.arm import ARM_PARAMS
from pamid.models.registry import load_python_model

from .hostile import invoke, one_error_line, small_config, write


def _params(d, *, parameters=None, units=None, drop=(), text=None, name="params.yaml", **extra):
    """A ``params.yaml`` of the arm at its defaults (the units of ARM_PARAMS), with
    ``parameters`` replacing values, ``units`` replacing declared units and ``drop`` deleted."""
    values = ARM_PARAMS.as_dict(ARM_PARAMS.defaults)
    values.update(parameters or {})
    declared = {p.name: p.unit for p in ARM_PARAMS}
    declared.update(units or {})
    for n in drop:
        values.pop(n)
        declared.pop(n)
    doc = {"model": "pam-arm", "fitness": 1.0, "parameters": values, "units": declared, **extra}
    p = d / name
    p.write_text(text if text is not None else yaml.safe_dump(doc, sort_keys=False))
    return p


def _simulate(root, d, params, *more, out="s"):
    cfg = write(d, small_config(root, d))
    return invoke("simulate", cfg, "--params", params, "--out", d / out, "--quiet", *more)


def _error(res) -> str:
    return one_error_line(res.output, res.exit_code)


def _used(d, out="s") -> dict:
    return yaml.safe_load((d / out / "params.yaml").read_text())["parameters"]


def test_a_declared_unit_is_converted_or_refused(root, tmp_path):
    """``units: {L0: m}`` with ``L0: 0.2538`` was used as 0.2538 mm."""
    res = _simulate(root, tmp_path, _params(tmp_path, parameters={"L0": 0.2538}, units={"L0": "m"}))
    assert res.exit_code == 0, res.output
    assert _used(tmp_path)["L0"] == pytest.approx(253.8, rel=1e-12)
    bad = _params(tmp_path, units={"J_S": "kg m^2"}, name="bad.yaml")
    line = _error(_simulate(root, tmp_path, bad, out="refused"))
    assert "units.J_S" in line and "'kg m^2'" in line and "'kg mm^2'" in line, line


@pytest.mark.parametrize("text", ["true", "yes", "false"])
@pytest.mark.parametrize("name", ["J_S", "Gain"])
def test_a_boolean_is_not_a_number(root, tmp_path, name, text):
    """``J_S: true`` and ``Gain: yes`` read as 1.0."""
    good = _params(tmp_path).read_text()
    value = ARM_PARAMS.as_dict(ARM_PARAMS.defaults)[name]
    p = _params(tmp_path, text=good.replace(f"  {name}: {value!r}\n", f"  {name}: {text}\n"))
    assert text in p.read_text()
    line = _error(_simulate(root, tmp_path, p))
    assert f"parameters.{name}" in line and "boolean" in line, line


@pytest.mark.parametrize(
    "values, shown",
    [
        ({"J_S": -5000.0}, ["J_S", "> 0"]),
        ({"Cr": 1.5}, ["Cr", "<= 1"]),
        ({"b": 100.0}, ["physical validity"]),  # b > L0 + r theta1_limit: the model's own rule
    ],
)
def test_a_value_outside_the_physical_validity_is_refused(root, tmp_path, values, shown):
    """``J_S: -5000`` simulated and reported fitness 0."""
    line = _error(_simulate(root, tmp_path, _params(tmp_path, parameters=values)))
    assert all(s in line for s in shown), line


def test_a_value_outside_the_search_range_is_a_warning(root, tmp_path):
    """``J_S: 1e9`` (search range 0 to 30000 kg mm^2) simulated without a word."""
    res = _simulate(root, tmp_path, _params(tmp_path, parameters={"J_S": 1e9}))
    assert res.exit_code == 0, res.output
    warned = [ln for ln in res.output.splitlines() if ln.startswith("warning:") and "J_S" in ln]
    assert len(warned) == 1 and "search range" in warned[0], res.output
    assert _used(tmp_path)["J_S"] == 1e9


def test_a_missing_parameter_is_an_error_unless_defaults_fill_it(root, tmp_path):
    """A params.yaml with a parameter deleted, or a plain mapping with only J_S, took the
    defaults for the rest without a word."""
    line = _error(_simulate(root, tmp_path, _params(tmp_path, drop=["Cr"])))
    assert "missing" in line and "Cr" in line and "--defaults" in line, line
    plain = tmp_path / "plain.yaml"
    plain.write_text("J_S: 16000.0\n")
    line = _error(_simulate(root, tmp_path, plain))
    assert "missing" in line and "J_L" in line and "Gain" in line and "--defaults" in line, line
    res = _simulate(root, tmp_path, plain, "--defaults", out="filled")
    assert res.exit_code == 0, res.output
    used = _used(tmp_path, "filled")
    assert used["J_S"] == 16000.0 and used["J_L"] == ARM_PARAMS["J_L"].default
    cfg = write(tmp_path, small_config(root, tmp_path))
    line = _error(invoke("assess", cfg, "--params", plain, "--no-profiles", "--out", tmp_path / "a"))
    assert "missing" in line and "--defaults" in line, line
    assert "--defaults" in invoke("assess", "--help").output
    with pytest.raises(ConfigError, match="missing"):
        api.load_params(plain)
    assert api.load_params(plain, defaults=True) == {**ARM_PARAMS.as_dict(ARM_PARAMS.defaults), "J_S": 16000.0}


def test_a_huge_integer_is_one_line(root, tmp_path):
    """A 400-digit integer was an internal error (OverflowError)."""
    good = _params(tmp_path).read_text()
    p = _params(tmp_path, text=good.replace("  J_S: 15960.7\n", "  J_S: " + "9" * 400 + "\n"))
    line = _error(_simulate(root, tmp_path, p))
    assert "parameters.J_S" in line and "too large for a float" in line, line


@pytest.mark.parametrize(
    "envelope, shown",
    [
        ({"inputs": {"u_cmd": [0.1]}}, "[lo, hi]"),
        ({"inputs": {"u_cmd": [0.5, 0.1]}}, "lo <= hi"),
        ({"inputs": {"u_cmd": [0.0, ".nan"]}}, "finite"),
        ({"outputs": {"nope": [0.0, 1.0]}}, "unknown signal 'nope'"),
        ({"inputs": [1, 2]}, "mapping"),
        ([1, 2], "mapping"),
    ],
)
@pytest.mark.parametrize("command", ["simulate", "assess"])
def test_a_malformed_envelope_is_one_line(root, tmp_path, envelope, shown, command):
    """One-element ranges and unknown names in ``envelope:`` were internal errors."""
    p = _params(tmp_path, envelope=envelope)
    if ".nan" in str(envelope):
        p.write_text(p.read_text().replace("'.nan'", ".nan"))
    cfg = write(tmp_path, small_config(root, tmp_path))
    extra = ["--no-profiles"] if command == "assess" else []
    line = _error(invoke(command, cfg, "--params", p, "--out", tmp_path / "s", "--quiet", *extra))
    assert "envelope" in line and shown in line, line


def test_a_model_file_that_exits_at_import_is_one_line(root, tmp_path):
    """A user's model file calling ``sys.exit(3)`` at import ended pamid silently with code 3."""
    bad = tmp_path / "exits.py"
    bad.write_text("import sys\n\nsys.exit(3)\n")
    cfg = yaml.safe_load((root / "examples" / "muscle-bench" / "identify.yaml").read_text())
    cfg["model"] = {"python": f"{bad}:Bench"}
    line = _error(invoke("identify", write(tmp_path, cfg), "--quiet", "--out", tmp_path / "o"))
    assert "exits.py" in line and "SystemExit" in line and "3" in line, line
    with pytest.raises(ModelError, match="exits.py:3"):
        load_python_model(f"{bad}:Bench")
