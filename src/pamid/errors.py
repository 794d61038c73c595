"""One exception hierarchy for pamid.

Every error that a user can cause (a bad config, a bad log, a missing file) is a
:class:`PamidError`. Its ``str()`` is one line that says what went wrong, where
(file, key path, column, row) and how to fix it; the CLI prints that line and exits
with code 1. Numerical failures of single candidates during a search are *not*
exceptions: they are recorded as data (a status flag and the worst fitness).
"""

from __future__ import annotations

import reprlib

__all__ = [
    "shown",
    "escape_controls",
    "one_line_text",
    "PamidError",
    "ConfigError",
    "LogError",
    "ModelError",
    "SimulationError",
    "OptimizerError",
    "ComputeError",
    "CheckpointError",
    "OutputError",
    "Interrupted",
    "PamidWarning",
]


#: the longest a user's value is quoted in a message (characters)
SHOWN_CHARS = 80
#: the longest the what or the hint of a message may be (characters); the rest is cut
PART_CHARS = 2000

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxset = _repr.maxfrozenset = _repr.maxdeque = _repr.maxarray = 4
_repr.maxdict = 4
_repr.maxstring = _repr.maxother = SHOWN_CHARS
_repr.maxlong = 40


def shown(value: object, limit: int = SHOWN_CHARS) -> str:
    """``repr(value)`` for a message, at most ``limit`` characters: only the first items of a
    long or deeply nested collection are looked at, so a huge value costs nothing to show."""
    try:
        text = _repr.repr(value)
    except Exception:  # a user object whose repr fails
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _cut(text: str) -> str:
    return text if len(text) <= PART_CHARS else text[: PART_CHARS - 3] + "..."


def _escaped(char: str) -> str:
    code = ord(char)
    return {"\n": "\\n", "\r": "\\r", "\t": "\\t"}.get(char) or (
        f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"
    )


def escape_controls(text: str) -> str:
    """``text`` with every control character (newlines, carriage returns, escape sequences,
    the Unicode line and paragraph separators, bidirectional overrides) written as its
    Python escape (``\\n``, ``\\x1b``, ``\\u2028``), so that a user's value shown in a
    message can neither start a line of its own nor restyle the terminal."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() or c == " " else _escaped(c) for c in text)


def one_line_text(text: str) -> str:
    """``text`` as one line: runs of spaces, tabs and newlines made one space, other
    control characters escaped (:func:`escape_controls`), at most :data:`PART_CHARS`
    characters."""
    return _cut(escape_controls(" ".join(str(text)[: 2 * PART_CHARS].split())))


class PamidError(Exception):
    """Base class of every error pamid raises on purpose.

    Parameters
    ----------
    what : str
        What went wrong, quoting the offending value where there is one.
    where : str, optional
        Where: a file path, a config key path (``ga.population``), a column, a row.
    hint : str, optional
        How to fix it.
    """

    def __init__(self, what: str, where: str | None = None, hint: str | None = None):
        self.what = what
        self.where = where
        self.hint = hint
        super().__init__(self.one_line())

    def one_line(self) -> str:
        """The message as one line: ``where: what (hint)``. Whitespace in what and hint is one
        space; control characters anywhere (a newline in a path given as ``where``) are
        escaped, so a message never prints a second line."""
        text = one_line_text(self.what)
        if self.where:
            text = f"{_cut(escape_controls(str(self.where)[: 2 * PART_CHARS]))}: {text}"
        if self.hint:
            text = f"{text} ({one_line_text(self.hint)})"
        return text


class ConfigError(PamidError, ValueError):
    """The YAML experiment config is invalid (unknown key, wrong type, bad bounds...)."""


class LogError(PamidError, ValueError):
    """A measurement log cannot be read or fails a check (columns, units, time axis...)."""


class ModelError(PamidError, ValueError):
    """A model or parameter set is used wrongly (unknown parameter, wrong shape...)."""


class SimulationError(PamidError, RuntimeError):
    """A simulation was asked for something it cannot do (not a failed candidate)."""


class OptimizerError(PamidError, ValueError):
    """The genetic algorithm or the polish was configured or driven wrongly."""


class ComputeError(PamidError, RuntimeError):
    """The Dask cluster cannot be reached, started, or lost every worker."""


class CheckpointError(PamidError):
    """A checkpoint cannot be written, read, or does not belong to this config."""


class OutputError(PamidError, OSError):
    """An output file or directory cannot be written (exists, no permission...)."""


class Interrupted(PamidError):
    """A long run was interrupted (Ctrl-C, SIGTERM or SIGHUP); its last checkpoint says where
    to resume.

    Parameters
    ----------
    what, where, hint : str
        As for :class:`PamidError`.
    signum : int, optional
        The signal that stopped the run (default SIGINT, 2); the CLI exits with 128 + signum.
    """

    def __init__(self, what: str, where: str | None = None, hint: str | None = None, signum: int = 2):
        self.signum = int(signum)
        super().__init__(what, where, hint)


class PamidWarning(UserWarning):
    """Something looks wrong but the run can go on (e.g. a time column that looks like
    milliseconds declared as seconds); the CLI prints it as one ``warning:`` line."""
