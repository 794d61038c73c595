"""Atomic output files, result sets and the run folder's lock.

Every writer here writes to a temporary file in the target's own directory and
then :func:`os.replace` s it onto the target, so a reader (or a crash) never sees a
half-written file. Any :class:`OSError` becomes an :class:`~pamid.errors.OutputError`
that names the path.

A command's results are one set (:func:`publish_set`), written into a staging folder
*inside* the output folder and then moved into place file by file, under a journal: the
set's record (:data:`SET_NAME`) is written into the staging folder first, and from that
instant the set counts as written; a process killed during the moves leaves the journal
behind, and the next pamid command in the folder (:func:`recover`, run when it takes the
lock) finishes them. The output folder itself is never renamed, replaced or copied, so a
symbolic link to it, a mount point inside it or a process whose working directory it is
keep working, and nothing is written beside it. A file is replaced or removed only when
the set record says pamid wrote it and its content is still what pamid wrote (its SHA-256);
anything else in the folder is the user's and is never touched.
:func:`lock_folder` holds an OS-level lock (``fcntl.flock``) on ``.pamid.lock`` in the
output folder while a command writes there; a killed process releases it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import logging
import math
import os
import re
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
    "recover",
    "owned_files",
    "is_own_file",
    "set_conflicts",
    "is_own_name",
    "refuse_if_held",
    "file_digest",
    "LOCK_NAME",
    "SET_NAME",
    "STAGE_PREFIX",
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
#: the prefix of the staging folder inside an output folder (``.pamid-staging-PID``)
STAGE_PREFIX = ".pamid-staging-"
#: the marker file pamid writes first into each staging folder it makes
STAGE_MARK = ".pamid-stage"
_STAGE_NAME = re.compile(r"\.pamid-staging-\d+")
#: the largest set record read (bytes): a bigger one is not pamid's
_MAX_RECORD = 16 << 20
#: version of the :data:`SET_NAME` record written by this pamid
SET_VERSION = 2


def is_own_name(name: str) -> bool:
    """Whether ``name`` is one of pamid's bookkeeping entries of an output folder (the lock,
    the set record, a staging folder), never a result and never a user's file."""
    return name in (LOCK_NAME, SET_NAME) or _STAGE_NAME.fullmatch(name) is not None


class FolderLock:
    """An exclusive ``fcntl.flock`` on ``FOLDER/.pamid.lock``; see :func:`lock_folder`.

    Attributes
    ----------
    folder : Path
        The locked folder.
    """

    def __init__(self, folder: Path, fd: int | None, created: bool = False):
        self.folder = folder
        self._fd = fd
        self._created = created

    def release(self) -> None:
        """Release the lock: the lock file is removed where this lock created it (a folder is
        left as it was found), then closed."""
        if self._fd is not None:
            if self._created:
                with contextlib.suppress(OSError):
                    os.unlink(self.folder / LOCK_NAME)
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
    command are written into the file for the message of a refused second process, and the
    file is removed on release where this lock created it. Once the
    lock is held, a result set that a killed process left half moved into place is finished
    (:func:`recover`). Where ``fcntl`` does not exist (Windows) nothing is locked.

    Raises
    ------
    OutputError
        Another process holds the folder, or the folder or its lock file cannot be created.
    """
    out = Path(path)
    where = str(out)
    try:
        if out.exists() and not out.is_dir():
            raise OutputError("output path exists and is not a directory", where=where, hint="choose another --out")
        out.mkdir(parents=True, exist_ok=True)
    except OutputError:
        raise
    except OSError as exc:
        raise OutputError(
            f"cannot create the output directory: {_oserror_text(exc)}",
            where=where,
            hint="check the path and its permissions or choose another --out",
        ) from None
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        recover(out)
        return FolderLock(out, None)
    lock = out / LOCK_NAME
    for _ in range(20):  # a holder that removes the file as it releases it: open it afresh
        fd, created = _open_lock(lock, where)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            error = _held(fd, where)
            os.close(fd)
            raise error from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock, follow_symlinks=False).st_ino
        except OSError:
            same = False
        if same:
            break
        os.close(fd)  # locked a file its holder had removed: the lock is the new file's
    else:  # pragma: no cover - twenty holders in a row
        raise OutputError("cannot lock the folder", where=where, hint="retry, or give another --out")
    with contextlib.suppress(OSError):
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()}, {command}\n".encode(), 0)
    recover(out)
    return FolderLock(out, fd, created)


def _held(fd: int, where: str) -> OutputError:
    """The error of a folder whose lock (open as ``fd``) another process holds, naming it."""
    holder = ""
    with contextlib.suppress(OSError, ValueError):
        holder = os.pread(fd, 200, 0).decode("utf-8", "replace").strip()
    return OutputError(
        f"another pamid process is writing to this folder{f' ({holder})' if holder else ''}",
        where=where,
        hint="wait for it to finish, or give another --out",
    )


def refuse_if_held(folder: str | os.PathLike[str]) -> None:
    """Raise the error of :func:`lock_folder` where another process holds ``folder``'s lock;
    nothing is created (the lock file is opened only if it exists, and let go at once).

    Raises
    ------
    OutputError
        Another process holds the folder.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        return
    lock = Path(folder) / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return  # no lock file (or not one to open): nobody holds it
    try:
        if not _regular(lock):
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise _held(fd, str(folder)) from None
    finally:
        os.close(fd)


def _open_lock(lock: Path, where: str) -> tuple[int, bool]:
    """Open (or create) the lock file, never through a symbolic link; whether it was created."""
    flags = os.O_RDWR | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0)
    try:
        for _ in range(20):
            try:
                return os.open(lock, flags | os.O_CREAT | os.O_EXCL, 0o666 & ~_UMASK), True
            except FileExistsError:
                with contextlib.suppress(FileNotFoundError):  # removed meanwhile: create it
                    return os.open(lock, flags), False
        raise OSError(0, "the lock file keeps disappearing")
    except OSError as exc:
        raise OutputError(
            f"cannot create the lock file {LOCK_NAME}: {_oserror_text(exc)}",
            where=where,
            hint="check the folder's permissions (and that .pamid.lock is a plain file), or choose another --out",
        ) from None


def recover(folder: str | os.PathLike[str]) -> list[str]:
    """Finish or drop what a killed :func:`publish_set` left in ``folder``; call it under the
    folder's lock.

    A staging folder that holds its set record was killed while its files were moved into
    place: the moves are finished (the new set wins). One without the record was killed
    before the set was complete: it is removed (the old set stays). Returns the names of the
    staging folders handled.
    """
    import shutil

    out = Path(folder)
    done: list[str] = []
    try:
        stages = sorted(p for p in out.iterdir() if _STAGE_NAME.fullmatch(p.name))
    except OSError:
        return done
    for stage in stages:
        if stage.is_symlink() or not stage.is_dir() or not _regular(stage / STAGE_MARK):
            continue  # not a folder pamid made: left alone
        if (stage / SET_NAME).is_file():
            with contextlib.suppress(OSError, ValueError):
                _apply(out, stage)
                _log.info("finished writing the result set a stopped run left in %s", out)
        shutil.rmtree(stage, ignore_errors=True)
        done.append(stage.name)
    return done


def file_digest(path: str | os.PathLike[str]) -> str | None:
    """The SHA-256 of a regular file's content (hex), or None for anything else (a missing
    path, a folder, a symbolic link, an unreadable file)."""
    import hashlib

    p = Path(path)
    try:
        if p.is_symlink() or not p.is_file():
            return None
        h = hashlib.sha256()
        with open(p, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        return h.hexdigest()
    except OSError:
        return None


def _regular(path: Path) -> bool:
    """Whether ``path`` is a regular file itself (not a link, a folder, a FIFO or a device)."""
    import stat

    try:
        return stat.S_ISREG(os.lstat(path).st_mode)
    except OSError:
        return False


def read_set(folder: str | os.PathLike[str]) -> dict | None:
    """The :data:`SET_NAME` record of the result set in ``folder``, or None (no set, or an
    entry of that name that is not a regular file of at most 16 MiB: never pamid's)."""
    path = Path(folder) / SET_NAME
    try:
        if not _regular(path) or path.stat().st_size > _MAX_RECORD:
            return None
        data = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) else None


def _plain(name: object) -> bool:
    """Whether ``name`` is a plain entry name of a folder (no separator, not ``.``/``..``, no
    NUL): the only names a set record may list, whoever wrote the record."""
    return (
        isinstance(name, str)
        and name not in ("", ".", "..")
        and "/" not in name
        and "\\" not in name
        and "\0" not in name
        and (os.altsep is None or os.altsep not in name)
    )


def owned_files(record: dict | None) -> dict[str, dict]:
    """The files of an output folder that pamid wrote, from its set record: name ->
    ``{"command": ..., "sha256": ...}`` (no ``sha256`` in a record of an older pamid, whose
    files are taken as written)."""
    if not record:
        return {}
    owned = record.get("owned")
    if isinstance(owned, dict):
        return {k: v for k, v in owned.items() if _plain(k) and isinstance(v, dict)}
    files = record.get("files")
    command = str(record.get("command", ""))
    return {n: {"command": command} for n in files if _plain(n)} if isinstance(files, list) else {}


def is_own_file(path: Path, entry: dict | None) -> bool:
    """Whether ``path`` is still the file pamid wrote (its set record's ``entry``): a regular
    file whose SHA-256 is the recorded one. A file changed since, a link, a folder, and a
    file whose record has no SHA-256 (a folder written by a pamid of before 2026-12-25, or a
    record not written by pamid) are not."""
    digest = entry.get("sha256") if entry is not None else None
    if not isinstance(digest, str) or not _regular(path):
        return False
    return file_digest(path) == digest


def _apply(out: Path, stage: Path) -> None:
    """Move a committed staging folder's files into ``out`` in a fixed order (sorted names),
    remove the stale files its record lists, then move the record itself: idempotent, so a
    kill at any point is finished by running it again."""
    record = json.loads((stage / SET_NAME).read_text())
    if not isinstance(record, dict):
        raise ValueError("a set record that is not a mapping")
    files, remove = record.get("files"), record.get("remove")
    before = owned_files(read_set(out))  # the old set's record: it is moved last
    for name in sorted(n for n in (files if isinstance(files, list) else []) if _plain(n)):
        src, dst = stage / name, out / name
        if not src.is_file() or src.is_symlink():  # only the files pamid staged there
            continue
        if (dst.exists() or dst.is_symlink()) and not is_own_file(dst, before.get(name)):
            _log.warning("not replacing %s: it is not a file pamid wrote", dst)
            continue
        os.replace(src, dst)
    for entry in remove if isinstance(remove, list) else []:
        if not (isinstance(entry, list) and len(entry) == 2 and _plain(entry[0])):
            continue
        p = out / entry[0]
        if file_digest(p) == entry[1]:  # still the very file pamid wrote
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
    os.replace(stage / SET_NAME, out / SET_NAME)
    _fsync_dir(out)


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def set_conflicts(folder: str | os.PathLike[str], names, inputs=()) -> list[str]:
    """The entries of ``folder`` among ``names`` that a new set may not replace: anything
    pamid did not write, a file changed since pamid wrote it, and the command's own inputs
    (``inputs``: paths)."""
    out = Path(folder)
    owned = owned_files(read_set(out))
    inside = inputs_in(out, inputs)
    bad = []
    for name in names:
        p = out / name
        if not (p.exists() or p.is_symlink()):
            continue
        if name in inside or not is_own_file(p, owned.get(name)):
            bad.append(name)
    return bad


def inputs_in(out: Path, inputs) -> set[str]:
    """The names of the ``inputs`` (paths) that are entries of the folder ``out`` itself."""
    names: set[str] = set()
    try:
        here = out.resolve()
    except OSError:
        return names
    for p in inputs:
        with contextlib.suppress(OSError, ValueError, TypeError):
            q = Path(p)
            if q.parent.resolve() == here:  # the path as given (a link in the folder)
                names.add(q.name)
            r = q.resolve()
            if r.parent == here:  # the file it is (a link from elsewhere into the folder)
                names.add(r.name)
    return names


def publish_set(folder: str | os.PathLike[str], write: Callable[[Path], Any], *, command: str = "", inputs=()) -> Path:
    """Write a command's results into ``folder`` as one set.

    ``write(stage)`` writes the files into a fresh staging folder ``FOLDER/.pamid-staging-PID``.
    The set's record (:data:`SET_NAME`: the command, its files with their SHA-256, the files
    of other commands' sets kept beside them, the stale files to remove) is then written into
    the staging folder, and the files are moved into ``folder`` one by one (sorted), the stale
    files of the previous set of the same command removed, and the record moved last; SIGINT,
    SIGTERM and SIGHUP are held meanwhile. A process killed during the moves leaves the
    record in the staging folder, and :func:`recover` finishes them; one killed or
    interrupted before leaves the old set (an interrupt removes the staging folder and is
    raised).

    Only files that pamid wrote and that are unchanged since are replaced or removed, and
    never one of the command's ``inputs`` (paths); a user's file, a changed result file, a
    link or a folder of the same name as a new result is a conflict: nothing is replaced,
    the new set is left complete in a visible folder ``FOLDER/pamid-results-TIME`` and the
    error names both. Returns ``folder``.

    Raises
    ------
    OutputError
        A file cannot be written (the old set is left in place), or a conflict as above.
    """
    import shutil

    from pamid.interrupts import held

    out = Path(folder)
    where = str(out)
    stage = out / f"{STAGE_PREFIX}{os.getpid()}"
    try:
        out.mkdir(parents=True, exist_ok=True)
        if stage.is_dir() and not stage.is_symlink() and _regular(stage / STAGE_MARK):
            shutil.rmtree(stage)  # this process id's own, from a killed run
        stage.mkdir()
        write_text(stage / STAGE_MARK, f"pid {os.getpid()}\n")
    except OSError as exc:
        raise OutputError(
            f"cannot create the folder for the results: {_oserror_text(exc)}",
            where=where,
            hint="check that the output folder is writable, or choose another --out",
        ) from None
    committed = False
    try:
        write(stage)
        files = sorted(p.name for p in stage.iterdir() if p.name != STAGE_MARK)
        previous = read_set(out)
        owned = owned_files(previous)
        inside = inputs_in(out, inputs)
        conflicts = set_conflicts(out, files, inputs)
        if conflicts:
            kept = out / f"pamid-results-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
            write_json(stage / SET_NAME, _record(command, stage, files, {}, []))
            (stage / STAGE_MARK).unlink()
            os.replace(stage, kept)
            committed = True
            shown = ", ".join(conflicts[:3]) + (f" and {len(conflicts) - 3} more" if len(conflicts) > 3 else "")
            raise OutputError(
                f"{shown} in the output folder is not pamid's to replace (a user's file, a file changed since "
                f"pamid wrote it, or an input of this run); the results were written to {kept.name}/ inside it",
                where=where,
                hint="move or rename those files and the results into place, or choose another --out",
            )
        remove = sorted(
            n
            for n, e in owned.items()
            if n not in files and e.get("command") == command and n not in inside and is_own_file(out / n, e)
        )
        kept_files = {n: e for n, e in owned.items() if n not in files and n not in remove and is_own_file(out / n, e)}
        digests = [[n, owned[n]["sha256"]] for n in remove]
        record = _record(command, stage, files, kept_files, digests, checkpoint=out / "checkpoint")
        with held():
            write_json(stage / SET_NAME, record)  # the commit point: from here on the new set wins
            committed = True
            _apply(out, stage)
            shutil.rmtree(stage, ignore_errors=True)
    except BaseException as exc:
        if not committed:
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


def _record(command: str, stage: Path, files: list[str], kept: dict, remove: list, checkpoint=None) -> dict:
    """The set record of a staged set (see :func:`publish_set`)."""
    owned = {n: {"command": command, "sha256": file_digest(stage / n)} for n in files}
    owned.update({n: kept[n] for n in sorted(kept)})
    record: dict[str, Any] = {
        "version": SET_VERSION,
        "command": command,
        "files": files,
        "written": _dt.datetime.now().isoformat(timespec="seconds"),
        "owned": owned,
        "remove": remove,
    }
    if checkpoint is not None:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            record["checkpoint"] = json.loads((Path(checkpoint) / "checkpoint.json").read_text()).get("npz")
    return record


def prepare_output_dir(path: str | os.PathLike[str], force: bool = False) -> Path:
    """Create the output directory ``path`` and return it.

    An existing empty directory (or one that holds only pamid's bookkeeping,
    :func:`is_own_name`) is used as it is. An existing non-empty directory is refused unless
    ``force`` is true; with ``force`` it is kept as it is (what may be replaced in it is
    :func:`publish_set`'s to decide).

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
            non_empty = any(not is_own_name(p.name) for p in out.iterdir())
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
    return _atomic(target, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi))
