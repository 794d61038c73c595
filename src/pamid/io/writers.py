"""Atomic output files, result sets and the run folder's lock.

Every writer here writes to a temporary file in the target's own directory and
then :func:`os.replace` s it onto the target, so a reader (or a crash) never sees a
half-written file. Any :class:`OSError` becomes an :class:`~pamid.errors.OutputError`
that names the path.

A command's results are one set (:func:`publish_set`): written into a fresh sibling
folder, then put in place with one atomic exchange of the two folders, so that a reader
sees the old set or the new one, never a mix, whenever the process is killed.
:func:`lock_folder` holds an OS-level lock (``fcntl.flock``) on ``.pamid.lock`` in the
output folder while a command writes there; a killed process releases it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import glob
import json
import logging
import math
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path, PurePath
from typing import IO, Any

import numpy as np

from pamid.errors import OutputError

__all__ = [
    "prepare_output_dir",
    "lock_folder",
    "FolderLock",
    "publish_set",
    "read_set",
    "LOCK_NAME",
    "SET_NAME",
    "atomic_open",
    "write_text",
    "write_bytes",
    "write_json",
    "write_yaml",
    "write_parquet",
    "save_figure",
    "to_builtin",
]

_log = logging.getLogger(__name__)

# the process umask, so that atomically written files get the usual 0o666 & ~umask
# mode (tempfile creates them 0o600)
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def _oserror_text(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


#: the lock file in an output folder (held with fcntl.flock while a command writes there)
LOCK_NAME = ".pamid.lock"
#: the list of a result set's files, written with the set
SET_NAME = ".pamid-set.json"
_OWN = frozenset({LOCK_NAME})
_STAGE = ".pamid-new-"
_OLD = ".pamid-old-"


class FolderLock:
    """An exclusive ``fcntl.flock`` on ``FOLDER/.pamid.lock``; see :func:`lock_folder`.

    Attributes
    ----------
    folder : Path
        The locked folder.
    """

    def __init__(self, folder: Path, fd: int | None):
        self.folder = folder
        self._fd = fd

    def release(self) -> None:
        """Release the lock (closing the file; the file itself stays)."""
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def lock_folder(path: str | os.PathLike[str], command: str = "pamid") -> FolderLock:
    """Create the folder ``path`` if needed and lock it for this process.

    The lock is an exclusive, non-blocking ``fcntl.flock`` on ``path/.pamid.lock``: the
    operating system releases it when the process ends, however it ends (a SIGKILL
    included), so a stale lock file never blocks a later run. The holder's process id and
    command are written into the file for the message of a refused second process. Once the
    lock is held, what a killed process left beside the folder (the sibling folders of
    :func:`publish_set`) is tidied up. Where ``fcntl`` does not exist (Windows) nothing is
    locked.

    Raises
    ------
    OutputError
        Another process holds the folder, or the folder or its lock file cannot be created.
    """
    out = Path(path)
    where = str(out)
    if out.exists() and not out.is_dir():
        raise OutputError("output path exists and is not a directory", where=where, hint="choose another --out")
    if not out.exists():  # a kill between the two renames of publish_set's fallback: put the old set back
        with contextlib.suppress(OSError):
            for p in sorted(out.parent.glob(f".{glob.escape(out.name)}{_OLD}*")):
                os.replace(p, out)
                break
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create the output directory: {_oserror_text(exc)}",
            where=where,
            hint="check the path and its permissions or choose another --out",
        ) from None
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return FolderLock(out, None)
    lock = out / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o666 & ~_UMASK)
    except OSError as exc:
        raise OutputError(
            f"cannot create the lock file {LOCK_NAME}: {_oserror_text(exc)}",
            where=where,
            hint="check the folder's permissions or choose another --out",
        ) from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        holder = ""
        with contextlib.suppress(OSError, ValueError):
            holder = os.read(fd, 200).decode("utf-8", "replace").strip()
        os.close(fd)
        raise OutputError(
            f"another pamid process is writing to this folder{f' ({holder})' if holder else ''}",
            where=where,
            hint="wait for it to finish, or give another --out",
        ) from None
    with contextlib.suppress(OSError):
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}, {command}\n".encode(), 0)
    _tidy(out)
    return FolderLock(out, fd)


def _tidy(out: Path) -> None:
    """Under the lock: remove the sibling folders a killed :func:`publish_set` left (a new set
    not yet in place, or an old one not yet removed)."""
    import shutil

    parent = out.parent
    with contextlib.suppress(OSError):
        for p in parent.iterdir():
            name = p.name
            if not name.startswith(f".{out.name}{_STAGE}") and not name.startswith(f".{out.name}{_OLD}"):
                continue
            shutil.rmtree(p, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap the folders ``a`` and ``b`` atomically (Linux ``renameat2(RENAME_EXCHANGE)``);
    False where the system cannot."""
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    at_fdcwd, rename_exchange = -100, 2
    if fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    errno = ctypes.get_errno()
    if errno in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: the file system cannot
        return False
    raise OSError(errno, os.strerror(errno), str(b))


def _link_tree(src: Path, dst: Path) -> None:
    """``dst`` as a copy of ``src`` made of hard links (a plain copy where links fail)."""
    import shutil

    def link(s: str, d: str) -> None:
        try:
            os.link(s, d)
        except OSError:
            shutil.copy2(s, d)

    if src.is_dir() and not src.is_symlink():
        shutil.copytree(src, dst, copy_function=link, symlinks=True)
    elif src.is_symlink():
        os.symlink(os.readlink(src), dst)
    else:
        link(str(src), str(dst))


def read_set(folder: str | os.PathLike[str]) -> dict | None:
    """The :data:`SET_NAME` record of the result set in ``folder``, or None (no set, or one
    written by an older pamid)."""
    try:
        data = json.loads((Path(folder) / SET_NAME).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def publish_set(folder: str | os.PathLike[str], write: Callable[[Path], Any], *, command: str = "") -> Path:
    """Write a command's results into ``folder`` as one set.

    ``write(stage)`` writes the files into a fresh sibling folder ``.NAME.pamid-new-PID``.
    Everything else in ``folder`` that the previous set did not write (the ``checkpoint``
    folder, the lock file, a user's own files) is carried into the new folder as hard links;
    the previous set's files that the new set does not write are left out. The list of the
    set's files goes into ``.pamid-set.json``. The two folders are then exchanged with one
    atomic rename (Linux ``renameat2``; elsewhere two renames, and a kill between them
    leaves the old set in the hidden sibling) and the old one is removed; SIGINT, SIGTERM
    and SIGHUP are held meanwhile. A reader of ``folder`` sees the old set or the new one,
    never a mix; a process killed or interrupted before the exchange leaves the old set (an
    interrupt removes the new folder and is raised). Returns ``folder``.

    Raises
    ------
    OutputError
        A file cannot be written (the old set is left in place).
    """
    import shutil

    from pamid.interrupts import held

    out = Path(folder)
    where = str(out)
    stage = out.parent / f".{out.name}{_STAGE}{os.getpid()}"
    old = out.parent / f".{out.name}{_OLD}{os.getpid()}"
    try:
        shutil.rmtree(stage, ignore_errors=True)
        stage.mkdir()
    except OSError as exc:
        raise OutputError(
            f"cannot create the folder for the results: {_oserror_text(exc)}",
            where=where,
            hint="check that the folder's parent is writable, or choose another --out",
        ) from None
    try:
        write(stage)
        files = sorted(p.name for p in stage.iterdir())
        previous = read_set(out)
        written_before = set(previous.get("files", [])) if previous else set()
        try:
            existing = sorted(p.name for p in out.iterdir())
        except FileNotFoundError:
            existing = []
        for name in existing:
            if name in files or name in written_before or name == SET_NAME:
                continue
            _link_tree(out / name, stage / name)
        record = {"command": command, "files": files, "written": _dt.datetime.now().isoformat(timespec="seconds")}
        with contextlib.suppress(OSError, ValueError, AttributeError):
            record["checkpoint"] = json.loads((stage / "checkpoint" / "checkpoint.json").read_text()).get("npz")
        write_json(stage / SET_NAME, record)
        with held():
            if not out.exists():
                os.replace(stage, out)
            elif _exchange(stage, out):
                shutil.rmtree(stage, ignore_errors=True)  # now the old set
            else:
                os.replace(out, old)
                os.replace(stage, out)
                shutil.rmtree(old, ignore_errors=True)
    except BaseException as exc:
        shutil.rmtree(stage, ignore_errors=True)
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(
                f"cannot write the results: {_oserror_text(exc)}",
                where=where,
                hint="check free disk space and permissions, or choose another --out",
            ) from None
        raise
    _log.info("results written: %d files in %s", len(files), out)
    _log.debug("files of the set in %s: %s", out, ", ".join(files))
    return out


def prepare_output_dir(path: str | os.PathLike[str], force: bool = False) -> Path:
    """Create the output directory ``path`` and return it.

    An existing empty directory (or one that holds only pamid's :data:`LOCK_NAME`) is used
    as it is. An existing non-empty directory
    is refused unless ``force`` is true; with ``force`` it is kept and the files
    written into it replace the old ones (other files are left alone).

    Raises
    ------
    OutputError
        The path is a file, the directory is not empty (and not ``force``), or it
        cannot be created.
    """
    out = Path(path)
    where = str(out)
    if out.exists() and not out.is_dir():
        raise OutputError("output path exists and is not a directory", where=where, hint="choose another --out")
    if out.is_dir():
        try:
            non_empty = any(p.name not in _OWN for p in out.iterdir())
        except OSError as exc:
            raise OutputError(
                f"cannot read the output directory: {_oserror_text(exc)}",
                where=where,
                hint="check its permissions or choose another --out",
            ) from None
        if non_empty and not force:
            raise OutputError(
                "output directory exists and is not empty",
                where=where,
                hint="pass --force to write into it (files are overwritten) or choose another --out",
            )
        if not os.access(out, os.W_OK | os.X_OK):
            raise OutputError(
                "output directory is not writable", where=where, hint="check its permissions or choose another --out"
            )
        return out
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"cannot create the output directory: {_oserror_text(exc)}",
            where=where,
            hint="check the path and its permissions or choose another --out",
        ) from None
    return out


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "wb", encoding: str | None = None) -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on success it replaces ``path``.

    On any exception the temporary file is removed and ``path`` is untouched;
    an :class:`OSError` is re-raised as :class:`OutputError` naming ``path``.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    where = str(target)
    if target.is_dir():
        raise OutputError(
            "cannot write the file: a directory of that name exists",
            where=where,
            hint="remove the directory or choose another --out",
        )
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise OutputError(
            f"cannot write the file: {_oserror_text(exc)}",
            where=where,
            hint="check that the directory exists and is writable, or choose another --out",
        ) from None
    tmp = Path(tmp_name)
    try:
        if "b" in mode:
            fh: IO[Any] = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", encoding=encoding or "utf-8", newline="")
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, OutputError):
            raise OutputError(
                f"cannot write the file: {_oserror_text(exc)}",
                where=where,
                hint="check free disk space and permissions, or choose another --out",
            ) from None
        raise


def _atomic(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> Path:
    with atomic_open(path, "wb") as fh:
        write(fh)
    return Path(path)


def write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path."""
    return _atomic(path, lambda fh: fh.write(data))


def write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8, newlines as given); return the path."""
    return write_bytes(path, text.encode(encoding))


def to_builtin(obj: Any, *, keep_nonfinite: bool = False) -> Any:
    """``obj`` as plain Python (dict, list, str, int, float, bool, None).

    Converts numpy scalars and arrays, tuples and sets, paths, dates, dataclasses
    and pydantic models; non-finite floats become ``None`` (JSON ``null``) unless
    ``keep_nonfinite``. Raises ``TypeError`` for anything else.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if (math.isfinite(f) or keep_nonfinite) else None
    if isinstance(obj, np.ndarray):
        if not obj.ndim:
            return to_builtin(obj.item(), keep_nonfinite=keep_nonfinite)
        return [to_builtin(x, keep_nonfinite=keep_nonfinite) for x in obj.tolist()]
    if isinstance(obj, np.generic):
        return to_builtin(obj.item(), keep_nonfinite=keep_nonfinite)
    if isinstance(obj, Mapping):
        return {_key(k): to_builtin(v, keep_nonfinite=keep_nonfinite) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_builtin(x, keep_nonfinite=keep_nonfinite) for x in obj]
    if isinstance(obj, (set, frozenset)):
        items = [to_builtin(x, keep_nonfinite=keep_nonfinite) for x in obj]
        try:
            return sorted(items)
        except TypeError:
            return items
    if isinstance(obj, PurePath):
        return str(obj)
    if isinstance(obj, (_dt.datetime, _dt.date, _dt.time)):
        return obj.isoformat()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: to_builtin(getattr(obj, f.name), keep_nonfinite=keep_nonfinite) for f in dataclasses.fields(obj)
        }
    if hasattr(obj, "model_dump") and callable(obj.model_dump):
        return to_builtin(obj.model_dump(), keep_nonfinite=keep_nonfinite)
    if hasattr(obj, "to_dict") and callable(obj.to_dict):  # pandas Series/DataFrame
        return to_builtin(obj.to_dict(), keep_nonfinite=keep_nonfinite)
    raise TypeError(f"cannot write an object of type {type(obj).__name__} ({obj!r:.80}) as JSON/YAML")


def _key(k: Any) -> str | int | float | bool | None:
    if isinstance(k, (str, bool)) or k is None:
        return k
    if isinstance(k, (int, np.integer)):
        return int(k)
    if isinstance(k, (float, np.floating)):
        return float(k)
    return str(k)


def write_json(path: str | os.PathLike[str], obj: Any, indent: int = 2) -> Path:
    """Write ``obj`` as JSON (indent 2, a trailing newline) atomically.

    numpy scalars/arrays become numbers/lists; NaN and infinities become ``null``.
    """
    text = json.dumps(to_builtin(obj), indent=indent, allow_nan=False, ensure_ascii=False)
    return write_text(path, text + "\n")


def write_yaml(path: str | os.PathLike[str], obj: Any) -> Path:
    """Write ``obj`` as YAML (``yaml.safe_dump``, keys in their given order) atomically.

    numpy values are converted; NaN and infinities are written as ``.nan``/``.inf``.
    """
    import yaml

    text = yaml.safe_dump(
        to_builtin(obj, keep_nonfinite=True), sort_keys=False, allow_unicode=True, default_flow_style=False
    )
    return write_text(path, text)


def write_parquet(path: str | os.PathLike[str], df: Any, index: bool = False) -> Path:
    """Write a pandas DataFrame to Parquet atomically (without the index by default)."""
    return _atomic(path, lambda fh: df.to_parquet(fh, index=index))


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Save a matplotlib figure atomically; the format follows the suffix (.png, .pdf, .svg)."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    return _atomic(target, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi, bbox_inches="tight"))
