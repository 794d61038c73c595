"""Tiny inputs that would take gigabytes: each is refused in one line before anything large
is built (YAML alias bombs, deep nesting, huge values quoted in messages, a time gap in a
resampled log, a population or a synthetic log too large)."""

from __future__ import annotations

import re
import string
import time
import tracemalloc

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import given, settings, strategies as st

from pamid.config import load_identify_config, load_synth_config
from pamid.config.control import load_control_config
from pamid.errors import ConfigError, LogError
from pamid.io.logs import load_log

from .hostile import HOSTILE, invoke, one_error_line, small_config, write

#: what loading a refused input may allocate at its peak (bytes, tracemalloc)
PEAK = 50e6
#: the promised bounds (docs/reliability.md): values of a config with its aliases expanded,
#: the GA population, the resampled length as a multiple of the rows
MAX_CONFIG_VALUES = 1_000_000
MAX_POPULATION = 10_000_000
MAX_RESAMPLE_FACTOR = 100


def peak_of(fn):
    """``(exception or None, peak bytes traced, seconds)`` of ``fn()``."""
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        fn()
        exc = None
    except Exception as e:  # noqa: BLE001 - returned to the test
        exc = e
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return exc, peak, time.perf_counter() - t0


def expanded_size(text: str) -> int:
    """The number of values of a YAML document with its aliases expanded (by composing it)."""
    memo: dict[int, int] = {}

    def size(node) -> int:
        if id(node) not in memo:
            kids = (
                node.value
                if isinstance(node, yaml.SequenceNode)
                else ([x for pair in node.value for x in pair] if isinstance(node, yaml.MappingNode) else [])
            )
            memo[id(node)] = 1 + sum(size(k) for k in kids)
        return memo[id(node)]

    return size(yaml.compose(text))


def alias_bomb(width: int, levels: int) -> tuple[str, int]:
    """A config whose ga.population is ``levels`` nested lists of ``width`` aliases each, and
    the number of values the document expands to."""
    names = [f"l{i}" for i in range(levels)]
    lines = [
        "experiments:",
        "  - {name: short, log: log.csv}",
        "anchors:",
        f"  - &{names[0]} [{', '.join(['1'] * width)}]",
    ]
    lines += [f"  - &{names[i]} [{', '.join([f'*{names[i - 1]}'] * width)}]" for i in range(1, levels)]
    lines += ["ga:", f"  population: *{names[-1]}"]
    text = "\n".join(lines) + "\n"
    return text, expanded_size(text)


@pytest.mark.parametrize("levels", [6, 9])
def test_billion_laughs_is_refused_before_expanding(tmp_path, levels):
    """A 9-level alias list (9**9 values) took 3.2 GB and 50 s; a 6-level one gave a 3.85 MB message."""
    text, size = alias_bomb(9, levels)
    p = write(tmp_path, text)
    exc, peak, seconds = peak_of(lambda: load_identify_config(p))
    assert isinstance(exc, ConfigError), exc
    assert peak < PEAK and seconds < 5
    line = one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("identify", p, "--quiet")))
    if size > MAX_CONFIG_VALUES:
        assert "expands to more than 1,000,000 values through its aliases" in line
    else:  # small enough to validate: the message quotes at most 80 characters of the value
        assert "ga.population: Input should be a valid integer" in line


@given(width=st.integers(2, 12), levels=st.integers(1, 12))
@HOSTILE
def test_alias_bombs_cost_nothing(tmp_path_factory, width, levels):
    d = tmp_path_factory.mktemp("bomb")
    text, size = alias_bomb(width, levels)
    exc, peak, seconds = peak_of(lambda: load_identify_config(write(d, text)))
    assert isinstance(exc, ConfigError), exc
    assert peak < PEAK and seconds < 5, (peak, seconds)
    msg = str(exc)
    assert len(msg) < 400 and "\n" not in msg
    if size > MAX_CONFIG_VALUES:
        assert f"expands to more than {MAX_CONFIG_VALUES:,} values through its aliases" in msg
    else:
        assert "expands" not in msg


def test_recursive_alias_is_refused(tmp_path):
    p = write(tmp_path, "experiments: &e [*e]\n")
    with pytest.raises(ConfigError, match=r"c.yaml:1:\d+: an alias refers to a list or mapping that contains it"):
        load_identify_config(p)


def test_many_values_without_aliases_are_refused(tmp_path, monkeypatch):
    """The bound holds for plain values too (with a lowered bound: a million values take a
    minute to parse); the message then does not speak of aliases."""
    from pamid.io import yamlfile

    monkeypatch.setattr(yamlfile, "MAX_CONFIG_VALUES", 1000)
    p = write(tmp_path, "x: [" + "1, " * 1000 + "1]\n")
    with pytest.raises(ConfigError, match=r"c.yaml:1:4: the YAML holds more than 1,000 values \(is this the config"):
        load_identify_config(p)


def test_a_config_file_over_10_mb_is_refused(tmp_path):
    p = write(tmp_path, "a: " + "x" * 10_000_000 + "\n")
    exc, peak, _ = peak_of(lambda: load_identify_config(p))
    assert isinstance(exc, ConfigError)
    assert "the file is 10,000,004 bytes; a config is at most 10,000,000 bytes" in str(exc)
    assert peak < 1e6  # not read


@pytest.mark.parametrize("depth", [101, 1000, 100_000])
@pytest.mark.parametrize("kind", ["list", "map", "block"])
def test_deep_nesting_is_one_line(tmp_path, depth, kind):
    """YAML nested 100,000 deep was a RecursionError ("internal error")."""
    if kind == "list":
        text = "x: " + "[" * depth + "]" * depth + "\n"
    elif kind == "map":
        text = "x: " + "{a: " * depth + "1" + "}" * depth + "\n"
    else:
        depth = min(depth, 2000)
        text = "".join(" " * i + "a:\n" for i in range(depth)) + " " * depth + "a: 1\n"
    p = write(tmp_path, text)
    exc, peak, _ = peak_of(lambda: load_identify_config(p))
    assert isinstance(exc, ConfigError) and "nests more than 100 levels deep" in str(exc), exc
    one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("identify", p, "--quiet")))


HUGE = st.one_of(
    st.text(alphabet=string.ascii_letters + "[]{}: ", min_size=200, max_size=5_000),
    st.lists(st.integers(), min_size=50, max_size=500),
    st.integers(100, 500).map(lambda n: [[i, str(i)] for i in range(n)]),
    st.integers(10, 50).map(lambda n: {f"k{i}": list(range(20)) for i in range(n)}),
    st.integers(10**200, 10**400),
)
WHERE = [
    ("seed",),
    ("model",),
    ("ga", "population"),
    ("ga", "pm"),
    ("simulator", "backend"),
    ("muscles", "left"),
    ("experiments", 0, "configuration"),
    ("experiments", 0, "window"),
    ("experiments", 0, "name"),
    ("experiments", 0, "log"),
    ("fitness", "units"),
    ("constants",),
    ("ga",),
    ("parameters", "Gain", "lower"),
    ("format", "signals", "theta1", "column"),
    ("format", "signals", "theta1", "unit"),
]


@pytest.mark.slow
@given(where=st.sampled_from(WHERE), value=HUGE, key=st.booleans())
@settings(HOSTILE, max_examples=200)
def test_messages_quote_at_most_80_characters_of_a_value(root, tmp_path_factory, where, value, key):
    """Every message quotes a user's value (or an unknown key) by its first 80 characters."""
    d = tmp_path_factory.mktemp("huge")
    cfg = small_config(root, d)
    target = cfg
    for k in where[:-1]:
        target = target.setdefault(k, {}) if isinstance(k, str) else target[k]
    if key and isinstance(value, str):
        target[value] = 1  # an unknown key as long as the value
    else:
        target[where[-1]] = value
    p = write(d, cfg)
    try:
        load_identify_config(p)
        return  # a long name or path may be valid
    except Exception as e:  # noqa: BLE001 - checked below
        exc = e
    msg = str(exc)
    assert isinstance(exc, ConfigError | LogError), exc
    assert "\n" not in msg and len(msg) < 1500, msg[:300]
    assert repr(value)[:200] not in msg


def gap_log(root, d, row: int, jump: float, rows: int = 1000):
    df = pd.read_csv(root / "data" / "sample_short.csv").iloc[:rows].copy()
    df.loc[row:, "time_s"] += jump
    p = d / "gap.csv"
    df.to_csv(p, index=False)
    return p


def test_time_jump_with_resample_is_refused_before_allocating(root, tmp_path):
    """A 1e6 s jump at row 100 with resample: true allocated 4.1 GB and died."""
    cfg = small_config(root, tmp_path)
    cfg["experiments"][0]["log"] = str(gap_log(root, tmp_path, 100, 1e6, rows=2000))
    cfg["experiments"][0]["resample"] = True
    p = write(tmp_path, cfg)
    fmt = load_identify_config(p).log_format
    exc, peak, seconds = peak_of(lambda: load_log(tmp_path / "gap.csv", fmt, resample=True))
    assert isinstance(exc, LogError) and peak < PEAK and seconds < 5
    assert (
        "column 'time_s', row 102: resampling at the median interval 0.01 s would make 100,001,999 samples "
        "from 2,000 rows"
    ) in str(exc)
    assert "at most 100 times its rows and at most 50,000,000 samples" in str(exc)
    line = one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("identify", p, "--quiet", "--force")))
    assert "100,001,999 samples" in line


@given(row=st.integers(1, 198), jump=st.floats(10.0, 1e12), jitter=st.booleans())
@HOSTILE
def test_resampled_length_is_bounded(root, tmp_path_factory, row, jump, jitter):
    d = tmp_path_factory.mktemp("gap")
    fmt = load_identify_config(write(d, small_config(root, d))).log_format
    p = gap_log(root, d, row, jump, rows=200)
    if jitter:  # a little jitter on top: still non-uniform
        df = pd.read_csv(p)
        df["time_s"] += np.random.default_rng(row).uniform(0, 2e-4, len(df))
        df.to_csv(p, index=False)
    exc, peak, _ = peak_of(lambda: load_log(p, fmt, resample=True))
    n = (jump + 1.99) / 0.01 + 1  # about the grid at the median interval
    limit = MAX_RESAMPLE_FACTOR * 200
    if n > 1.01 * limit:
        assert isinstance(exc, LogError) and "would make" in str(exc), exc
        assert peak < PEAK
    elif n < 0.99 * limit:
        assert exc is None, exc


def test_a_jittered_log_still_resamples(root, tmp_path):
    """The bound leaves ordinary resampling alone: same grid, same values as before."""
    cfg = small_config(root, tmp_path)
    fmt = load_identify_config(write(tmp_path, cfg)).log_format
    df = pd.read_csv(root / "data" / "sample_short.csv").iloc[:500].copy()
    df["time_s"] += np.random.default_rng(0).uniform(0, 5e-4, len(df))
    df.to_csv(tmp_path / "j.csv", index=False)
    log = load_log(tmp_path / "j.csv", fmt, resample=True)
    t = df["time_s"].to_numpy()
    dt = float(np.median(np.diff(t)))
    assert log.dt == dt and log.n_samples == int(np.floor((t[-1] - t[0]) / dt + 1e-6)) + 1
    assert np.array_equal(log.time, t[0] + dt * np.arange(log.n_samples))


@pytest.mark.parametrize("value", ["1e20", "1e12", "100000000000000000000", str(MAX_POPULATION + 1)])
def test_population_beyond_the_limit_is_one_line(root, tmp_path, value):
    """--population 1e20 and 1e12 were an "internal error"."""
    p = write(tmp_path, small_config(root, tmp_path))
    for cmd in ("identify", "tune-controller"):
        cfg = p if cmd == "identify" else root / "configs" / "tune-quick.yaml"
        line = one_error_line(
            *(lambda r: (r.output, r.exit_code))(
                invoke(cmd, cfg, "--quiet", "--population", value, "--out", tmp_path / cmd)
            )
        )
        assert "ga.population: population" in line and "is above the limit of 10,000,000" in line
    text = p.read_text().replace("population: 4", "population: 1.0e+12")
    with pytest.raises(ConfigError, match="above the limit of 10,000,000"):
        load_identify_config(write(tmp_path, text, "f.yaml"))


@pytest.mark.parametrize("value", ["abc", "2.5", "nan", "inf", "1e400", ""])
def test_an_option_that_is_not_a_whole_number_is_one_line(root, tmp_path, value):
    p = write(tmp_path, small_config(root, tmp_path))
    for option in ("--population", "--generations", "--seed"):
        line = one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("identify", p, "--quiet", option, value)))
        assert line.startswith(f"error: {option}: ") and "is not a whole number" in line


@pytest.mark.parametrize("duration, sample", [(1e12, 10), (20, 1e-9), (6e5, 10)])
def test_synthetic_log_beyond_the_limit_is_one_line(root, tmp_path, duration, sample):
    """synth duration_s: 1e12 was an "internal error"."""
    text = (root / "configs" / "synth-sample.yaml").read_text()
    text = text.replace("duration_s: 20", f"duration_s: {duration!r}").replace(
        "sample_time_ms: 10", f"sample_time_ms: {sample!r}"
    )
    p = write(tmp_path, text.replace("output_dir: ../data", f"output_dir: {tmp_path}"), "s.yaml")
    with pytest.raises(ConfigError, match="a simulated log holds at most 50,000,000"):
        load_synth_config(p)
    one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("synth", p)))


@pytest.mark.parametrize("where", ["simulation", "scenario"])
def test_closed_loop_beyond_the_limit_is_one_line(root, tmp_path, where):
    cfg = yaml.safe_load((root / "configs" / "tune-quick.yaml").read_text())
    if where == "simulation":
        cfg.setdefault("simulation", {})["duration_s"] = 1e12
    else:
        cfg["scenarios"][0]["duration_s"] = 1e12
    p = write(tmp_path, cfg, "t.yaml")
    key = "simulation.duration_s" if where == "simulation" else "scenarios[0].duration_s"
    with pytest.raises(ConfigError, match=re.escape(f"t.yaml: {key}: 1e+12 s at sample_time_ms")):
        load_control_config(p)
    one_error_line(*(lambda r: (r.output, r.exit_code))(invoke("control", p, "--out", tmp_path / "o")))


def test_an_alias_bomb_is_one_line_before_the_process_reaches_200_mb(tmp_path):
    """The whole `pamid identify` process, not only the loader: the bounded reader runs
    before the simulator and pandas are imported, so the refusal costs tens of MB."""
    import subprocess
    import sys

    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 9)]
    lines += ["ga: {population: *a8}", "experiments: [{log: x.csv}]"]
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("\n".join(lines) + "\n")
    probe = (
        "import resource, subprocess, sys; "
        "r = subprocess.run([sys.executable, '-m', 'pamid', 'identify', sys.argv[1]], capture_output=True, "
        "text=True); print(r.returncode); print(r.stderr.strip()); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"
    )
    out = subprocess.run([sys.executable, "-c", probe, str(bomb)], capture_output=True, text=True, timeout=120)
    code, err, peak_kb = out.stdout.strip().splitlines()
    assert code == "1" and "aliases" in err and "\n" not in err
    assert int(peak_kb) < 200 * 1024, f"peak {int(peak_kb) / 1024:.0f} MB"
