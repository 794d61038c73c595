"""Read measurement logs through a column mapping, check them, convert them to SI.

A log is a table (CSV/TXT or Parquet) with one time column and any number of
signal columns. Which column is which signal, in which unit, is described by a
:class:`LogFormat` (the ``format`` part of the experiment config); nothing here
knows about any particular data set. :func:`load_log` reads only the time column
and the mapped columns, checks them (see ``docs/logs.md`` for every check and its
message) and returns a :class:`LogData` in SI units: seconds, radians, pascal
*absolute*, and commands normalised to [-1, 1].

Row numbers in messages count like a spreadsheet: the header is row 1, the first
data row is row 2 (for Parquet files the same numbering is used and the 0-based
record index is given as well).
"""

from __future__ import annotations

import difflib
import logging
import math
import re
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

from pamid.errors import LogError, PamidWarning, shown
from pamid.io import units as U
from pamid.io.files import special_kind

__all__ = [
    "TimeColumn",
    "SignalColumn",
    "LogFormat",
    "LogData",
    "TEXT_SUFFIXES",
    "PARQUET_SUFFIXES",
    "PRESSURE_TOLERANCE_PA",
    "COMMAND_LIMIT",
    "MAX_RESAMPLED",
    "MAX_RESAMPLE_FACTOR",
    "read_table",
    "load_log",
    "signal_from_si",
    "signal_to_si",
    "log_frame",
    "write_log",
]

TEXT_SUFFIXES = (".csv", ".txt")
PARQUET_SUFFIXES = (".parquet", ".pq")


def _limit(name: str, default: int) -> int:
    """A reader's cap: ``default``, or the environment variable ``name`` (a positive integer)."""
    import os

    raw = os.environ.get(name)
    if raw is None or not raw.strip():
        return default
    try:
        value = int(raw.strip().replace("_", ""))
    except ValueError:
        value = 0
    if value < 1:
        raise LogError(
            f"{name} must be a positive whole number, got {raw!r}", where=name, hint=f"unset it (default {default:,})"
        )
    return value


#: the most data rows a log may have (``PAMID_MAX_LOG_ROWS``): a longer one is refused before
#: it is parsed (an identify run takes about 6 KiB of memory per row of its logs, docs/logs.md)
MAX_ROWS = 2_000_000
#: the most columns a log may have (``PAMID_MAX_LOG_COLUMNS``)
MAX_COLUMNS = 10_000
#: the longest header row of a text log, in bytes (``PAMID_MAX_HEADER_BYTES``)
MAX_HEADER_BYTES = 1 << 20
#: rows parsed at a time: only the mapped columns of each chunk are kept
_CHUNK_ROWS = 250_000

_log = logging.getLogger(__name__)

#: an absolute pressure may lie this far below p_atm (sensor noise) before it is an error.
PRESSURE_TOLERANCE_PA = 5_000.0
#: an input pressure (a regulator's command) below p_atm is clipped to p_atm (``below_range: clip``)
#: down to this far below it; lower still it is an error (a gauge/absolute mix-up, not a command
#: the regulator could not follow).
CLIP_LIMIT_PA = 50_000.0
#: a normalised command must lie in [-COMMAND_LIMIT, COMMAND_LIMIT].
COMMAND_LIMIT = 1.05
#: a resampled log holds at most this many samples ...
MAX_RESAMPLED = 50_000_000
#: ... and at most this many times the rows it was resampled from
MAX_RESAMPLE_FACTOR = 100

_NORMALISABLE = ("dimensionless", "voltage")


# --------------------------------------------------------------------------- format


class TimeColumn(BaseModel):
    """The time column of a log: its name and unit (``s`` or ``ms``)."""

    model_config = ConfigDict(extra="forbid")

    column: str = "time_s"
    unit: Literal["s", "ms"] = "s"

    @field_validator("column")
    @classmethod
    def _column_not_empty(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("the time column name must not be empty")
        return v


class SignalColumn(BaseModel):
    """How one signal is stored in the log.

    ``unit`` is any unit of :mod:`pamid.io.units`. Pressures must say their
    ``reference``: ``gauge`` values get ``p_atm`` added, ``absolute`` values are
    used as they are. For dimensionless and voltage signals (commands),
    ``neutral`` and ``span`` are given in the column's own unit and give the
    normalised value ``(raw - neutral) / span``; e.g. a 0-10 V valve with its
    neutral at 5 V: ``neutral: 5, span: 5`` -> [-1, 1]. Other quantities must leave
    them at 0 and 1. ``hold`` says how the signal is resampled: ``zoh`` (previous
    value; commands) or ``linear`` (measurements).

    ``below_range`` (pressures only) says what a sample below the atmosphere means. For a
    model input (a regulator's commanded pressure) the default is ``clip``: a regulator
    commanded below the atmosphere gives the atmosphere, so such samples (down to
    :data:`CLIP_LIMIT_PA` below it) are set to p_atm, with one warning that counts them;
    ``error`` refuses them. A measured pressure is always checked strictly (``error``).
    """

    model_config = ConfigDict(extra="forbid")

    column: str
    unit: str = "1"
    reference: Literal["absolute", "gauge"] | None = None
    neutral: float = 0.0
    span: float = 1.0
    hold: Literal["zoh", "linear"] = "linear"
    below_range: Literal["clip", "error"] | None = None

    @field_validator("column")
    @classmethod
    def _column_not_empty(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("the column name must not be empty")
        return v

    @field_validator("unit", mode="before")
    @classmethod
    def _unit_number_one(cls, v: Any) -> Any:
        # YAML reads `unit: 1` as the integer 1; it means the dimensionless unit "1".
        if isinstance(v, (int, float)) and not isinstance(v, bool) and v == 1:
            return "1"
        return v

    @field_validator("unit")
    @classmethod
    def _unit_known(cls, v: str) -> str:
        if not U.is_unit(v):
            # the message of units.canonical_unit lists the accepted units
            try:
                U.canonical_unit(v)
            except LogError as exc:
                raise ValueError(f"{exc.what}; {exc.hint}") from None
        return v

    @field_validator("neutral", "span")
    @classmethod
    def _finite(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError(f"must be a finite number, got {v!r}")
        return v

    @field_validator("span")
    @classmethod
    def _span_nonzero(cls, v: float) -> float:
        if v == 0:
            raise ValueError(
                "span must not be 0; normalised = (value - neutral) / span, "
                "e.g. for a 0-10 V valve with 5 V neutral use neutral: 5, span: 5"
            )
        return v

    @model_validator(mode="after")
    def _consistent(self) -> SignalColumn:
        problem = _signal_problem(self)
        if problem:
            raise ValueError(problem[0] + (f"; {problem[1]}" if problem[1] else ""))
        return self

    @property
    def quantity(self) -> str:
        """The quantity of :attr:`unit` (``"angle"``, ``"pressure"``, ...)."""
        return U.quantity_of(self.unit)

    @property
    def normalised(self) -> bool:
        """True if ``neutral``/``span`` differ from the defaults 0 and 1."""
        return self.neutral != 0.0 or self.span != 1.0


def _signal_problem(spec: SignalColumn) -> tuple[str, str] | None:
    """What is inconsistent in a signal spec (message, hint), or None."""
    if not U.is_unit(spec.unit):
        try:
            U.canonical_unit(spec.unit)
        except LogError as exc:
            return exc.what, exc.hint or ""
    q = U.quantity_of(spec.unit)
    if q == "pressure":
        if spec.reference is None:
            return (
                f"pressure unit {shown(spec.unit)} needs a reference",
                "add reference: gauge if the sensor reads relative to the atmosphere "
                "(p_atm is added), or reference: absolute",
            )
    elif spec.reference is not None:
        return (
            f"reference {shown(spec.reference)} is given for unit {shown(spec.unit)}, which is not a pressure",
            "'reference' applies to pressure units only; remove it",
        )
    if q != "pressure" and getattr(spec, "below_range", None) is not None:
        return (
            f"below_range is given for unit {shown(spec.unit)} ({q}); it applies to pressures only",
            "remove below_range",
        )
    if q not in _NORMALISABLE and (spec.neutral != 0.0 or spec.span != 1.0):
        return (
            f"neutral/span are given for unit {shown(spec.unit)} ({q}); they apply to "
            "dimensionless and voltage signals (commands) only",
            "remove neutral and span, or give the command in V or '1'",
        )
    if spec.span == 0 or not math.isfinite(spec.span) or not math.isfinite(spec.neutral):
        return (
            f"span must be a finite non-zero number and neutral finite, got "
            f"neutral={spec.neutral!r}, span={spec.span!r}",
            "normalised = (value - neutral) / span; for a 0-10 V valve with 5 V neutral use neutral: 5, span: 5",
        )
    return None


class LogFormat(BaseModel):
    """The column mapping of a log: the time column and ``signal name -> column``."""

    model_config = ConfigDict(extra="forbid")

    time: TimeColumn = TimeColumn()
    signals: dict[str, SignalColumn]

    @field_validator("signals")
    @classmethod
    def _names(cls, v: dict[str, SignalColumn]) -> dict[str, SignalColumn]:
        for name in v:
            if not name.strip():
                raise ValueError("signal names must not be empty")
        return v


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class LogData:
    """One loaded log, in SI units, on a uniform time grid.

    Attributes
    ----------
    name : str
        The log's name (the file stem unless given).
    path : Path
        The file it was read from.
    time : ndarray, shape (T,)
        Time in seconds as in the file (not shifted to 0), from the window start.
    dt : float
        The uniform sample time in seconds.
    signals : dict[str, ndarray]
        Signal name -> SI values, each shape (T,): rad, Pa absolute, m, V, and
        dimensionless (normalised commands in [-1, 1]).
    units : dict[str, str]
        Signal name -> the unit the user gave in the format (for reporting).
    """

    name: str
    path: Path
    time: np.ndarray
    dt: float
    signals: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return int(self.time.shape[0])

    @property
    def duration(self) -> float:
        """``time[-1] - time[0]`` in seconds."""
        return float(self.time[-1] - self.time[0])

    def __getitem__(self, signal: str) -> np.ndarray:
        return self.signals[signal]


# --------------------------------------------------------------------------- reading


def _fmt_num(x: float) -> str:
    return f"{x:.6g}"


class _Rows:
    """Turns 0-based data positions into the row labels of messages."""

    def __init__(self, parquet: bool):
        self.parquet = parquet

    def __call__(self, i: int) -> str:
        if self.parquet:
            return f"row {i + 2} (record index {i})"
        return f"row {i + 2}"


_TOKENIZE = re.compile(r"Expected (\d+) fields in line (\d+), saw (\d+)")


def _sniff_separator(first_line: str) -> tuple[str, str]:
    """(pandas sep, description) from the header line."""
    if "," in first_line:
        return ",", "comma"
    if ";" in first_line:
        return ";", "semicolon"
    if "\t" in first_line:
        return "\t", "tab"
    return r"\s+", "whitespace"


def _header_line(path: Path, where: str) -> bytes:
    """The file's first non-blank line (bytes), read in blocks: refused when it is longer than
    :data:`MAX_HEADER_BYTES` before more of it is read."""
    cap = _limit("PAMID_MAX_HEADER_BYTES", MAX_HEADER_BYTES)
    got = b""
    with open(path, "rb") as fh:
        while True:
            block = fh.read(65536)
            got += block
            stripped = got.lstrip(b"\r\n \t\xef\xbb\xbf")
            cut = stripped.find(b"\n")
            if cut >= 0:
                return stripped[:cut]
            if len(stripped) > cap:
                raise LogError(
                    f"the header row is longer than {cap:,} bytes (no line break in the first {len(got):,} bytes)",
                    where=where,
                    hint="a log's first row names its columns; check the file, or raise PAMID_MAX_HEADER_BYTES",
                )
            if not block:
                return stripped


def _count_rows(path: Path, where: str, cap: int) -> None:
    """Refuse a text log of more than ``cap`` data rows, counted by line breaks in blocks
    (bounded memory) before anything is parsed; a file too small to hold that many rows is
    not read."""
    if path.stat().st_size <= 4 * cap:  # the shortest row, "1,2\n", is 4 bytes
        return
    lines = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 22), b""):
            lines += block.count(b"\n")
            if lines - 1 > cap:
                raise LogError(
                    f"the log has more than {cap:,} data rows",
                    where=where,
                    hint="cut the log to the part to fit (or resample it), or raise PAMID_MAX_LOG_ROWS "
                    "(docs/logs.md: the memory a long log takes)",
                )


def _too_many_columns(n: int, where: str) -> None:
    cap = _limit("PAMID_MAX_LOG_COLUMNS", MAX_COLUMNS)
    if n > cap:
        raise LogError(
            f"the log has {n:,} columns, more than {cap:,}",
            where=where,
            hint="keep the columns the config maps (or raise PAMID_MAX_LOG_COLUMNS)",
        )


def _read_text(path: Path, columns: Sequence[str] | None = None) -> pd.DataFrame:
    where = str(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(65536)
    except OSError as exc:
        raise LogError(
            f"cannot read the file: {exc.strerror or exc}",
            where=where,
            hint="check the path and the file's permissions",
        ) from None
    if not head.strip():
        raise LogError(
            "the file is empty",
            where=where,
            hint="a log needs a header row with the column names and at least 2 data rows",
        )
    if b"\x00" in head:
        raise LogError(
            "the file is not a text table (it contains binary data)",
            where=where,
            hint="give a .csv/.txt table with a header row, or a Parquet file with the .parquet suffix",
        )
    try:
        head.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a multi-byte character cut at 64 KiB
            raise LogError(
                f"the file is not UTF-8 text (undecodable byte at offset {exc.start})",
                where=where,
                hint="save the table as UTF-8 CSV",
            ) from None
    header = _header_line(path, where)
    first = header.decode("utf-8-sig", "replace")
    sep, sep_name = _sniff_separator(first)
    _too_many_columns(len(re.split(r"\s+", first.strip()) if sep == r"\s+" else first.split(sep)), where)
    _count_rows(path, where, _limit("PAMID_MAX_LOG_ROWS", MAX_ROWS))
    try:
        with warnings.catch_warnings():
            # with index_col=False pandas only warns (and drops data) when the data
            # rows have more fields than the header; that is an error here
            warnings.simplefilter("error", pd.errors.ParserWarning)
            reader = pd.read_csv(
                path,
                sep=sep,
                encoding="utf-8-sig",
                skip_blank_lines=False,
                skipinitialspace=True,
                index_col=False,
                chunksize=_CHUNK_ROWS,
            )
            with reader:
                df = _gather(reader, columns)
    except pd.errors.ParserWarning:
        raise LogError(
            "the data rows have more fields than the header row",
            where=where,
            hint="add the missing column names to the header, or remove the extra fields",
        ) from None
    except pd.errors.EmptyDataError:
        raise LogError(
            "the file is empty",
            where=where,
            hint="a log needs a header row with the column names and at least 2 data rows",
        ) from None
    except pd.errors.ParserError as exc:
        m = _TOKENIZE.search(str(exc))
        if m:
            expected, line, saw = m.groups()
            raise LogError(
                f"{saw} fields where the header has {expected} ({sep_name}-separated)",
                where=f"{where}, row {line}",
                hint="the file is garbled or two files were joined; every row needs as many fields as the header",
            ) from None
        raise LogError(
            f"cannot parse the file as {sep_name}-separated text: {' '.join(str(exc).split())}",
            where=where,
            hint="give a table with one header row and one sample per row",
        ) from None
    except UnicodeDecodeError as exc:
        raise LogError(
            f"the file is not UTF-8 text (undecodable byte at offset {exc.start})",
            where=where,
            hint="save the table as UTF-8 CSV",
        ) from None
    except (OSError, ValueError) as exc:
        raise LogError(
            f"cannot read the file: {' '.join(str(exc).split())}",
            where=where,
            hint="give a table with one header row and one sample per row",
        ) from None
    names = _header_names(path, sep, [str(c).strip() for c in df.attrs.get("all_columns", df.columns)])
    if columns is not None:  # the kept columns' names, as the header spells them
        kept = [names[i] for i in df.attrs["kept"]]
        df.columns = kept
        df.attrs["all_columns"] = names
    else:
        df.columns = names
    # blank lines at the end of the file are not samples
    if len(df):
        filled = df.notna().any(axis=1).to_numpy()
        last = int(np.flatnonzero(filled)[-1]) + 1 if filled.any() else 0
        if last < len(df):
            df = df.iloc[:last]
    return df


def _gather(reader, columns: Sequence[str] | None) -> pd.DataFrame:
    """The chunks of a ``read_csv`` reader as one frame: every column, or (``columns`` given)
    only those whose header name is among ``columns`` (each chunk is parsed whole, so a
    garbled row is found wherever it is, and only the kept columns stay in memory)."""
    parts = []
    keep: list[int] | None = None
    names: list[str] = []
    for chunk in reader:
        if columns is not None:
            if keep is None:
                names = [str(c) for c in chunk.columns]
                wanted = set(columns)
                keep = [i for i, c in enumerate(names) if c.strip() in wanted or _unmangled(c) in wanted]
            chunk = chunk.iloc[:, keep]
        parts.append(chunk)
    if not parts:
        raise pd.errors.EmptyDataError("no rows")
    df = pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0]
    if columns is not None:
        df.attrs["all_columns"] = names
        df.attrs["kept"] = keep
    return df


def _unmangled(name: str) -> str:
    """A column name without the ``.1`` pandas appends to a repeated one."""
    return re.sub(r"\.\d+$", "", name.strip())


def _header_names(path: Path, sep: str, names: list[str]) -> list[str]:
    """The column names as the header row spells them. pandas renames a repeated name
    (``theta1_deg`` twice becomes ``theta1_deg``, ``theta1_deg.1``); the repeated names are
    put back, so that a mapped column that appears twice is an error, not the first of two."""
    try:
        raw = pd.read_csv(
            path,
            sep=sep,
            encoding="utf-8-sig",
            skip_blank_lines=False,
            skipinitialspace=True,
            index_col=False,
            header=None,
            nrows=1,
            dtype=str,
            keep_default_na=False,
        )
    except (ValueError, OSError, pd.errors.ParserError):
        return names
    header = [str(c).strip() for c in raw.iloc[0]] if len(raw) else []
    if len(header) != len(names):
        return names
    repeated = {c for c in header if c and header.count(c) > 1}
    return [h if h in repeated else n for h, n in zip(header, names, strict=True)]


def _read_parquet(path: Path, columns: Sequence[str] | None = None) -> pd.DataFrame:
    where = str(path)
    all_columns = None
    try:
        import pyarrow.parquet as pq  # type: ignore[import-untyped]

        meta = pq.ParquetFile(path).metadata
        schema = [str(n) for n in meta.schema.to_arrow_schema().names]
        _too_many_columns(len(schema), where)
        cap = _limit("PAMID_MAX_LOG_ROWS", MAX_ROWS)
        if meta.num_rows > cap:
            raise LogError(
                f"the log has {meta.num_rows:,} data rows, more than {cap:,}",
                where=where,
                hint="cut the log to the part to fit (or resample it), or raise PAMID_MAX_LOG_ROWS "
                "(docs/logs.md: the memory a long log takes)",
            )
        if columns is not None:
            all_columns = [n.strip() for n in schema if not n.startswith("__index_level_")]
            wanted = [n for n in schema if n.strip() in set(columns)]
    except LogError:
        raise
    except Exception:  # a damaged file: the read below names what is wrong
        columns = None
    try:
        df = pd.read_parquet(path, columns=wanted) if columns is not None else pd.read_parquet(path)
    except (OSError, ValueError, ImportError) as exc:
        raise LogError(
            f"cannot read the file as Parquet: {' '.join(str(exc).split())}",
            where=where,
            hint="the file is damaged or not Parquet; rewrite it, or give a .csv table instead",
        ) from None
    except Exception as exc:  # pyarrow's own errors (ArrowInvalid...) for damaged files
        raise LogError(
            f"cannot read the file as Parquet: {type(exc).__name__}: {' '.join(str(exc).split())}",
            where=where,
            hint="the file is damaged or not Parquet; rewrite it, or give a .csv table instead",
        ) from None
    if not isinstance(df.index, pd.RangeIndex):
        df = df.reset_index()
    df.columns = [str(c).strip() for c in df.columns]
    if all_columns is not None:
        df.attrs["all_columns"] = sorted(set(all_columns) | set(df.columns), key=[*all_columns, *df.columns].index)
    return df


def read_table(path: str | Path, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """Read a log table: ``.csv``/``.txt`` (comma, semicolon, tab or whitespace
    separated, one header row, UTF-8) or ``.parquet``/``.pq``.

    ``columns``: keep only these columns (the others are parsed, chunk by chunk, and
    dropped: memory grows with the kept columns only); the names of all the file's columns
    are in ``df.attrs["all_columns"]``. Logs of more than :data:`MAX_ROWS` rows or
    :data:`MAX_COLUMNS` columns, or with a header row longer than :data:`MAX_HEADER_BYTES`,
    are refused before they are parsed.

    Raises
    ------
    LogError
        Missing file, unsupported suffix, empty, garbled or unreadable file.
    """
    path = Path(path)
    where = str(path)
    if not path.exists():
        raise LogError(
            "log file not found",
            where=where,
            hint="check the path; relative log paths resolve against the config file's folder",
        )
    kind = special_kind(path)
    if kind == "directory":
        raise LogError(
            "is a directory, not a log file", where=where, hint="give the path of a .csv/.txt or .parquet file"
        )
    if kind:
        raise LogError(
            f"is a {kind}, not a regular file",
            where=where,
            hint="give the path of a .csv/.txt or .parquet file; save piped data to a file first",
        )
    suffix = path.suffix.lower()
    if suffix in TEXT_SUFFIXES:
        return _read_text(path, columns)
    if suffix in PARQUET_SUFFIXES:
        return _read_parquet(path, columns)
    raise LogError(
        f"unsupported log file type {path.suffix or '(no suffix)'!r}",
        where=where,
        hint="use .csv or .txt, a text table with a header row, or .parquet/.pq; "
        "convert other formats first, e.g. save Excel sheets as CSV",
    )


# --------------------------------------------------------------------------- checks


def _numeric(
    df: pd.DataFrame, column: str, role: str, where: str, rows: _Rows, lo: int = 0, hi: int | None = None
) -> np.ndarray:
    """The column as float array; errors for non-numeric (within [lo, hi)) values."""
    s = df[column]
    if isinstance(s, pd.DataFrame):
        raise LogError(
            f"column {column!r} ({role}) appears more than once in the header",
            where=where,
            hint="give every column a unique name",
        )
    hint_fix = f"fix the value in the file, or map {role} to another column"
    if pd.api.types.is_datetime64_any_dtype(s) or isinstance(s.dtype, pd.PeriodDtype):
        raise LogError(
            f"column {column!r} ({role}) holds dates/times, not numbers",
            where=f"{where}, column {column!r}",
            hint="store time as seconds (or milliseconds) since the start of the log",
        )
    if pd.api.types.is_timedelta64_dtype(s):
        raise LogError(
            f"column {column!r} ({role}) holds durations, not numbers",
            where=f"{where}, column {column!r}",
            hint="store time as a number of seconds (or milliseconds)",
        )
    if pd.api.types.is_bool_dtype(s):
        raise LogError(
            f"column {column!r} ({role}) holds true/false values, not numbers",
            where=f"{where}, column {column!r}",
            hint=hint_fix,
        )
    if pd.api.types.is_numeric_dtype(s) and not pd.api.types.is_complex_dtype(s):
        return s.to_numpy(dtype=float, na_value=np.nan)
    coerced = pd.to_numeric(s, errors="coerce")
    raw = s.astype(object)
    present = raw.notna().to_numpy() & (raw.astype(str).str.strip() != "").to_numpy()
    bad = coerced.isna().to_numpy() & present
    hi = len(s) if hi is None else hi
    bad[:lo] = False
    bad[hi:] = False
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        value = str(raw.iloc[i])
        extra = ""
        if re.fullmatch(r"\s*[-+]?\d+,\d*\s*", value):
            extra = "; the file seems to use decimal commas: write decimal points"
        raise LogError(
            f"non-numeric value {shown(value)} in column {column!r} ({role})"
            + (f" ({int(bad.sum())} such values)" if bad.sum() > 1 else ""),
            where=f"{where}, column {column!r}, {rows(i)}",
            hint=hint_fix + extra,
        )
    return coerced.to_numpy(dtype=float, na_value=np.nan)


def _finite(values: np.ndarray, column: str, role: str, where: str, rows: _Rows, offset: int) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        v = values[j]
        what = "missing value (empty cell or NaN)" if np.isnan(v) else f"infinite value {float(v)!r}"
        n = int(bad.sum())
        raise LogError(
            f"{what} in column {column!r} ({role})" + (f" ({n} non-finite values)" if n > 1 else ""),
            where=f"{where}, column {column!r}, {rows(offset + j)}",
            hint="fill or remove the bad samples, or choose a window that excludes them; "
            "a truncated last row also shows up as missing values",
        )


def _missing_columns(df: pd.DataFrame, fmt: LogFormat, where: str) -> None:
    present = [str(c) for c in df.attrs.get("all_columns", df.columns)]
    wanted: list[tuple[str, str]] = [(fmt.time.column, "time.column")]
    wanted += [(spec.column, f"signals.{name}.column") for name, spec in fmt.signals.items()]
    missing = [(col, key) for col, key in wanted if col not in present]
    if not missing:
        return
    parts = []
    for col, key in missing:
        close = difflib.get_close_matches(col, present, n=1, cutoff=0.5)
        if not close:
            lower = {c.lower(): c for c in present}
            if col.lower() in lower:
                close = [lower[col.lower()]]
        parts.append(f"{col!r} ({key}" + (f"; did you mean {close[0]!r}?" if close else "") + ")")
    shown = ", ".join(repr(c) for c in present[:30]) + (f", ... ({len(present)} in all)" if len(present) > 30 else "")
    hint = f"columns in the file: {shown}; fix the column names under `format`"
    if present and all(re.fullmatch(r"\s*[-+.\deE]+\s*", c) for c in present):
        hint += "; the file seems to have no header row: add one with the column names"
    noun = "column" if len(missing) == 1 else "columns"
    raise LogError(f"{noun} not found: {', '.join(parts)}", where=where, hint=hint)


def _window_slice(t: np.ndarray, window: Any, where: str, dt: float) -> tuple[int, int]:
    rng = f"the log's time range is [{_fmt_num(t[0])}, {_fmt_num(t[-1])}] s"
    try:
        start, end = (float(x) for x in window)
    except (TypeError, ValueError):
        raise LogError(
            f"window must be two numbers [start, end] in seconds, got {shown(window)}", where=where, hint=rng
        ) from None
    if not (math.isfinite(start) and math.isfinite(end)) or end <= start:
        raise LogError(
            f"window [{_fmt_num(start)}, {_fmt_num(end)}] s is empty or not finite",
            where=where,
            hint=f"give [start, end] with start < end; {rng}",
        )
    tol = dt  # one sample of slack at either end
    if start < t[0] - tol or end > t[-1] + tol:
        raise LogError(
            f"window [{_fmt_num(start)}, {_fmt_num(end)}] s lies (partly) outside the log",
            where=where,
            hint=f"{rng}; choose a window inside it",
        )
    eps = 1e-9 * max(dt, 1e-12)
    i0 = int(np.searchsorted(t, start - eps, side="left"))
    i1 = int(np.searchsorted(t, end + eps, side="right"))
    if i1 - i0 < 2:
        raise LogError(
            f"window [{_fmt_num(start)}, {_fmt_num(end)}] s holds {max(i1 - i0, 0)} sample(s); at least 2 are needed",
            where=where,
            hint=f"{rng}; choose a longer window",
        )
    return i0, i1


def _resampled_length(ratio: float, t: np.ndarray, d: np.ndarray, dt: float, where: str, rows: _Rows, i0: int) -> int:
    """The length of the uniform grid (``ratio``: the time span over the sample time), refused
    before it is allocated when it exceeds :data:`MAX_RESAMPLED` or :data:`MAX_RESAMPLE_FACTOR`
    times the rows (a gap in the time)."""
    limit = min(MAX_RESAMPLED, MAX_RESAMPLE_FACTOR * len(t))
    n = int(math.floor(ratio + 1e-6)) + 1 if math.isfinite(ratio) else math.inf
    if n <= limit:
        return int(n)
    j = int(np.argmax(d))
    raise LogError(
        f"resampling at the median interval {_fmt_num(dt)} s would make {n:,} samples from {len(t):,} rows "
        f"(the largest interval, {_fmt_num(d[j])} s, is before this row); a resampled log holds at most "
        f"{MAX_RESAMPLE_FACTOR} times its rows and at most {MAX_RESAMPLED:,} samples",
        where=f"{where}, {rows(i0 + j + 1)}",
        hint="the time jumps: split the log at the gap, choose a window without it, or fix the time column",
    )


def _resample(t: np.ndarray, values: np.ndarray, grid: np.ndarray, hold: str, dt: float) -> np.ndarray:
    if hold == "zoh":
        idx = np.searchsorted(t, grid + 1e-9 * dt, side="right") - 1
        return values[np.clip(idx, 0, len(t) - 1)]
    return np.interp(grid, t, values)


# --------------------------------------------------------------------------- load


def _clip_below(
    values: np.ndarray, raw: np.ndarray, spec: SignalColumn, sig: str, p_atm: float, where: str, rows: _Rows, i0: int
) -> np.ndarray:
    """An input pressure with its samples below ``p_atm`` set to ``p_atm`` (one PamidWarning that
    counts them); samples more than :data:`CLIP_LIMIT_PA` below are left for the strict check."""
    low = (values < p_atm) & (values >= p_atm - CLIP_LIMIT_PA)
    n = int(low.sum())
    if not n:
        return values
    j = int(np.argmin(np.where(low, values, np.inf)))
    warnings.warn(
        PamidWarning(
            f"{where}: {n} of {len(values)} samples of input {sig!r} below the atmosphere (lowest "
            f"{_fmt_num(raw[j])} {spec.unit} {spec.reference}, {rows(i0 + j)}) clipped to it, as the regulator "
            f"does (set `signals.{sig}.below_range: error` to refuse them)"
        ),
        stacklevel=3,
    )
    return np.where(low, p_atm, values)


def load_log(  # noqa: C901, PLR0912, PLR0915 - the loader's checks in the order the docs list them (docs/logs.md)
    path: str | Path,
    fmt: LogFormat | Mapping[str, Any],
    *,
    name: str | None = None,
    window: tuple[float, float] | Sequence[float] | None = None,
    resample: bool = False,
    p_atm: float = 101_300.0,
    required: Sequence[str] = (),
    optional: Sequence[str] = (),
    uniform_tol: float = 0.01,
    inputs: Sequence[str] = (),
) -> LogData:
    """Load, check and convert one log.

    Parameters
    ----------
    path : str or Path
        A ``.csv``/``.txt`` or ``.parquet``/``.pq`` file.
    fmt : LogFormat or mapping
        The column mapping (a mapping is validated into a :class:`LogFormat`).
    name : str, optional
        The log's name; the file stem by default.
    window : (start, end), optional
        Keep only samples with ``start <= t <= end`` (seconds, the file's own
        time axis). Must lie inside the log's time range (one sample of slack).
    resample : bool
        Resample a non-uniformly sampled log onto a uniform grid at the median
        sample time (``zoh`` signals by previous value, ``linear`` ones by linear
        interpolation) instead of refusing it.
    p_atm : float
        Atmospheric pressure in Pa, added to ``gauge`` pressures and used by the
        pressure plausibility check.
    required : sequence of str
        Signals the caller needs; each must be mapped in ``fmt.signals``.
    optional : sequence of str
        Mapped signals that may be absent from the file (e.g. the outputs of a log that holds
        only inputs, to be simulated): they are left out of the result when their column is
        missing.
    uniform_tol : float
        Largest accepted relative deviation of any sample interval from the median.
    inputs : sequence of str
        The signals that are the model's inputs (commands): a pressure among them below the
        atmosphere is clipped to it by default (see :class:`SignalColumn`, ``below_range``);
        every other pressure is checked strictly.

    Raises
    ------
    LogError
        For every problem with the file, the mapping or the data; the message is
        one line naming the file, column and row.
    """
    path = Path(path)
    where = str(path)

    if not isinstance(fmt, LogFormat):
        try:
            fmt = LogFormat.model_validate(fmt)
        except ValidationError as exc:
            err = exc.errors()[0]
            loc = ".".join(str(x) for x in err["loc"])
            msg = str(err["msg"]).removeprefix("Value error, ")
            raise LogError(
                f"invalid log format at {loc or '(top)'}: {msg}",
                where=where,
                hint="see docs/logs.md for the `format` keys",
            ) from None
    if not (isinstance(p_atm, (int, float)) and math.isfinite(p_atm) and p_atm > 0):
        raise LogError(f"p_atm must be a positive pressure in Pa, got {p_atm!r}", where=where, hint="e.g. 101300.0")
    if not (isinstance(uniform_tol, (int, float)) and uniform_tol > 0):
        raise LogError(
            f"uniform_tol must be a positive number, got {uniform_tol!r}", where=where, hint="e.g. 0.01 (1 %)"
        )

    missing = [r for r in required if r not in fmt.signals]
    if missing:
        first = missing[0]
        mapped = ", ".join(repr(s) for s in fmt.signals) or "none"
        raise LogError(
            f"signal{'s' if len(missing) > 1 else ''} {', '.join(repr(m) for m in missing)} "
            f"required but not mapped (mapped: {mapped})",
            where=where,
            hint=f"add `{first}: {{column: <column name>, unit: <unit>}}` under `signals` in the log format",
        )
    for sig, spec in fmt.signals.items():  # also catches specs built with model_construct
        problem = _signal_problem(spec)
        if problem:
            raise LogError(problem[0], where=f"{where}, signal {sig!r}", hint=problem[1])

    df = read_table(path, columns=[fmt.time.column, *(spec.column for spec in fmt.signals.values())])
    rows = _Rows(parquet=path.suffix.lower() in PARQUET_SUFFIXES)
    absent = [s for s in optional if s in fmt.signals and fmt.signals[s].column not in df.columns]
    if absent:
        fmt = LogFormat(time=fmt.time, signals={k: v for k, v in fmt.signals.items() if k not in absent})
    _missing_columns(df, fmt, where)
    if len(df) < 2:
        raise LogError(
            f"the log has {len(df)} data row(s); at least 2 samples are needed",
            where=where,
            hint="check that the file is complete, not truncated",
        )

    # ---- time axis (whole file: the window is chosen on it)
    tcol = fmt.time.column
    t_raw = _numeric(df, tcol, "time", where, rows)
    _finite(t_raw, tcol, "time", where, rows, 0)
    t = U.to_si(t_raw, fmt.time.unit, "time")
    d = np.diff(t)
    if (d <= 0).any():
        j = int(np.flatnonzero(d <= 0)[0])
        if d[j] == 0:
            what = f"duplicated time {_fmt_num(t_raw[j + 1])} {fmt.time.unit} (same as {rows(j)})"
            hint = "time must be strictly increasing; remove the duplicated samples"
        else:
            what = (
                f"time goes backwards: {_fmt_num(t_raw[j + 1])} {fmt.time.unit} after "
                f"{_fmt_num(t_raw[j])} {fmt.time.unit} at {rows(j)}"
            )
            hint = (
                "time must be strictly increasing; sort the log by time, or split joined recordings into separate logs"
            )
        raise LogError(what, where=f"{where}, column {tcol!r}, {rows(j + 1)}", hint=hint)

    # ---- window
    if window is not None:
        i0, i1 = _window_slice(t, window, where, float(np.median(d)))
    else:
        i0, i1 = 0, len(t)
    tw = t[i0:i1]
    dw = np.diff(tw)
    dt = float(np.median(dw))

    # ---- uniform sampling
    dev = np.abs(dw - dt) / dt
    uniform = not (dev > uniform_tol).any()
    if not uniform and not resample:
        j = int(np.argmax(dev > uniform_tol))
        raise LogError(
            f"non-uniform sampling: the interval before this row is {_fmt_num(dw[j])} s, "
            f"the median is {_fmt_num(dt)} s ({100 * dev[j]:.3g} % off, tolerance "
            f"{100 * uniform_tol:.3g} %; largest deviation {100 * dev.max():.3g} %)",
            where=f"{where}, column {tcol!r}, {rows(i0 + j + 1)}",
            hint=f"set `resample: true` for this log to resample it onto a uniform grid at "
            f"{_fmt_num(dt)} s, or fix the logger",
        )

    if not uniform:  # the size of the uniform grid, refused before anything is allocated
        n_grid = _resampled_length(
            float(tw[-1] - tw[0]) / dt, tw, dw, dt, where=f"{where}, column {tcol!r}", rows=rows, i0=i0
        )

    # ---- signals: parse, check, convert
    signals: dict[str, np.ndarray] = {}
    units_out: dict[str, str] = {}
    for sig, spec in fmt.signals.items():
        col = spec.column
        role = f"signal {sig!r}"
        raw = _numeric(df, col, role, where, rows, i0, i1)[i0:i1]
        _finite(raw, col, role, where, rows, i0)
        q = U.quantity_of(spec.unit)
        if q in _NORMALISABLE:
            values = U.to_si((raw - spec.neutral) / spec.span, spec.unit)
        else:
            values = U.to_si(raw, spec.unit, reference=spec.reference, p_atm=p_atm)
        if q == "pressure":
            policy = spec.below_range or ("clip" if sig in inputs else "error")
            if policy == "clip" and sig not in inputs:
                raise LogError(
                    f"below_range: clip is for input signals (commands); {sig!r} is measured",
                    where=f"{where}, signal {sig!r}",
                    hint="remove below_range: a measured pressure below the atmosphere is a unit or "
                    "reference error, and is refused",
                )
            if policy == "clip":
                values = _clip_below(values, raw, spec, sig, p_atm, f"{where}, column {col!r}", rows, i0)
            low = values < p_atm - PRESSURE_TOLERANCE_PA
            if low.any():
                j = int(np.flatnonzero(low)[0])
                value = f"{_fmt_num(raw[j])} {spec.unit} {spec.reference}"
                if spec.reference == "gauge":
                    value += f" ({_fmt_num(values[j] / 1e3)} kPa absolute)"
                raise LogError(
                    f"pressure {value} is below the atmospheric {_fmt_num(p_atm / 1e3)} kPa "
                    f"by more than {_fmt_num(PRESSURE_TOLERANCE_PA / 1e3)} kPa",
                    where=f"{where}, column {col!r}, {rows(i0 + j)}",
                    hint=f"likely a gauge/absolute mix-up: check `signals.{sig}.reference`, "
                    "gauge adds p_atm; also check the unit",
                )
        # a command normalised to [-1, 1]; a plain voltage input (a pump's 0-10 V) is not one
        is_command = q in _NORMALISABLE and (spec.normalised or sig == "command")
        if is_command:
            out = np.abs(values) > COMMAND_LIMIT
            if out.any():
                j = int(np.flatnonzero(out)[0])
                raise LogError(
                    f"normalised command {_fmt_num(values[j])} (raw {_fmt_num(raw[j])} {spec.unit}, "
                    f"neutral {_fmt_num(spec.neutral)}, span {_fmt_num(spec.span)}) is outside "
                    f"[-{COMMAND_LIMIT}, {COMMAND_LIMIT}]",
                    where=f"{where}, column {col!r}, {rows(i0 + j)}",
                    hint=f"check `signals.{sig}.neutral` and `signals.{sig}.span`: normalised = "
                    "(value - neutral) / span; e.g. a 0-10 V valve with 5 V neutral needs "
                    "neutral: 5, span: 5",
                )
        signals[sig] = values
        units_out[sig] = spec.unit

    # ---- resample onto a uniform grid
    time = tw.copy()
    if not uniform:
        grid = tw[0] + dt * np.arange(n_grid)
        for sig, spec in fmt.signals.items():
            signals[sig] = _resample(tw, signals[sig], grid, spec.hold, dt)
        time = grid

    data = LogData(
        name=name if name is not None else path.stem,
        path=path,
        time=time,
        dt=dt,
        signals=signals,
        units=units_out,
    )
    _log.info(
        "log %s (%s): %d samples, %.6g s at %.6g s%s%s",
        data.name,
        path,
        data.n_samples,
        data.duration,
        dt,
        f", window {window[0]:g}-{window[1]:g} s" if window is not None else "",
        "" if uniform else ", resampled onto a uniform grid",
    )
    _log.debug("log %s: signals %s", data.name, ", ".join(f"{k} [{v}]" for k, v in units_out.items()))
    return data


# --------------------------------------------------------------------------- writing


def signal_from_si(values: np.ndarray, spec: SignalColumn, p_atm: float = 101_300.0) -> np.ndarray:
    """SI values of one signal in its column's unit: the inverse of what :func:`load_log` does
    (pressures to their reference, normalised commands to ``neutral + span * value``)."""
    values = np.asarray(values, dtype=float)
    if spec.quantity == "pressure":
        return U.from_si(values, spec.unit, reference=spec.reference, p_atm=p_atm)
    if spec.normalised or spec.quantity in _NORMALISABLE:
        return spec.neutral + spec.span * values
    return U.from_si(values, spec.unit)


def signal_to_si(raw: np.ndarray, spec: SignalColumn, p_atm: float = 101_300.0) -> np.ndarray:
    """A column's values (its unit) in SI, as :func:`load_log` converts them (no checks)."""
    raw = np.asarray(raw, dtype=float)
    if spec.quantity == "pressure":
        return U.to_si(raw, spec.unit, reference=spec.reference, p_atm=p_atm)
    if spec.normalised or spec.quantity in _NORMALISABLE:
        return U.to_si((raw - spec.neutral) / spec.span, spec.unit)
    return U.to_si(raw, spec.unit)


def log_frame(
    fmt: LogFormat | Mapping[str, Any], time: np.ndarray, signals: Mapping[str, np.ndarray], p_atm: float = 101_300.0
) -> pd.DataFrame:
    """A table that :func:`load_log` reads back as ``signals`` (SI, by signal name) at ``time`` (s):
    one column per signal, named and in the unit its ``fmt`` entry gives.

    Raises
    ------
    LogError
        A signal that ``fmt`` does not map.
    """
    fmt = fmt if isinstance(fmt, LogFormat) else LogFormat.model_validate(fmt)
    cols = {fmt.time.column: U.from_si(np.asarray(time, dtype=float), fmt.time.unit)}
    for name, values in signals.items():
        sc = fmt.signals.get(name)
        if sc is None:
            raise LogError(f"signal {name!r} is not mapped", where="format.signals", hint=f"map {', '.join(signals)}")
        cols[sc.column] = signal_from_si(values, sc, p_atm)
    return pd.DataFrame(cols)


def write_log(path: str | Path, df: pd.DataFrame, force: bool = False) -> Path:
    """Write a :func:`log_frame` table as CSV (6 decimals) or Parquet by the file's suffix,
    atomically; an existing file is refused unless ``force``."""
    from pamid.errors import OutputError
    from pamid.io.writers import write_parquet, write_text

    path = Path(path)
    if path.exists() and not force:
        raise OutputError("file exists", where=str(path), hint="pass --force to overwrite")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() in PARQUET_SUFFIXES:
        write_parquet(path, df)
    else:
        write_text(path, df.to_csv(index=False, float_format="%.6f"))
    _log.info("log written: %s (%d samples)", path, len(df))
    return path
