"""Tests of pamid.io.writers: atomic output files."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings, strategies as st

from pamid.errors import OutputError
from pamid.io import writers as W


def leftovers(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir() if p.name.endswith(".tmp"))


# --------------------------------------------------------------------------- output dir


def test_prepare_creates_nested_dir(tmp_path):
    out = W.prepare_output_dir(tmp_path / "a" / "b")
    assert out.is_dir() and out == tmp_path / "a" / "b"


def test_prepare_accepts_existing_empty_dir(tmp_path):
    (tmp_path / "out").mkdir()
    assert W.prepare_output_dir(tmp_path / "out").is_dir()


def test_prepare_refuses_non_empty_dir_without_force(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.json").write_text("{}")
    with pytest.raises(OutputError) as exc:
        W.prepare_output_dir(out)
    msg = str(exc.value)
    assert str(out) in msg and "not empty" in msg
    assert "--force" in msg and "another --out" in msg and "\n" not in msg


def test_prepare_force_keeps_dir_and_overwrites(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "old.json").write_text("old")
    (out / "keep.txt").write_text("keep")
    assert W.prepare_output_dir(out, force=True) == out
    W.write_text(out / "old.json", "new")
    assert (out / "old.json").read_text() == "new"
    assert (out / "keep.txt").read_text() == "keep"


def test_prepare_refuses_a_file(tmp_path):
    f = tmp_path / "out"
    f.write_text("x")
    with pytest.raises(OutputError, match="exists and is not a directory"):
        W.prepare_output_dir(f, force=True)


def test_prepare_cannot_create(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OutputError) as exc:
        W.prepare_output_dir(blocker / "sub")
    assert "cannot create the output directory" in str(exc.value)
    assert str(blocker / "sub") in str(exc.value)


# --------------------------------------------------------------------------- atomic writes


def test_write_text_and_bytes(tmp_path):
    p = W.write_text(tmp_path / "a.txt", "héllo\n")
    assert p == tmp_path / "a.txt" and p.read_text(encoding="utf-8") == "héllo\n"
    W.write_bytes(tmp_path / "b.bin", b"\x00\x01")
    assert (tmp_path / "b.bin").read_bytes() == b"\x00\x01"
    W.write_text(tmp_path / "sub" / "c.txt", "x")  # parent directories are created
    assert leftovers(tmp_path) == [] and leftovers(tmp_path / "sub") == []


def test_file_mode_follows_umask(tmp_path):
    p = W.write_text(tmp_path / "a.txt", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


def test_failed_write_leaves_old_file_and_no_temp(tmp_path):
    p = tmp_path / "r.json"
    W.write_json(p, {"a": 1})
    with pytest.raises(TypeError, match="cannot write an object of type object"):
        W.write_json(p, {"a": object()})
    with pytest.raises(RuntimeError):
        with W.atomic_open(p, "w") as fh:
            fh.write('{"half": ')
            raise RuntimeError("crash mid-write")
    assert json.loads(p.read_text()) == {"a": 1}
    assert leftovers(tmp_path) == []


def test_oserror_becomes_output_error(tmp_path):
    (tmp_path / "dir.json").mkdir()
    with pytest.raises(OutputError) as exc:
        W.write_json(tmp_path / "dir.json", {})
    assert str(tmp_path / "dir.json") in str(exc.value)
    blocker = tmp_path / "blocker"
    blocker.write_text("x")
    with pytest.raises(OutputError) as exc:
        W.write_text(blocker / "x.txt", "x")
    msg = str(exc.value)
    assert msg.startswith(str(blocker / "x.txt")) and "cannot write the file" in msg


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores permissions")
def test_read_only_directory(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="ro"):
            W.write_text(d / "x.txt", "x")
    finally:
        d.chmod(0o700)


# --------------------------------------------------------------------------- formats


def test_write_json_converts_numpy_and_nan(tmp_path):
    obj = {
        "f": np.float32(1.5),
        "i": np.int64(3),
        "b": np.bool_(True),
        "arr": np.arange(3),
        "mat": np.eye(2),
        "nan": float("nan"),
        "inf": np.inf,
        "nested": [np.nan, (1, 2)],
        "path": Path("a/b"),
        np.int64(7): "int key",
    }
    p = W.write_json(tmp_path / "x.json", obj)
    text = p.read_text()
    assert text.startswith('{\n  "f": 1.5,') and text.endswith("\n")
    assert "NaN" not in text and "Infinity" not in text
    back = json.loads(text)
    assert back == {
        "f": 1.5,
        "i": 3,
        "b": True,
        "arr": [0, 1, 2],
        "mat": [[1.0, 0.0], [0.0, 1.0]],
        "nan": None,
        "inf": None,
        "nested": [None, [1, 2]],
        "path": "a/b",
        "7": "int key",
    }


def test_write_yaml_keeps_order_and_converts(tmp_path):
    obj = {"z": np.float64(0.25), "a": [np.int32(1), 2], "nan": np.nan, "t": (1, 2)}
    p = W.write_yaml(tmp_path / "x.yaml", obj)
    text = p.read_text()
    assert text.splitlines()[0] == "z: 0.25"
    back = yaml.safe_load(text)
    assert list(back) == ["z", "a", "nan", "t"]
    assert back["a"] == [1, 2] and back["t"] == [1, 2] and math.isnan(back["nan"])


def test_write_parquet_round_trip(tmp_path):
    df = pd.DataFrame({"time_s": np.arange(5) * 0.1, "x": np.arange(5.0), "s": list("abcde")})
    p = W.write_parquet(tmp_path / "t.parquet", df)
    pd.testing.assert_frame_equal(pd.read_parquet(p), df)
    assert leftovers(tmp_path) == []


def test_save_figure_png(tmp_path):
    from matplotlib.figure import Figure

    fig = Figure()
    fig.subplots().plot([0, 1], [1, 0])
    p = W.save_figure(fig, tmp_path / "f.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    W.save_figure(fig, tmp_path / "f.svg")
    assert b"<svg" in (tmp_path / "f.svg").read_bytes()[:500]
    assert leftovers(tmp_path) == []


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**12), 10**12)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=4),
    max_leaves=12,
)


@settings(max_examples=40, deadline=None)
@given(json_values)
def test_json_round_trip_property(tmp_path_factory, value):
    p = tmp_path_factory.mktemp("j") / "v.json"
    W.write_json(p, {"v": value})
    assert json.loads(p.read_text()) == {"v": value}
    assert leftovers(p.parent) == []
