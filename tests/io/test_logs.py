"""Tests of pamid.io.logs: reading, checking and converting logs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st
from pydantic import ValidationError

from pamid.errors import LogError
from pamid.io.logs import LogData, LogFormat, SignalColumn, TimeColumn, load_log, read_table

P_ATM = 101_300.0

FMT = LogFormat(
    time=TimeColumn(column="t", unit="s"),
    signals={
        "command": SignalColumn(column="valve_V", unit="V", neutral=5.0, span=5.0, hold="zoh"),
        "theta1": SignalColumn(column="angle_deg", unit="deg"),
        "p_left": SignalColumn(column="pl_kPa", unit="kPa", reference="gauge"),
        "p_right": SignalColumn(column="pr_bar", unit="bar", reference="absolute"),
    },
)


def frame(n: int = 11, dt: float = 0.1, t0: float = 2.0) -> pd.DataFrame:
    t = t0 + dt * np.arange(n)
    return pd.DataFrame(
        {
            "t": t,
            "valve_V": np.linspace(0.0, 10.0, n),
            "angle_deg": np.linspace(-90.0, 90.0, n),
            "pl_kPa": np.linspace(0.0, 400.0, n),
            "pr_bar": np.linspace(1.5, 5.0, n),
            "unused": ["x"] * n,  # extra columns are never read or checked
        }
    )


def write_csv(tmp_path: Path, df: pd.DataFrame, name: str = "log.csv") -> Path:
    p = tmp_path / name
    df.to_csv(p, index=False)
    return p


def write_text(tmp_path: Path, text: str, name: str = "log.csv") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def err(path, fmt=FMT, **kw) -> str:
    with pytest.raises(LogError) as exc:
        load_log(path, fmt, **kw)
    msg = str(exc.value)
    assert "\n" not in msg, msg
    return msg


SIMPLE = {"signals": {"theta1": {"column": "a", "unit": "deg"}}}


# --------------------------------------------------------------------------- conversion


def test_si_values_hand_computed(tmp_path):
    log = load_log(write_csv(tmp_path, frame()), FMT, p_atm=P_ATM)
    assert isinstance(log, LogData)
    assert log.name == "log" and log.path.name == "log.csv"
    np.testing.assert_allclose(log.time, 2.0 + 0.1 * np.arange(11))  # not shifted
    assert log.dt == pytest.approx(0.1)
    np.testing.assert_allclose(log.signals["command"], np.linspace(-1.0, 1.0, 11), atol=1e-12)
    np.testing.assert_allclose(log.signals["theta1"], np.linspace(-math.pi / 2, math.pi / 2, 11))
    np.testing.assert_allclose(log.signals["p_left"], np.linspace(0.0, 400.0, 11) * 1e3 + P_ATM)
    np.testing.assert_allclose(log.signals["p_right"], np.linspace(1.5, 5.0, 11) * 1e5)
    assert log.units == {"command": "V", "theta1": "deg", "p_left": "kPa", "p_right": "bar"}
    assert log["theta1"] is log.signals["theta1"]
    assert log.n_samples == 11 and log.duration == pytest.approx(1.0)


def test_mpa_psi_ms_and_dimensionless(tmp_path):
    df = pd.DataFrame(
        {"time_ms": [0.0, 5.0, 10.0], "p": [0.2, 0.3, 0.4], "q": [10.0, 20.0, 30.0], "u": [-1.0, 0.0, 1.0]}
    )
    fmt = LogFormat.model_validate(
        {
            "time": {"column": "time_ms", "unit": "ms"},
            "signals": {
                "p": {"column": "p", "unit": "MPa", "reference": "absolute"},
                "q": {"column": "q", "unit": "psi", "reference": "gauge"},
                "command": {"column": "u", "unit": 1},
            },  # YAML's `unit: 1`
        }
    )
    log = load_log(write_csv(tmp_path, df), fmt, p_atm=100_000.0, name="run7")
    assert log.name == "run7"
    np.testing.assert_allclose(log.time, [0.0, 0.005, 0.010])
    assert log.dt == pytest.approx(0.005)
    np.testing.assert_allclose(log.signals["p"], [200_000.0, 300_000.0, 400_000.0])
    np.testing.assert_allclose(log.signals["q"], np.array([10.0, 20.0, 30.0]) * 6894.757293168361 + 1e5)
    np.testing.assert_allclose(log.signals["command"], [-1.0, 0.0, 1.0])
    assert log.units["command"] == "1"


def test_format_from_plain_mapping_and_defaults(tmp_path):
    p = write_text(tmp_path, "time_s,a\n0,0\n1,180\n")
    log = load_log(p, SIMPLE)
    np.testing.assert_allclose(log.signals["theta1"], [0.0, math.pi])
    assert log.dt == 1.0


def test_parquet_round_trip_equals_csv(tmp_path):
    df = frame()
    csv = load_log(write_csv(tmp_path, df), FMT)
    pq_path = tmp_path / "log.parquet"
    df.to_parquet(pq_path, index=False)
    pq = load_log(pq_path, FMT)
    pq2_path = tmp_path / "log.pq"
    df.set_index("t").to_parquet(pq2_path)  # time stored as the index is found too
    pq2 = load_log(pq2_path, FMT)
    for other in (pq, pq2):
        np.testing.assert_array_equal(other.time, csv.time)
        assert other.dt == csv.dt
        for k in csv.signals:
            np.testing.assert_allclose(other.signals[k], csv.signals[k], rtol=1e-15)


def test_separators_bom_blank_lines_and_spaces(tmp_path):
    expected = [0.0, math.pi]
    for i, text in enumerate(
        [
            "time_s;a\n0;0\n1;180\n",
            "time_s\ta\n0\t0\n1\t180\n",
            "time_s   a\n0   0\n1  180\n",
            "\ufefftime_s, a\n0, 0\n1, 180\n\n\n",
        ]
    ):
        p = write_text(tmp_path, text, name=f"f{i}.txt")
        np.testing.assert_allclose(load_log(p, SIMPLE).signals["theta1"], expected)


def test_read_table_returns_all_columns(tmp_path):
    df = read_table(write_csv(tmp_path, frame()))
    assert list(df.columns) == ["t", "valve_V", "angle_deg", "pl_kPa", "pr_bar", "unused"]
    assert len(df) == 11


# --------------------------------------------------------------------------- window


def test_window_selects_samples_and_keeps_absolute_time(tmp_path):
    p = write_csv(tmp_path, frame())  # t = 2.0 ... 3.0
    log = load_log(p, FMT, window=(2.3, 2.6))
    np.testing.assert_allclose(log.time, [2.3, 2.4, 2.5, 2.6])
    np.testing.assert_allclose(log.signals["theta1"], np.deg2rad([-36.0, -18.0, 0.0, 18.0]))
    np.testing.assert_allclose(log.signals["command"], [-0.4, -0.2, 0.0, 0.2], atol=1e-12)


def test_window_ignores_bad_values_outside_it(tmp_path):
    df = frame()
    df.loc[10, "angle_deg"] = np.nan
    log = load_log(write_csv(tmp_path, df), FMT, window=(2.0, 2.5))
    assert log.n_samples == 6


@pytest.mark.parametrize("window", [(0.0, 2.5), (2.5, 9.0)])
def test_window_outside_range(tmp_path, window):
    msg = err(write_csv(tmp_path, frame()), window=window)
    assert "log.csv" in msg and "outside the log" in msg
    assert "time range is [2, 3] s" in msg


def test_window_too_short_or_empty(tmp_path):
    p = write_csv(tmp_path, frame())
    msg = err(p, window=(2.31, 2.38))
    assert "holds 0 sample(s); at least 2 are needed" in msg and "[2, 3] s" in msg
    assert "holds 1 sample(s)" in err(p, window=(2.35, 2.45))
    assert "empty or not finite" in err(p, window=(2.5, 2.4))
    assert "two numbers" in err(p, window=(2.5,))


# --------------------------------------------------------------------------- resampling

NONUNIFORM = "time_s,u,th\n0,0.1,0\n0.1,0.2,10\n0.2,0.3,20\n0.35,0.4,50\n0.4,0.5,40\n"
RS_FMT = {
    "signals": {"command": {"column": "u", "hold": "zoh"}, "theta1": {"column": "th", "unit": "deg", "hold": "linear"}}
}


def test_nonuniform_refused_with_hint(tmp_path):
    msg = err(write_text(tmp_path, NONUNIFORM), RS_FMT)
    # intervals 0.1, 0.1, 0.15, 0.05 -> median 0.1; first bad interval ends at row 5
    assert "log.csv, column 'time_s', row 5: non-uniform sampling" in msg
    assert "median is 0.1 s" in msg and "50 % off" in msg
    assert "`resample: true`" in msg


def test_resample_zoh_and_linear(tmp_path):
    log = load_log(write_text(tmp_path, NONUNIFORM), RS_FMT, resample=True)
    np.testing.assert_allclose(log.time, [0.0, 0.1, 0.2, 0.3, 0.4], atol=1e-12)
    assert log.dt == pytest.approx(0.1)
    # zoh: at 0.3 s the last sample is the one at 0.2 s
    np.testing.assert_allclose(log.signals["command"], [0.1, 0.2, 0.3, 0.3, 0.5])
    # linear: at 0.3 s, 20 + (0.1 / 0.15) * (50 - 20) = 40 deg
    np.testing.assert_allclose(log.signals["theta1"], np.deg2rad([0.0, 10.0, 20.0, 40.0, 40.0]))


def test_small_jitter_is_accepted(tmp_path):
    t = 0.01 * np.arange(50) + 1e-5 * np.sin(np.arange(50))
    p = write_csv(tmp_path, pd.DataFrame({"time_s": t, "a": np.zeros(50)}))
    log = load_log(p, SIMPLE)
    np.testing.assert_array_equal(log.time, t)
    assert log.dt == pytest.approx(0.01, rel=1e-3)
    assert "non-uniform" in err(p, SIMPLE, uniform_tol=1e-4)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(min_value=0.01, max_value=0.2), min_size=3, max_size=30), st.sampled_from(["zoh", "linear"]))
def test_resample_properties(tmp_path_factory, steps, hold):
    t = np.concatenate([[0.0], np.cumsum(steps)])
    v = np.sin(7.0 * t)
    p = tmp_path_factory.mktemp("rs") / "log.csv"
    pd.DataFrame({"time_s": t, "u": v}).to_csv(p, index=False)
    log = load_log(p, {"signals": {"u": {"column": "u", "hold": hold}}}, resample=True)
    d = np.diff(log.time)
    # uniform (to 1e-6) when resampled; an already near-uniform log is kept as it is
    np.testing.assert_allclose(d, log.dt, rtol=0.0101)
    if np.any(np.abs(np.diff(t) - np.median(np.diff(t))) > 0.01 * np.median(np.diff(t))):
        np.testing.assert_allclose(d, log.dt, rtol=1e-6)
    assert log.time[0] == 0.0 and log.time[-1] <= t[-1] + 1e-9
    u = log.signals["u"]
    assert u.shape == log.time.shape
    assert u.min() >= v.min() - 1e-12 and u.max() <= v.max() + 1e-12
    if hold == "zoh":
        assert set(np.round(u, 12)) <= set(np.round(v, 12))


# --------------------------------------------------------------------------- file errors


def test_missing_file(tmp_path):
    msg = err(tmp_path / "nope.csv")
    assert "nope.csv: log file not found" in msg and "check the path" in msg


def test_directory_instead_of_file(tmp_path):
    d = tmp_path / "dir.csv"
    d.mkdir()
    assert "is a directory" in err(d)


def test_unsupported_extension(tmp_path):
    p = write_text(tmp_path, "a,b\n", name="log.xlsx")
    msg = err(p)
    assert "log.xlsx: unsupported log file type '.xlsx'" in msg
    assert ".csv" in msg and ".parquet" in msg


def test_empty_file(tmp_path):
    assert "log.csv: the file is empty" in err(write_text(tmp_path, ""))
    assert "the file is empty" in err(write_text(tmp_path, "\n\n  \n", name="b.csv"))


def test_header_only_or_one_row(tmp_path):
    msg = err(write_text(tmp_path, "time_s,a\n"), SIMPLE)
    assert "has 0 data row(s); at least 2 samples are needed" in msg
    msg = err(write_text(tmp_path, "time_s,a\n0,1\n", name="one.csv"), SIMPLE)
    assert "one.csv" in msg and "has 1 data row(s)" in msg


def test_binary_garbage(tmp_path):
    p = tmp_path / "log.csv"
    p.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(range(256)))
    assert "log.csv: the file is not a text table (it contains binary data)" in err(p)


def test_not_utf8(tmp_path):
    p = tmp_path / "log.csv"
    p.write_bytes("time_s,a\n0,1\n1,2\n# caf\xe9\n".encode("latin-1"))
    msg = err(p, SIMPLE)
    assert "not UTF-8" in msg and "save the table as UTF-8" in msg


def test_truncated_last_row(tmp_path):
    p = write_text(tmp_path, "time_s,a\n0,1\n1,2\n2")
    msg = err(p, SIMPLE)
    assert "log.csv, column 'a', row 4: missing value (empty cell or NaN)" in msg
    assert "truncated" in msg


def test_row_with_too_many_fields(tmp_path):
    p = write_text(tmp_path, "time_s,a\n0,1\n1,2\n2,3,4\n3,4\n")
    msg = err(p, SIMPLE)
    assert "log.csv, row 4: 3 fields where the header has 2 (comma-separated)" in msg


def test_all_rows_with_extra_field(tmp_path):
    p = write_text(tmp_path, "time_s,a\n0,1,5\n1,2,6\n")
    assert "log.csv: the data rows have more fields than the header row" in err(p, SIMPLE)
    # a trailing separator at the end of every row is harmless
    p = write_text(tmp_path, "time_s,a\n0,1,\n1,2,\n", name="trailing.csv")
    np.testing.assert_allclose(load_log(p, SIMPLE).signals["theta1"], np.deg2rad([1.0, 2.0]))


def test_garbled_parquet(tmp_path):
    p = tmp_path / "log.parquet"
    p.write_bytes(b"PAR1 this is not really parquet")
    msg = err(p)
    assert "log.parquet: cannot read the file as Parquet" in msg and "damaged" in msg


# --------------------------------------------------------------------------- mapping errors


def test_required_signal_not_mapped(tmp_path):
    msg = err(write_csv(tmp_path, frame()), required=["theta1", "theta2"])
    assert "log.csv: signal 'theta2' required but not mapped" in msg
    assert "add `theta2: {column: <column name>, unit: <unit>}` under `signals`" in msg


def test_mapped_column_missing_suggests_closest(tmp_path):
    df = frame().rename(columns={"angle_deg": "angle_degs"})
    msg = err(write_csv(tmp_path, df))
    assert "log.csv: column not found: 'angle_deg' (signals.theta1.column; did you mean 'angle_degs'?)" in msg
    assert "columns in the file: 't', 'valve_V', 'angle_degs'" in msg


def test_time_column_missing(tmp_path):
    msg = err(write_text(tmp_path, "time,a\n0,1\n1,2\n"), SIMPLE)
    assert "'time_s' (time.column; did you mean 'time'?)" in msg


def test_no_header_row_hint(tmp_path):
    msg = err(write_text(tmp_path, "0,1\n1,2\n2,3\n"), SIMPLE)
    assert "no header row" in msg


def test_unknown_unit(tmp_path):
    p = write_csv(tmp_path, frame())
    msg = err(p, {"signals": {"p_left": {"column": "pl_kPa", "unit": "kpa", "reference": "gauge"}}})
    assert "signals.p_left.unit" in msg and "unknown unit 'kpa'" in msg and "'kPa'" in msg
    # a spec that bypassed validation is still checked by load_log
    column = SignalColumn.model_construct(
        column="pl_kPa", unit="furlong", reference=None, neutral=0.0, span=1.0, hold="linear"
    )
    bad = LogFormat.model_construct(time=TimeColumn(), signals={"x": column})
    msg = err(p, bad)
    assert "log.csv, signal 'x': unknown unit 'furlong'" in msg


def test_format_models_reject_bad_specs():
    with pytest.raises(ValidationError, match="Extra inputs are not permitted"):
        SignalColumn(column="a", unit="deg", scale=2)  # type: ignore[call-arg]
    with pytest.raises(ValidationError, match="Extra inputs"):
        LogFormat.model_validate({"signals": {}, "sep": ";"})
    with pytest.raises(ValidationError, match="needs a reference"):
        SignalColumn(column="a", unit="kPa")
    with pytest.raises(ValidationError, match="not a pressure"):
        SignalColumn(column="a", unit="deg", reference="gauge")
    with pytest.raises(ValidationError, match="neutral/span are given for unit 'deg'"):
        SignalColumn(column="a", unit="deg", neutral=1.0)
    with pytest.raises(ValidationError, match="span must not be 0"):
        SignalColumn(column="a", unit="V", span=0.0)
    with pytest.raises(ValidationError):
        TimeColumn(unit="min")  # type: ignore[arg-type]
    assert SignalColumn(column="a", unit="V", neutral=5, span=5).normalised
    assert SignalColumn(column="a", unit="degree").quantity == "angle"


def test_format_error_through_load_log(tmp_path):
    msg = err(write_csv(tmp_path, frame()), {"signals": {"theta1": {"column": "angle_deg", "unit": "deg", "span": 2}}})
    assert "log.csv: invalid log format at signals.theta1" in msg and "neutral/span" in msg
    assert "Value error" not in msg


# --------------------------------------------------------------------------- value errors


def test_non_numeric_value(tmp_path):
    df = frame().astype({"angle_deg": object})
    df.loc[4, "angle_deg"] = "12..5"
    msg = err(write_csv(tmp_path, df))
    assert "log.csv, column 'angle_deg', row 6: non-numeric value '12..5'" in msg
    assert "signal 'theta1'" in msg


def test_decimal_comma_hint(tmp_path):
    p = write_text(tmp_path, "time_s;a\n0;1,5\n1;2,5\n")
    msg = err(p, SIMPLE)
    assert "row 2: non-numeric value '1,5'" in msg and "decimal commas" in msg


def test_non_numeric_time(tmp_path):
    p = write_text(tmp_path, "time_s,a\n0,1\n0.1,2\nabc,3\n")
    assert "log.csv, column 'time_s', row 4: non-numeric value 'abc' in column 'time_s' (time)" in err(p, SIMPLE)


def test_nan_in_used_column(tmp_path):
    df = frame()
    df.loc[3, "pl_kPa"] = np.nan
    msg = err(write_csv(tmp_path, df))
    assert "log.csv, column 'pl_kPa', row 5: missing value (empty cell or NaN)" in msg


def test_inf_in_used_column(tmp_path):
    df = frame()
    df.loc[7, "angle_deg"] = -np.inf
    assert "column 'angle_deg', row 9: infinite value -inf" in err(write_csv(tmp_path, df))


def test_nan_in_unused_column_is_fine(tmp_path):
    df = frame()
    df["other"] = np.nan
    load_log(write_csv(tmp_path, df), FMT)


def test_duplicated_time(tmp_path):
    p = write_text(tmp_path, "time_s,a\n0,1\n0.1,2\n0.1,3\n0.2,4\n")
    msg = err(p, SIMPLE)
    assert "log.csv, column 'time_s', row 4: duplicated time 0.1 s (same as row 3)" in msg
    assert "strictly increasing" in msg


def test_time_going_backwards(tmp_path):
    p = write_text(tmp_path, "time_s,a\n0,1\n0.1,2\n0.2,3\n0.15,4\n")
    msg = err(p, SIMPLE)
    assert "log.csv, column 'time_s', row 5: time goes backwards: 0.15 s after 0.2 s at row 4" in msg
    assert "sort the log by time" in msg


def test_parquet_rows_name_record_index(tmp_path):
    df = frame()
    df.loc[2, "angle_deg"] = np.nan
    p = tmp_path / "log.parquet"
    df.to_parquet(p, index=False)
    assert "log.parquet, column 'angle_deg', row 4 (record index 2): missing value" in err(p)


def test_pressure_below_atmosphere_is_reference_mixup(tmp_path):
    # gauge readings (0..400 kPa) declared absolute
    fmt = LogFormat(
        time=TimeColumn(column="t"), signals={"p_left": SignalColumn(column="pl_kPa", unit="kPa", reference="absolute")}
    )
    msg = err(write_csv(tmp_path, frame()), fmt)
    assert (
        "log.csv, column 'pl_kPa', row 2: pressure 0 kPa absolute is below the atmospheric 101.3 kPa by more than 5 kPa"
    ) in msg
    assert "gauge/absolute mix-up" in msg and "`signals.p_left.reference`" in msg


def test_gauge_vacuum_reading_is_refused(tmp_path):
    df = frame()
    df.loc[5, "pl_kPa"] = -60.0
    msg = err(write_csv(tmp_path, df))
    assert "row 7: pressure -60 kPa gauge (41.3 kPa absolute) is below the atmospheric" in msg
    assert "`signals.p_left.reference`" in msg


def test_pressure_slightly_below_atmosphere_is_noise(tmp_path):
    df = frame()
    df["pl_kPa"] = -3.0  # 3 kPa below atmospheric: sensor offset, accepted
    log = load_log(write_csv(tmp_path, df), FMT)
    np.testing.assert_allclose(log.signals["p_left"], P_ATM - 3000.0)


def test_command_outside_range(tmp_path):
    # a 0-10 V valve mapped with neutral 0 / span 5 -> up to 2
    fmt = LogFormat(
        time=TimeColumn(column="t"),
        signals={"command": SignalColumn(column="valve_V", unit="V", neutral=0.0, span=5.0)},
    )
    msg = err(write_csv(tmp_path, frame()), fmt)
    assert "log.csv, column 'valve_V', row 8: normalised command 1.2 (raw 6 V" in msg
    assert "outside [-1.05, 1.05]" in msg
    assert "`signals.command.neutral`" in msg and "neutral: 5, span: 5" in msg


def test_argument_errors(tmp_path):
    p = write_csv(tmp_path, frame())
    assert "p_atm must be a positive pressure" in err(p, p_atm=-1.0)
    assert "uniform_tol must be a positive number" in err(p, uniform_tol=0.0)
