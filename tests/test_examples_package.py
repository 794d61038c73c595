"""The examples shipped inside the package (``pamid.examples``, ``pamid example``)."""

from __future__ import annotations

from importlib import resources

import pytest
import yaml
from typer.testing import CliRunner

from pamid import examples
from pamid.cli import app
from pamid.errors import OutputError, PamidError

runner = CliRunner()


def _keys(config: dict) -> dict:
    """A config with its paths reduced to file names (they differ by folder only)."""
    out = dict(config)
    out.pop("output_dir", None)
    out["experiments"] = [{**e, "log": e["log"].split("/")[-1]} for e in config.get("experiments", [])]
    return out


@pytest.mark.parametrize("name", examples.names())
def test_packaged_config_is_the_repository_config(root, name):
    """Same keys and values as configs/NAME.yaml: an example gives the repository config's numbers."""
    repo = root / "configs" / f"{name}.yaml"
    if not repo.is_file():
        pytest.skip("not a checkout")
    packaged = yaml.safe_load(examples.config_resource(name).read_text())
    assert _keys(packaged) == _keys(yaml.safe_load(repo.read_text()))
    assert packaged["output_dir"] == f"runs/{name}"


def test_packaged_logs_are_the_repository_logs(root):
    data = resources.files("pamid.examples") / "data"
    for name in ("sample_short.csv", "sample_long.csv"):
        if not (root / "data" / name).is_file():
            pytest.skip("not a checkout")
        assert (data / name).read_bytes() == (root / "data" / name).read_bytes(), (
            f"src/pamid/examples/data/{name} differs from data/{name}: copy it over"
        )


def test_write_every_example_loads(tmp_path):
    from pamid.config import load_identify_config
    from pamid.config.control import load_control_config

    for name in examples.names():
        folder = tmp_path / name
        written = examples.write(name, folder)
        assert written[0] == folder / f"{name}.yaml" and (folder / "README.md").is_file()
        assert f"pamid {examples.EXAMPLES[name].command} {name}.yaml" in (folder / "README.md").read_text()
        if examples.EXAMPLES[name].command == "identify":
            cfg = load_identify_config(written[0])
            assert all(e.log.is_file() and e.log.parent == (folder / "data").resolve() for e in cfg.experiments)
        else:
            cfg = load_control_config(written[0])
        assert cfg.output_dir == (folder / "runs" / name).resolve()


def test_write_refuses_unknown_name_and_used_folder(tmp_path):
    with pytest.raises(PamidError, match="no example named 'nope'.*quickstart"):
        examples.write("nope", tmp_path / "x")
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "keep.txt").write_text("mine")
    with pytest.raises(OutputError, match="not empty"):
        examples.write("quickstart", tmp_path / "used")
    assert [p.name for p in (tmp_path / "used").iterdir()] == ["keep.txt"]
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError, match="not a folder"):
        examples.write("quickstart", tmp_path / "file")
    examples.write("tune-quick", tmp_path / "empty")  # an empty folder is fine
    examples.write("hosmc-paper", tmp_path / "new" / "deeper")


def test_cli_example(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for args in (["example"], ["example", "--list"]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
        assert all(n in res.output for n in examples.names())
    res = runner.invoke(app, ["example", "quickstart", "q"])
    assert res.exit_code == 0, res.output
    assert "run it: pamid identify q/quickstart.yaml" in res.output
    assert (tmp_path / "q" / "data" / "sample_long.csv").is_file()
    res = runner.invoke(app, ["example", "tune-quick"])  # DIR defaults to NAME
    assert res.exit_code == 0 and (tmp_path / "tune-quick" / "tune-quick.yaml").is_file()
    for args, what in ((["example", "quickstart", "q"], "not empty"), (["example", "bogus"], "no example named")):
        res = runner.invoke(app, args)
        assert res.exit_code == 1
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and what in lines[0], res.output


def test_version_is_single_sourced(root):
    """The version is one attribute, pamid._version.__version__ (pamid.__version__ is it);
    pyproject.toml reads it from there."""
    import re

    import pamid

    assert re.fullmatch(r"\d+\.\d+\.\d+.*", pamid.__version__)
    pyproject = root / "pyproject.toml"
    if not pyproject.is_file():
        pytest.skip("not a checkout")
    text = pyproject.read_text()
    assert 'dynamic = ["version"]' in text and 'version = { attr = "pamid._version.__version__" }' in text
    from pamid import _version

    assert pamid.__version__ is _version.__version__
    project = text.split("[project]", 1)[1].split("\n[", 1)[0]
    assert not re.search(r"^version\s*=", project, flags=re.M)  # no second version in [project]
