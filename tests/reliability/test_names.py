"""Names are names, not paths; a checkpoint reads only its own files."""

from __future__ import annotations

import json
import pathlib
import re

import pytest
import yaml
from hypothesis import given, strategies as st

from pamid import api
from pamid.config import load_identify_config, load_synth_config
from pamid.config.control import load_control_config
from pamid.errors import CheckpointError, ConfigError
from pamid.ga import load_checkpoint

from .hostile import HOSTILE, invoke, one_error_line, small_config, write

PLAIN = st.text(st.characters(blacklist_categories=("Cc", "Cs"), blacklist_characters="/\\"), min_size=1, max_size=20)


@st.composite
def not_a_name(draw):
    """A name with a path separator or a control character somewhere, or '.' / '..'."""
    kind = draw(st.sampled_from(["separator", "control", "dots"]))
    if kind == "dots":
        return draw(st.sampled_from([".", "..", " .. "]))
    bad = draw(st.sampled_from(["/", "\\"]) if kind == "separator" else st.characters(whitelist_categories=("Cc",)))
    text = draw(PLAIN | st.just(""))
    at = draw(st.integers(0, len(text)))
    return text[:at] + bad + text[at:]


@given(name=not_a_name(), where=st.sampled_from(["experiment", "synth", "scenario"]))
@HOSTILE
def test_a_name_that_is_a_path_is_refused(root, tmp_path_factory, name, where):
    d = tmp_path_factory.mktemp("names")
    if where == "experiment":
        cfg = small_config(root, d)
        cfg["experiments"][0]["name"] = name
        load, key = load_identify_config, "experiments[0].name"
    elif where == "synth":
        cfg = yaml.safe_load((root / "configs" / "synth-sample.yaml").read_text())
        cfg["logs"][0]["name"] = name
        load, key = load_synth_config, "logs[0].name"
    else:
        cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
        cfg["scenarios"][0]["name"] = name
        load, key = load_control_config, "scenarios[0].name"
    with pytest.raises(ConfigError, match=re.escape(f"c.yaml: {key}: name ") + ".* is not a plain name") as exc:
        load(write(d, cfg))
    assert "\n" not in str(exc.value)


@given(name=PLAIN.filter(lambda s: s.strip() not in (".", "..")))
@HOSTILE
def test_a_plain_name_is_kept(root, tmp_path_factory, name):
    d = tmp_path_factory.mktemp("plain")
    cfg = small_config(root, d)
    cfg["experiments"][0]["name"] = name
    assert load_identify_config(write(d, cfg)).experiments[0].name == name


def test_no_file_is_written_outside_the_output_folder(root, tmp_path):
    """name: "x/../../../../elsewhere/PWNED" wrote a PNG outside --out; "sub/dir" made folders."""
    work = tmp_path / "a" / "b" / "c" / "d"
    work.mkdir(parents=True)
    for name in ["x/../../../../elsewhere/PWNED", "sub/dir", "..\\..\\up"]:
        cfg = small_config(root, work)
        cfg["experiments"][0]["name"] = name
        p = write(work, cfg)
        line = one_error_line(
            *(lambda r: (r.output, r.exit_code))(invoke("identify", p, "--quiet", "--out", work / "out"))
        )
        assert "experiments[0].name: name" in line and "is not a plain name" in line
    written = {q.relative_to(tmp_path).as_posix() for q in tmp_path.rglob("*")}
    assert not any("PWNED" in w or "elsewhere" in w or w.endswith("sub") for w in written), written
    assert not (work / "out").exists() or not any((work / "out").iterdir())


def test_odd_but_plain_names_stay_inside(root, tmp_path):
    """A name with brackets, spaces and letters of other scripts is used as it is, inside --out."""
    cfg = small_config(root, tmp_path)
    cfg["experiments"][0]["name"] = "[bold]Arm ü 1"
    cfg["plots"] = True  # the name is a figure's file name too
    res = invoke("identify", write(tmp_path, cfg), "--quiet", "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "out" / "fit_[bold]Arm ü 1.png").is_file()
    assert {q.parent for q in (tmp_path / "out").rglob("*.png")} == {tmp_path / "out"}


@pytest.fixture(scope="module")
def checkpoint(root, tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt")
    cfg = small_config(root, d)
    cfg["ga"] = {"population": 6, "generations": 1, "checkpoint_every": 1}
    p = write(d, cfg)
    api.identify(p, checkpoint_dir=d / "run" / "checkpoint")
    return p, d / "run" / "checkpoint"


@pytest.mark.parametrize(
    "npz",
    [
        "../../../../etc/hostname",
        "/etc/hostname",
        "../other/checkpoint-000001-0123456789ab.npz",
        "sub/checkpoint-000001-0123456789ab.npz",
        "checkpoint.json",
        "",
        "x.npz",
    ],
)
def test_a_checkpoint_reads_only_its_own_files(checkpoint, tmp_path, monkeypatch, npz):
    """A checkpoint whose json named "npz": "../../../../etc/hostname" was read from outside its folder."""
    _, src = checkpoint
    folder = tmp_path / "run" / "checkpoint"
    folder.mkdir(parents=True)
    meta = json.loads((src / "checkpoint.json").read_text())
    for f in src.glob("*.npz"):
        (folder / f.name).write_bytes(f.read_bytes())
    meta["npz"] = npz
    (folder / "checkpoint.json").write_text(json.dumps(meta))
    opened = []
    real = pathlib.Path.read_bytes

    def spy(self):
        opened.append(self)
        return real(self)

    monkeypatch.setattr(pathlib.Path, "read_bytes", spy)
    with pytest.raises(CheckpointError, match="a checkpoint reads only its own files"):
        load_checkpoint(folder)
    assert opened == []


def test_names_are_printed_as_they_are(root, tmp_path):
    """A name that looks like terminal markup is printed as it is, in the tables too."""
    cfg = small_config(root, tmp_path)
    cfg["experiments"][0]["name"] = "[red]x"
    res = invoke("identify", write(tmp_path, cfg), "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    assert "[red]x" in res.output
