"""Fuzzing the command line with malformed configs and logs (hypothesis).

Every generated case is invalid by construction; each must end with exit code 1, one
"error:" line that names the problem, and no traceback.
"""

from __future__ import annotations

import copy
import string

import numpy as np
import pandas as pd
import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st
from typer.testing import CliRunner

from pamid.cli import app

runner = CliRunner()
FUZZ = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.fixture(scope="module")
def base(root, tmp_path_factory):
    d = tmp_path_factory.mktemp("fuzz")
    cfg = yaml.safe_load((root / "configs" / "quickstart.yaml").read_text())
    short = pd.read_csv(root / "data" / "sample_short.csv").iloc[:200]
    log = d / "log.csv"
    short.to_csv(log, index=False)
    cfg["experiments"] = [{"name": "short", "log": str(log), "configuration": "short"}]
    cfg["ga"] = {"population": 4, "generations": 1}
    cfg["output_dir"] = str(d / "out")
    return cfg, short, d


def run(cfg_or_text, d, name="c.yaml", cmd="identify"):
    p = d / name
    p.write_text(cfg_or_text if isinstance(cfg_or_text, str) else yaml.safe_dump(cfg_or_text))
    return runner.invoke(app, [cmd, str(p), "--quiet", "--force"] if cmd == "identify" else [cmd, str(p)])


def check(res):
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert lines and lines[0].startswith("error:"), res.output
    assert len(" ".join(lines)) > 20  # says something


BAD_VALUES = st.one_of(
    st.text(alphabet=string.ascii_letters, min_size=1, max_size=6),
    st.lists(st.integers(), max_size=2),
    st.dictionaries(st.text(alphabet="xyz", min_size=1, max_size=3), st.integers(), max_size=2),
    st.none(),
)
GA_KEYS = ["population", "generations", "pm", "pc", "elite", "tournament"]


@st.composite
def bad_config(draw, cfg):
    c = copy.deepcopy(cfg)
    kind = draw(
        st.sampled_from(
            [
                "unknown_key",
                "ga_type",
                "ga_nonpositive",
                "bounds",
                "fixed",
                "missing",
                "configuration",
                "unit",
                "column_type",
                "window",
                "backend",
                "step",
            ]
        )
    )
    if kind == "unknown_key":
        path = draw(st.sampled_from([[], ["ga"], ["simulator"], ["fitness"], ["constants"], ["experiments", 0]]))
        key = draw(st.text(alphabet=string.ascii_lowercase + "_", min_size=3, max_size=12))
        target = c
        for p in path:
            target = target.setdefault(p, {}) if isinstance(p, str) else target[p]
        known = {
            "seed",
            "output_dir",
            "model",
            "constants",
            "format",
            "experiments",
            "parameters",
            "simulator",
            "ga",
            "fitness",
            "muscles",
            "population",
            "generations",
            "pc",
            "pm",
            "elite",
            "tournament",
            "name",
            "log",
            "configuration",
            "window",
            "resample",
            "step_ms",
            "backend",
            "threads",
            "initial_velocity",
            "variant",
            "units",
            "weights",
            "stall_generations",
            "stall_tol",
            "target_fitness",
            "max_time_s",
            "polish",
            "checkpoint_every",
            "source",
        } | set(target)
        if key in known:
            key = key + "_xq"
        target[key] = 1
    elif kind == "ga_type":
        c["ga"][draw(st.sampled_from(GA_KEYS))] = draw(st.text(alphabet=string.ascii_letters, min_size=1, max_size=5))
    elif kind == "ga_nonpositive":
        c["ga"][draw(st.sampled_from(["population", "generations"]))] = draw(st.integers(-1000, 0))
    elif kind == "bounds":
        name = draw(st.sampled_from(["J_S", "J_L", "B", "L0", "D", "b", "Cf", "Cr", "Gain"]))
        lo = draw(st.floats(1.0, 1e5))
        c["parameters"] = {name: {"lower": lo, "upper": lo - draw(st.floats(1e-3, 1e3))}}
    elif kind == "fixed":
        c["parameters"] = {"Gain": {"fixed": draw(st.one_of(st.floats(1.21, 1e6), st.floats(-1e6, 0.79)))}}
    elif kind == "missing":
        del c["experiments"]
    elif kind == "configuration":
        c["experiments"][0]["configuration"] = draw(
            st.one_of(
                st.text(alphabet=string.ascii_lowercase, min_size=1, max_size=8).filter(
                    lambda s: s not in ("short", "long")
                ),
                st.floats(181.0, 1e4),
                st.floats(-1e4, -0.001),
            )
        )
    elif kind == "unit":
        sig = draw(st.sampled_from(["theta1", "p_left", "p_right"]))
        c["format"]["signals"][sig]["unit"] = draw(st.sampled_from(["furlong", "degs", "kpa", "psig", "", "K"]))
    elif kind == "column_type":
        c["format"]["signals"]["theta1"]["column"] = draw(BAD_VALUES.filter(lambda v: not isinstance(v, str)))
    elif kind == "window":
        a = draw(st.floats(0.0, 100.0))
        c["experiments"][0]["window"] = [a, a - draw(st.floats(0.0, 10.0))]
    elif kind == "backend":
        c["simulator"]["backend"] = draw(st.sampled_from(["cuda", "jax", "fortran", "NUMBA", ""]))
    else:
        c["simulator"]["step_ms"] = draw(st.floats(-10.0, 0.0))
    return c


def test_fuzz_bad_configs(base):
    cfg, _, d = base

    @FUZZ
    @given(bad_config(cfg))
    def inner(c):
        check(run(c, d))

    inner()


@st.composite
def bad_log(draw, df):
    t = df.copy()
    kind = draw(
        st.sampled_from(
            [
                "nan",
                "text",
                "duplicate_time",
                "backwards",
                "drop_column",
                "gauge_mixup",
                "nonuniform",
                "empty",
                "garbage",
                "one_row",
                "inf",
                "command_range",
            ]
        )
    )
    cols = ["time_s", "valve_V", "theta1_deg", "p_left_kPa", "p_right_kPa"]
    row = draw(st.integers(1, len(t) - 2))
    if kind == "nan":
        t.loc[row, draw(st.sampled_from(cols[1:]))] = np.nan
    elif kind == "inf":
        t.loc[row, draw(st.sampled_from(cols[1:]))] = draw(st.sampled_from([np.inf, -np.inf]))
    elif kind == "text":
        t[draw(st.sampled_from(cols))] = t[draw(st.sampled_from(cols))].astype(object)
        col = draw(st.sampled_from(cols))
        t[col] = t[col].astype(object)
        t.loc[row, col] = draw(st.text(alphabet=string.ascii_letters, min_size=1, max_size=5))
    elif kind == "duplicate_time":
        t.loc[row, "time_s"] = t.loc[row - 1, "time_s"]
    elif kind == "backwards":
        t.loc[row, "time_s"] = t.loc[row - 1, "time_s"] - draw(st.floats(0.001, 1.0))
    elif kind == "drop_column":
        t = t.drop(columns=[draw(st.sampled_from(cols))])
    elif kind == "gauge_mixup":  # absolute values read as gauge... here: a column that ends up below p_atm
        col = draw(st.sampled_from(["p_left_kPa", "p_right_kPa"]))
        t[col] -= t[col].max() + draw(st.floats(10.0, 90.0))
    elif kind == "nonuniform":
        t.loc[row:, "time_s"] += draw(st.floats(0.05, 5.0))
    elif kind == "command_range":
        t.loc[row, "valve_V"] = draw(st.one_of(st.floats(10.6, 1e3), st.floats(-1e3, -0.6)))
    elif kind == "empty":
        return draw(st.sampled_from(["", "time_s,valve_V,theta1_deg,p_left_kPa,p_right_kPa\n"]))
    elif kind == "garbage":
        return draw(st.binary(min_size=1, max_size=300)).decode("latin-1")
    else:
        t = t.iloc[:1]
    return t.to_csv(index=False)


@pytest.mark.slow
def test_fuzz_bad_logs(base):
    cfg, df, d = base
    log = d / "bad.csv"
    c = copy.deepcopy(cfg)
    c["experiments"][0]["log"] = str(log)

    @settings(FUZZ, max_examples=200)
    @given(bad_log(df))
    def inner(text):
        log.write_text(text, encoding="latin-1")
        check(run(c, d, "bad.yaml"))

    inner()


@pytest.mark.slow
@given(st.text(max_size=200))
@settings(FUZZ, max_examples=150)
def test_fuzz_yaml_text(tmp_path_factory, text):
    d = tmp_path_factory.getbasetemp()
    for cmd in ("identify", "synth", "control", "tune-controller", "simulate"):
        res = run(text, d, f"t_{cmd}.yaml", cmd)
        if res.exit_code == 2:  # typer usage error: no config file was named (cannot happen here)
            pytest.fail(res.output)
        check(res)


MARKUP = st.one_of(
    st.sampled_from(
        [
            "[/]",
            "[bold]",
            "[red]x",
            "[/bold]",
            "[link=file:///etc/passwd]x[/link]",
            "[",
            "]",
            "[[/]]",
            "[bold red on white]",
            "[/red]tail",
            ":warning:",
            "[b]x[/b]",
        ]
    ),
    st.text(alphabet="[]/ab=# ", min_size=1, max_size=12).filter(lambda s: "[" in s),
)
#: hostile config cases run (printed at the end of the test, for the record)
HOSTILE_CASES = 200


def _yaml(c) -> str:
    return yaml.safe_dump(c, sort_keys=False, allow_unicode=True)


@st.composite
def hostile_config(draw, cfg):
    """(kind, YAML text, text the message must show verbatim or None): every case is invalid."""
    c = copy.deepcopy(cfg)
    kind = draw(
        st.sampled_from(
            ["markup_key", "markup_value", "markup_name", "alias_bomb", "nested", "path_name", "duplicate_key"]
        )
    )
    if kind == "markup_key":
        key = draw(MARKUP)
        where = draw(st.sampled_from([None, "ga", "simulator", "fitness"]))
        (c if where is None else c[where])[key] = draw(st.one_of(st.integers(), MARKUP))
        return kind, _yaml(c), key[:40]
    if kind == "markup_value":
        value = draw(MARKUP)
        c["ga"][draw(st.sampled_from(["population", "generations", "pm"]))] = value
        return kind, _yaml(c), value[:40]
    if kind == "markup_name":
        name = draw(MARKUP) + draw(st.sampled_from(["/", "/../x", "\x01"]))
        c["experiments"][0]["name"] = name
        return kind, _yaml(c), None
    if kind == "path_name":
        c["experiments"][0]["name"] = draw(
            st.sampled_from(
                ["..", ".", "a/b", "x/../../../../elsewhere/PWNED", "/abs", "sub\\dir", "nul\x00x", "tab\tx"]
            )
        )
        return kind, _yaml(c), None
    if kind == "alias_bomb":
        width, depth = draw(st.integers(2, 12)), draw(st.integers(2, 12))
        while width**depth <= 1_000_000:
            depth += 1
        lines = [f"a0: &a0 [{', '.join(['x'] * width)}]"]
        lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * width)}]" for i in range(1, depth)]
        return kind, "\n".join(lines) + f"\n{_yaml(c)}", None
    if kind == "nested":
        depth = draw(st.integers(2, 400))
        flow = draw(st.booleans())
        value = "[" * depth + "1" + "]" * depth if flow else "{a: " * depth + "1" + "}" * depth
        key = draw(st.sampled_from(["population", "generations"]))
        c["ga"].pop(key, None)
        text = _yaml(c).replace("ga:\n", f"ga:\n  {key}: {value}\n", 1)
        return kind, text, None
    # duplicate_key: a key twice in one mapping (top level or ga)
    key = draw(st.sampled_from(["seed", "population", "generations"]))
    if key == "seed":
        c.pop("seed", None)
        return kind, f"seed: 1\nseed: 2\n{_yaml(c)}", "duplicate key 'seed'"
    c["ga"].pop(key, None)
    text = _yaml(c).replace("ga:\n", f"ga:\n  {key}: 3\n  {key}: 4\n", 1)
    return kind, text, f"duplicate key {key!r}"


def test_fuzz_hostile_configs(base):
    """Rich-markup strings (keys, values, names), alias bombs, nested structures, path-like
    names and duplicate keys: each one error line (exit 1, no traceback), and what the user
    typed shown as typed (never read as markup)."""
    cfg, _, d = base
    counts: dict[str, int] = {}

    @settings(FUZZ, max_examples=HOSTILE_CASES)
    @given(hostile_config(cfg))
    def inner(case):
        kind, text, verbatim = case
        counts[kind] = counts.get(kind, 0) + 1
        res = run(text, d, "hostile.yaml")
        check(res)
        lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
        assert len(lines) == 1 and len(lines[0]) < 3000, res.output[:500]
        if verbatim is not None:  # as typed (a message folds runs of white space into one)
            shown = " ".join(verbatim.split())
            assert shown in res.output or repr(shown)[1:-1] in res.output, (verbatim, res.output)

    inner()
    print(f"hostile configs: {sum(counts.values())} cases, {dict(sorted(counts.items()))}")
