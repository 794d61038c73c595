"""Tiny inputs that would take gigabytes: each is refused in one line before anything large
is built (YAML alias bombs, deep nesting, huge values quoted in messages)."""

from __future__ import annotations

import string
import time
import tracemalloc

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from pamid.errors import ConfigError, LogError
from pamid.io.config import load_identify_config

from .hostile import HOSTILE, invoke, one_error_line, small_config, write

#: what loading a refused input may allocate at its peak (bytes, tracemalloc)
PEAK = 50e6
#: the promised bound (docs/reliability.md): values of a config with its aliases expanded
MAX_CONFIG_VALUES = 1_000_000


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
            kids = node.value if isinstance(node, yaml.SequenceNode) else (
                [x for pair in node.value for x in pair] if isinstance(node, yaml.MappingNode) else [])
            memo[id(node)] = 1 + sum(size(k) for k in kids)
        return memo[id(node)]

    return size(yaml.compose(text))


def alias_bomb(width: int, levels: int) -> tuple[str, int]:
    """A config whose ga.population is ``levels`` nested lists of ``width`` aliases each, and
    the number of values the document expands to."""
    names = [f"l{i}" for i in range(levels)]
    lines = ["experiments:", "  - {name: short, log: log.csv}", "anchors:",
             f"  - &{names[0]} [{', '.join(['1'] * width)}]"]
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
    from pamid.io import config

    monkeypatch.setattr(config, "MAX_CONFIG_VALUES", 1000)
    p = write(tmp_path, "x: [" + "1, " * 1000 + "1]\n")
    with pytest.raises(ConfigError, match=r"c.yaml:1:4: the YAML holds more than 1,000 values \(is this the config"):
        load_identify_config(p)


def test_a_config_file_over_10_mb_is_refused(tmp_path):
    p = write(tmp_path, "a: " + "x" * 10_000_000 + "\n")
    exc, peak, _ = peak_of(lambda: load_identify_config(p))
    assert isinstance(exc, ConfigError) and "the file is 10,000,004 bytes; a config is at most 10,000,000 bytes" in str(exc)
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
WHERE = [("seed",), ("model",), ("ga", "population"), ("ga", "pm"), ("simulator", "backend"), ("muscles", "left"),
         ("experiments", 0, "configuration"), ("experiments", 0, "window"), ("experiments", 0, "name"),
         ("experiments", 0, "log"), ("fitness", "units"), ("constants",), ("ga",), ("parameters", "Gain", "lower"),
         ("format", "signals", "theta1", "column"), ("format", "signals", "theta1", "unit")]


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
