"""Configs and logs that were misread silently are errors: a section that is not a mapping
(also through CLI overrides), duplicated keys, true/false for a whole number, a duplicated
CSV column; ``~`` in config paths is the home folder; a FIFO is refused, not waited on."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, strategies as st

from pamid.config import load_identify_config, load_synth_config, read_yaml
from pamid.config.control import load_control_config
from pamid.errors import ConfigError, LogError
from pamid.io.logs import load_log

from .hostile import HOSTILE, invoke, one_error_line, small_config, write

SECTIONS = ["ga", "simulator", "fitness", "muscles"]
NOT_A_MAPPING = ["5", "", "[1, 2]", "true", "abc", "null", "1.5", "[]"]


@pytest.mark.parametrize("value", NOT_A_MAPPING)
@pytest.mark.parametrize("override", [False, True])
def test_ga_that_is_not_a_mapping_is_an_error(root, tmp_path, value, override):
    """ga: 5, an empty ga: or ga: [1, 2] ran with the paper's 500 x 1000 defaults (overrides made it {})."""
    cfg = small_config(root, tmp_path)
    del cfg["ga"]
    text = yaml.safe_dump(cfg, sort_keys=False) + f"ga: {value}\n"
    p = write(tmp_path, text)
    args = ["identify", p, "--quiet", "--out", tmp_path / "o"]
    args += ["--population", "6", "--seed", "2"] if override else []
    line = one_error_line(*(lambda r: (r.output, r.exit_code))(invoke(*args)))
    empty = value in ("", "null")
    assert f"c.yaml: ga: {'is empty' if empty else 'must be a mapping of keys'}" in line, line
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


@given(
    section=st.sampled_from(SECTIONS),
    value=st.sampled_from(NOT_A_MAPPING),
    overrides=st.sampled_from(
        [None, {"seed": 3}, {"ga": {"population": 6, "generations": None}}, {"ga": {"population": None}}]
    ),
)
@HOSTILE
def test_a_section_that_is_not_a_mapping_is_an_error(root, tmp_path_factory, section, value, overrides):
    d = tmp_path_factory.mktemp("section")
    cfg = small_config(root, d)
    cfg.pop(section, None)
    p = write(d, yaml.safe_dump(cfg, sort_keys=False) + f"{section}: {value}\n")
    with pytest.raises(ConfigError, match=f"c.yaml: {section}: (is empty|must be a mapping of keys)"):
        load_identify_config(p, overrides)


def test_control_ga_that_is_not_a_mapping_is_an_error(root, tmp_path):
    cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    cfg["ga"] = 5
    with pytest.raises(ConfigError, match="c.yaml: ga: must be a mapping of keys"):
        load_control_config(write(tmp_path, cfg), {"ga": {"population": 10}})


@st.composite
def duplicated_key(draw, text):
    """The config's text with one key line repeated just before itself (same indentation; a
    section's line repeated with an empty mapping)."""
    lines = text.splitlines()
    keyed = [
        i
        for i, ln in enumerate(lines)
        if ":" in ln and not ln.lstrip().startswith(("-", "#")) and ln.split(":")[0].strip()
    ]
    i = draw(st.sampled_from(keyed))
    line = lines[i]
    if line.rstrip().endswith(":"):  # a section: repeat it with a value of its own
        line = line.rstrip() + " {}"
    key = line.split(":")[0].strip()
    return "\n".join(lines[:i] + [line] + lines[i:]) + "\n", key, i + 1


def test_duplicated_keys_are_errors(root, tmp_path_factory):
    """population: 20 then population: 3 kept the last; two seed: lines too."""
    d = tmp_path_factory.mktemp("dup")
    cfg = small_config(root, d)
    cfg["seed"] = 1
    cfg["ga"] = {"population": 20, "generations": 2}
    text = yaml.safe_dump(cfg, sort_keys=False, default_flow_style=False)

    @HOSTILE
    @given(duplicated_key(text))
    def inner(case):
        dup, key, first = case
        with pytest.raises(ConfigError) as exc:
            load_identify_config(write(d, dup))
        msg = str(exc.value)
        assert msg.startswith(f"{d / 'c.yaml'}:{first + 1}:"), msg
        assert f"duplicate key {key!r} (first at line {first})" in msg, msg

    inner()
    text = text.replace("population: 20", "population: 20\n  population: 3")
    line = one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("identify", write(d, text), "--quiet")))
    assert "duplicate key 'population'" in line


def test_merge_keys_are_not_duplicates(tmp_path):
    """A YAML merge (<<: *anchor) may be overridden by the mapping's own keys."""
    p = write(tmp_path, "a: &a {x: 1, y: 2}\nb: {<<: *a, x: 3}\nc:\n  <<: *a\n  <<: *a\n")
    assert read_yaml(p) == {"a": {"x": 1, "y": 2}, "b": {"x": 3, "y": 2}, "c": {"x": 1, "y": 2}}
    with pytest.raises(ConfigError, match=r"c.yaml:1:\d+: duplicate key 'x' \(first at line 1\)"):
        read_yaml(write(tmp_path, "a: {x: 1, x: 2}\n"))
    with pytest.raises(ConfigError, match=r"duplicate key 1 \(first at line 1\)"):
        read_yaml(write(tmp_path, "a: {1: a, 0x1: b}\n"))


INT_KEYS = [
    ("seed",),
    ("ga", "population"),
    ("ga", "generations"),
    ("ga", "elite"),
    ("ga", "tournament"),
    ("ga", "checkpoint_every"),
    ("ga", "stall_generations"),
    ("simulator", "threads"),
]


@given(where=st.sampled_from(INT_KEYS), text=st.sampled_from(["true", "false", "yes", "no", "on", "off", "True"]))
@HOSTILE
def test_true_or_false_for_a_whole_number_is_an_error(root, tmp_path_factory, where, text):
    """seed: true became seed 1."""
    d = tmp_path_factory.mktemp("bool")
    cfg = small_config(root, d)
    target = cfg
    for k in where[:-1]:
        target = target.setdefault(k, {})
    target[where[-1]] = "@@"
    p = write(d, yaml.safe_dump(cfg, sort_keys=False).replace("'@@'", text))
    with pytest.raises(
        ConfigError,
        match=rf"c.yaml: {'.'.join(where)}: must be a whole number, got "
        rf"{'true' if text.lower() in ('true', 'yes', 'on') else 'false'}",
    ):
        load_identify_config(p)


def test_bools_elsewhere_and_synth_control_seeds(root, tmp_path):
    text = (root / "configs" / "synth-sample.yaml").read_text().replace("seed: 2021", "seed: true")
    with pytest.raises(ConfigError, match="seed: must be a whole number, got true"):
        load_synth_config(write(tmp_path, text, "s.yaml"))
    cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    cfg["seed"] = True
    with pytest.raises(ConfigError, match="seed: must be a whole number, got true"):
        load_control_config(write(tmp_path, cfg))
    ok = small_config(root, tmp_path)
    ok["seed"] = 7
    assert load_identify_config(write(tmp_path, ok)).seed == 7


def test_tilde_is_the_home_folder(root, tmp_path, monkeypatch):
    """output_dir: ~/x made a folder named ~."""
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    cfg = small_config(root, tmp_path)
    (home / "log.csv").write_bytes((tmp_path / "log.csv").read_bytes())
    cfg["output_dir"] = "~/x"
    cfg["experiments"][0]["log"] = "~/log.csv"
    c = load_identify_config(write(tmp_path, cfg))
    assert c.output_dir == home / "x" and c.experiments[0].log == home / "log.csv"
    s = yaml.safe_load((root / "configs" / "synth-sample.yaml").read_text())
    s["output_dir"] = "~/synth"
    s["logs"][0]["path"] = "~/a.csv"
    sc = load_synth_config(write(tmp_path, s, "s.yaml"))
    assert sc.output_dir == home / "synth" and sc.logs[0].path == home / "a.csv" and not sc.logs[1].path.is_absolute()
    t = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    t["output_dir"] = "~"
    assert load_control_config(write(tmp_path, t, "t.yaml")).output_dir == home
    cfg["output_dir"] = "~no_such_user_pamid/x"
    with pytest.raises(ConfigError, match="cannot expand '~no_such_user_pamid/x'"):
        load_identify_config(write(tmp_path, cfg))


COLUMNS = ["time_s", "valve_V", "theta1_deg", "p_left_kPa", "p_right_kPa"]


@given(column=st.sampled_from(COLUMNS), at=st.integers(0, 5), mapped=st.booleans())
@HOSTILE
def test_a_column_named_twice_is_an_error(root, tmp_path_factory, column, at, mapped):
    """A header with theta1_deg twice used the first column (pandas renamed the second)."""
    d = tmp_path_factory.mktemp("cols")
    fmt = load_identify_config(write(d, small_config(root, d))).log_format
    df = pd.read_csv(root / "data" / "sample_short.csv").iloc[:100]
    name = column if mapped else "notes"
    cols = list(df.columns)
    if not mapped:
        df = df.assign(notes=1.0)
        cols.append("notes")
    twice = df.copy()
    twice.insert(at, name, df[name] * 2 + 1, allow_duplicates=True)
    p = d / "twice.csv"
    twice.to_csv(p, index=False)
    assert p.read_text().splitlines()[0].split(",").count(name) == 2
    if mapped:
        with pytest.raises(
            LogError, match=rf"twice.csv: column '{column}' \(.*\) appears more than once in the header"
        ):
            load_log(p, fmt)
    else:  # a repeated column that is not mapped is left alone
        assert np.array_equal(
            load_log(p, fmt)["theta1"], load_log(root / "data" / "sample_short.csv", fmt, window=(0, 0.99))["theta1"]
        )


def _pamid(*args, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")}
    return subprocess.run(
        [sys.executable, "-m", "pamid.cli", *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env
    )


@pytest.mark.slow
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_not_waited_on(root, tmp_path):
    """A FIFO given as a log or config hung."""
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    cfg = small_config(root, tmp_path)
    cfg["experiments"][0]["log"] = str(fifo)
    res = _pamid("identify", write(tmp_path, cfg), "--quiet")
    assert "pipe.csv: is a named pipe (FIFO), not a regular file" in one_error_line(res.stderr, res.returncode)
    conf = tmp_path / "pipe.yaml"
    os.mkfifo(conf)
    for cmd in ("identify", "synth", "control", "simulate"):
        res = _pamid(cmd, conf)
        assert "pipe.yaml: is a named pipe (FIFO), not a regular file" in one_error_line(res.stderr, res.returncode)
    res = _pamid("simulate", write(tmp_path, small_config(root, tmp_path)), "--log", fifo, "--out", tmp_path / "s")
    assert "is a named pipe (FIFO)" in one_error_line(res.stderr, res.returncode)
    res = _pamid("simulate", write(tmp_path, small_config(root, tmp_path)), "--params", conf, "--out", tmp_path / "p")
    assert "is a named pipe (FIFO)" in one_error_line(res.stderr, res.returncode)
    assert "character device, not a regular file" in one_error_line(
        *(lambda r: (r.output, r.exit_code))(invoke("identify", "/dev/null"))
    )
    ctl = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    ctl["scenarios"] = [{"name": "csv", "reference": {"kind": "csv", "file": str(fifo)}}]
    res = _pamid("control", write(tmp_path, ctl, "ctl.yaml"), "--out", tmp_path / "ctl")
    line = one_error_line(res.stderr, res.returncode)
    assert "scenarios[0].reference (csv):" in line and "pipe.csv is a named pipe (FIFO), not a regular file" in line


def test_a_reference_file_that_is_not_csv_is_one_line(root, tmp_path):
    bad = tmp_path / "ref.csv"
    bad.write_bytes(b'a,b\n1,2,3,4\n"unclosed\n')
    ctl = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    ctl["scenarios"] = [{"name": "csv", "reference": {"kind": "csv", "file": str(bad)}}]
    line = one_error_line(
        *(lambda r: (r.output, r.exit_code))(
            invoke("control", write(tmp_path, ctl, "ctl.yaml"), "--out", tmp_path / "ctl")
        )
    )
    assert "ref.csv cannot be read as CSV" in line
