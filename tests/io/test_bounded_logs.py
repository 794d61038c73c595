"""Logs are read within bounds: the mapped columns only, and oversized files refused before
they are parsed (rows, columns, header length), each in one line."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pamid.errors import LogError
from pamid.io.logs import MAX_HEADER_BYTES, load_log, read_table

FMT = {
    "time": {"column": "time_s", "unit": "s"},
    "signals": {"theta1": {"column": "theta1_deg", "unit": "deg"}},
}


def _csv(path, rows: int = 200, extra: int = 0):
    t = np.arange(rows) * 0.01
    cols = {"time_s": t, "theta1_deg": np.sin(t)}
    cols.update({f"x{i}": t for i in range(extra)})
    pd.DataFrame(cols).to_csv(path, index=False)
    return path


def test_only_the_mapped_columns_are_kept(tmp_path):
    p = _csv(tmp_path / "wide.csv", extra=300)
    df = read_table(p, columns=["time_s", "theta1_deg"])
    assert list(df.columns) == ["time_s", "theta1_deg"] and len(df) == 200
    assert len(df.attrs["all_columns"]) == 302
    full = read_table(p)
    assert np.array_equal(full["theta1_deg"].to_numpy(), df["theta1_deg"].to_numpy())
    q = tmp_path / "wide.parquet"
    full.to_parquet(q)
    dq = read_table(q, columns=["time_s", "theta1_deg"])
    assert list(dq.columns) == ["time_s", "theta1_deg"] and len(dq.attrs["all_columns"]) == 302
    assert load_log(p, FMT).n_samples == 200


def test_a_missing_column_still_lists_the_files_columns(tmp_path):
    p = _csv(tmp_path / "x.csv", extra=2)
    fmt = {"time": FMT["time"], "signals": {"theta1": {"column": "theta_deg", "unit": "deg"}}}
    with pytest.raises(LogError) as err:
        load_log(p, fmt)
    assert "did you mean 'theta1_deg'" in str(err.value) and "'x1'" in str(err.value)


def test_a_chunked_read_finds_a_garbled_row_anywhere(tmp_path, monkeypatch):
    import pamid.io.logs as L

    monkeypatch.setattr(L, "_CHUNK_ROWS", 50)
    p = _csv(tmp_path / "g.csv")
    lines = p.read_text().splitlines()
    lines[170] += ",1,2"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="fields where the header has"):
        load_log(p, FMT)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_more_rows_than_the_cap_are_refused_before_parsing(tmp_path, monkeypatch, suffix):
    monkeypatch.setenv("PAMID_MAX_LOG_ROWS", "100")
    p = _csv(tmp_path / "long.csv")
    if suffix == ".parquet":
        pd.read_csv(p).to_parquet(p.with_suffix(".parquet"))
        p = p.with_suffix(".parquet")
    with pytest.raises(LogError) as err:
        load_log(p, FMT)
    text = str(err.value)
    assert "more than 100" in text and "data rows" in text and "PAMID_MAX_LOG_ROWS" in text and "\n" not in text
    monkeypatch.setenv("PAMID_MAX_LOG_ROWS", "200")
    assert load_log(p, FMT).n_samples == 200


def test_too_many_columns_are_refused(tmp_path, monkeypatch):
    monkeypatch.setenv("PAMID_MAX_LOG_COLUMNS", "5")
    p = _csv(tmp_path / "w.csv", extra=10)
    with pytest.raises(LogError, match="12 columns, more than 5"):
        load_log(p, FMT)


def test_an_endless_header_row_is_refused_after_reading_its_cap(tmp_path):
    """A header of more than MAX_HEADER_BYTES (here 2 MiB of names, no line break): refused
    in one line; the file's later bytes are never read."""
    p = tmp_path / "h.csv"
    with open(p, "w") as fh:
        n = 0
        while fh.tell() < 2 * MAX_HEADER_BYTES:
            fh.write(",".join(f"c{i}" for i in range(n, n + 10_000)) + ",")
            n += 10_000
        fh.write("time_s\n0,1\n")
    with pytest.raises(LogError) as err:
        load_log(p, FMT)
    assert "header row is longer than 1,048,576 bytes" in str(err.value)


def test_a_bad_cap_setting_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("PAMID_MAX_LOG_ROWS", "lots")
    with pytest.raises(LogError, match="PAMID_MAX_LOG_ROWS must be a positive whole number"):
        load_log(_csv(tmp_path / "a.csv"), FMT)
