"""The output folder of a command: what pamid may replace there, checked before the run.

An output folder (``--out``) is the user's; pamid owns only what it wrote there:

===================================  =====================================================
entry                                who owns it, and what pamid does with it
===================================  =====================================================
a result file listed in the set      pamid, while its content is what pamid wrote (its
record ``.pamid-set.json``           SHA-256 is in the record): a ``--force`` rerun of the
                                     same command replaces it, or removes it when the new
                                     set does not write it; another command's ``--force``
                                     replaces it only when it writes a file of that name,
                                     and keeps it otherwise
a result file changed since, or      the user: never replaced or removed; a rerun that
any file the record does not list    would write a file of that name is refused before it
                                     starts, naming it
``checkpoint/``                      pamid's checkpoints of a GA run (a real folder; a
                                     symbolic link there is refused before the run)
``.pamid.lock``, ``.pamid-set.json``,  pamid's bookkeeping
``.pamid-staging-PID/``
an input of the run (a log, the      never written: a run whose results would overwrite
parameter file) inside the folder    one of its own inputs is refused before it starts
===================================  =====================================================

Everything that can fail about the folder is checked before the search (:func:`run_folder`):
the path (its names' length, a file in the way), the state it holds (an interrupted or a
finished run), the files a rerun may not replace, the inputs inside it, that it can be
written, and a rough estimate of the free space needed. A refused folder is left as it was
(no lock file is created in it). Results are written by
:func:`pamid.io.writers.publish_set`: a staging folder inside the output folder and a
journal, so a kill leaves the old set or the new one (the next command finishes a set that
a kill interrupted while it was moved into place). The folder itself is never renamed or
replaced: a symbolic link to it, a mount point inside or at it, and a process working in it
are unaffected.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import json
import os
import shutil
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pamid.errors import CheckpointError, OutputError, PamidError
from pamid.io.writers import (
    LOCK_NAME,
    SET_NAME,
    STAGE_MARK,
    inputs_in,
    is_own_file,
    is_own_name,
    lock_folder,
    owned_files,
    read_set,
    refuse_if_held,
)

__all__ = [
    "OUTPUTS",
    "RunFolder",
    "run_folder",
    "folder_state",
    "own_set",
    "check_out_path",
    "config_inputs",
    "planned_outputs",
]

#: the names (shell patterns) each command may write into its output folder
OUTPUTS: dict[str, tuple[str, ...]] = {
    "identify": (
        "params.yaml",
        "metrics.json",
        "summary.md",
        "history.parquet",
        "traces.parquet",
        "convergence.png",
        "fit_*.png",
        "uncertainty.json",
        "correlation.png",
        "profiles.png",
    ),
    "simulate": (
        "params.yaml",
        "metrics.json",
        "summary.md",
        "traces.parquet",
        "simulated.csv",
        "simulated_*.csv",
        "fit_*.png",
        "uncertainty.json",
        "correlation.png",
        "profiles.png",
    ),
    "assess": ("uncertainty.json", "metrics.json", "summary.md", "correlation.png", "profiles.png"),
    "control": ("gains.yaml", "metrics.json", "summary.md", "traces.parquet", "control_*.png"),
    "tune-controller": (
        "gains.yaml",
        "metrics.json",
        "summary.md",
        "traces.parquet",
        "control_*.png",
        "history.parquet",
        "convergence.png",
    ),
    "reproduce": ("report.md", "report.html", "metrics.json", "*.png"),
}

#: free space asked for beyond twice the inputs' size (bytes)
_SPACE_MARGIN = 16 << 20


def _name_max(folder: Path) -> int:
    with contextlib.suppress(OSError, ValueError, AttributeError):
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    return 255


def _existing_ancestor(path: Path) -> Path:
    p = Path(os.path.abspath(path))
    while p != p.parent:
        try:
            if p.exists():
                break
        except OSError:  # a name too long, a loop of links: not a folder to write into
            pass
        p = p.parent
    return p


def check_out_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as an output folder's path, refused in one line where no folder can be there:
    an empty name, a NUL or a line break in it, a name longer than the file system allows, a
    file (or a dangling symbolic link) in the way, a path that cannot be examined.

    Raises
    ------
    OutputError
        As above.
    """
    out = Path(path)
    where = str(path)
    if not str(path).strip():
        raise OutputError("the output folder's name is empty", where="--out", hint="give a folder, e.g. --out results")
    if any(c in str(path) for c in ("\0", "\n", "\r")):
        raise OutputError(
            "the output folder's name holds a NUL or a line break",
            where=repr(str(path)),
            hint="give a folder name without control characters",
        )
    limit = _name_max(_existing_ancestor(out))
    long = [part for part in out.parts if len(os.fsencode(part)) > limit]
    if long:
        raise OutputError(
            f"a name in the output folder's path is {len(os.fsencode(long[0]))} bytes long, longer than the "
            f"{limit} the file system allows",
            where=where[:120] + ("..." if len(where) > 120 else ""),
            hint="give a shorter --out",
        )
    try:
        if out.is_symlink() and not out.exists():
            try:
                os.stat(out)
            except OSError as exc:
                if exc.errno == errno.ELOOP:
                    raise OutputError(
                        "the output folder is a loop of symbolic links",
                        where=where,
                        hint="point the link at a folder, or choose another --out",
                    ) from None
            raise OutputError(
                "the output folder is a symbolic link to nothing",
                where=where,
                hint="create the folder it points to, or choose another --out",
            )
        if out.exists() and not out.is_dir():
            raise OutputError("output path exists and is not a directory", where=where, hint="choose another --out")
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(
            f"cannot examine the output folder: {exc.strerror or exc}",
            where=where,
            hint="check the path and its permissions, or choose another --out",
        ) from None
    return out


def planned_outputs(command: str, cfg=None, logs: Iterable[str | os.PathLike[str]] = ()) -> tuple[str, ...]:
    """The names ``command`` will write for ``cfg``: its fixed names, and the plots named
    after the config's logs (``fit_<log>.png``, ``simulated_<log>.csv``: the experiments and
    validation logs, or the ``logs`` given on the command line) or scenarios
    (``control_<scenario>.png``). A user's file of another name is never in the way."""
    fixed = tuple(n for n in OUTPUTS.get(command, ()) if "*" not in n)
    if cfg is None or command not in ("identify", "simulate", "control", "tune-controller"):
        return OUTPUTS.get(command, ())
    if command in ("control", "tune-controller"):
        return fixed + tuple(f"control_{sc.name}.png" for sc in getattr(cfg, "scenarios", ()) or ())
    names = [e.name for key in ("experiments", "validation") for e in getattr(cfg, key, None) or ()]
    stems = [Path(p).stem for p in logs]
    names += stems + [f"{st}-{i + 1}" for i, st in enumerate(stems)]
    extra = [f"fit_{n}.png" for n in names]
    if command == "simulate":
        extra += [f"simulated_{n}.csv" for n in names]
    return fixed + tuple(extra)


def config_inputs(cfg, *extra: str | os.PathLike[str] | None) -> list[Path]:
    """The input files of a run of ``cfg``: the config file itself, its experiments' and
    validation logs, and ``extra`` (a parameter file, ``--log`` files; None is skipped)."""
    paths = [getattr(cfg, "source", None)]
    for key in ("experiments", "validation"):
        paths += [getattr(e, "log", None) for e in getattr(cfg, key, None) or ()]
    paths += list(extra)
    return [Path(p) for p in paths if isinstance(p, (str, os.PathLike))]


def folder_state(target: Path) -> tuple[str, int | None]:
    """What an output folder holds: ``("interrupted", generation)`` (a checkpoint that no
    result set was written after), ``("finished", generation)`` (a result set), or
    ``("other", None)``."""
    ckpt = target / "checkpoint" / "checkpoint.json"
    meta = None
    if ckpt.is_file():
        try:
            meta = json.loads(ckpt.read_text())
        except (OSError, ValueError, RecursionError):
            meta = {}
        meta = meta if isinstance(meta, dict) else {}
    gen = meta.get("generation") if meta else None
    gen = gen if isinstance(gen, int) and not isinstance(gen, bool) else None
    record = read_set(target)
    results = record is not None or any((target / n).exists() for n in ("params.yaml", "gains.yaml"))
    if meta is not None and (not results or record is None or record.get("checkpoint") != meta.get("npz")):
        return "interrupted", gen
    if results:
        return "finished", gen
    return "other", None


def own_set(target: Path, command: str) -> bool:
    """Whether ``target`` holds only a result set that ``command`` wrote (and pamid's
    bookkeeping), unchanged since: a new run of the command into its default folder
    replaces it without ``--force``."""
    record = read_set(target)
    if not record or record.get("command") != command:
        return False
    owned = owned_files(record)
    try:
        entries = list(target.iterdir())
    except OSError:
        return False
    return all(is_own_name(p.name) or is_own_file(p, owned.get(p.name)) for p in entries)


def _entries(target: Path) -> list[Path]:
    try:
        return sorted(target.iterdir())
    except OSError as exc:
        raise OutputError(
            f"cannot read the output folder: {exc.strerror or exc}",
            where=str(target),
            hint="check its permissions or choose another --out",
        ) from None


def _names(names: list[str]) -> str:
    shown = ", ".join(names[:3])
    return shown + (f" and {len(names) - 3} more" if len(names) > 3 else "")


def _matches(name: str, patterns: Iterable[str]) -> bool:
    return any(fnmatch.fnmatchcase(name, pat) for pat in patterns)


@dataclass
class RunFolder:
    """An output folder checked and locked for one command (see :func:`run_folder`).

    Attributes
    ----------
    path : Path
        The output folder (as given: a symbolic link stays one, and the results land in its
        target).
    checkpoint : Path
        Its checkpoint folder.
    command : str
        The command's name as the set record keeps it (``"identify"``, ...).
    inputs : tuple of Path
        The run's input files (never written).
    """

    path: Path
    checkpoint: Path
    command: str
    inputs: tuple[Path, ...] = field(default_factory=tuple)


def _check(
    target: Path,
    command: str,
    *,
    force: bool,
    inputs: tuple[Path, ...],
    fresh_state: bool,
    replace_own: bool,
    outputs: tuple[str, ...],
    locked: bool,
) -> bool:
    """The checks of :func:`run_folder` on the folder as it is now; returns whether an
    existing set may be replaced (``--force``, or the command's own set in its default
    folder). Creates nothing."""
    patterns = outputs or OUTPUTS.get(command, ())
    exists = target.is_dir()
    if exists:
        if not locked:
            refuse_if_held(target)
        for name in (SET_NAME, LOCK_NAME):
            p = target / name
            if (p.exists() or p.is_symlink()) and (p.is_symlink() or not p.is_file()):
                raise OutputError(
                    f"the output folder's {name} is not a plain file (pamid keeps its bookkeeping there)",
                    where=str(p),
                    hint="remove or rename it, or choose another --out",
                )
    if exists and replace_own and not force and own_set(target, command):
        force = True
    # an input that the results would overwrite: refused whatever --force says
    if exists:
        clash = sorted(n for n in inputs_in(target, inputs) if _matches(n, patterns) and os.path.lexists(target / n))
        if clash:
            raise OutputError(
                f"{_names(clash)}, an input of this run, is in the output folder where the results would overwrite it",
                where=str(target / clash[0]),
                hint="move the input elsewhere (and point the config or option at it), or choose another --out",
            )
    if exists and fresh_state:
        state, gen = folder_state(target)
        at = f" (checkpoint at generation {gen})" if gen is not None else ""
        if not force and state == "interrupted":
            raise PamidError(
                f"the output directory holds an interrupted run{at}",
                where=str(target),
                hint=f"continue it with --resume {target}, or pass --force to start afresh",
            )
        if not force and state == "finished":
            raise PamidError(
                "the output directory holds the results of a finished run",
                where=str(target),
                hint="choose another --out, pass --force to replace them, or continue the run with "
                f"--resume {target} and a larger --generations",
            )
    if exists:
        entries = _entries(target)
        if not force and any(not is_own_name(p.name) for p in entries):
            raise OutputError(
                "output directory exists and is not empty",
                where=str(target),
                hint="pass --force to replace pamid's earlier results in it (a user's own files are left alone), "
                "or choose another --out",
            )
        record = read_set(target)
        owned = owned_files(record)
        theirs = [
            p.name
            for p in entries
            if not is_own_name(p.name) and _matches(p.name, patterns) and not is_own_file(p, owned.get(p.name))
        ]
        if theirs:
            old = record is not None and not isinstance(record.get("owned"), dict)
            raise OutputError(
                f"{_names(theirs)} in the output folder {'is' if len(theirs) == 1 else 'are'} not pamid's to "
                "replace ("
                + (
                    "written by an older pamid, whose record keeps no checksums"
                    if old
                    else "no record says pamid wrote it, or it was changed since"
                )
                + ")",
                where=str(target),
                hint="--force replaces only pamid's own results: move those files away, or choose another --out",
            )
        ckpt = target / "checkpoint"
        if ckpt.is_symlink() or (ckpt.exists() and not ckpt.is_dir()):
            raise OutputError(
                "the output folder's checkpoint is a symbolic link or not a folder",
                where=str(ckpt),
                hint="pamid writes its checkpoints only into a real folder inside --out: remove or rename it, or "
                "choose another --out",
            )
        if not os.access(target, os.W_OK | os.X_OK):
            raise OutputError(
                "output directory is not writable",
                where=str(target),
                hint="check its permissions or choose another --out",
            )
    else:
        parent = _existing_ancestor(target)
        if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(
                f"cannot create the output directory: {parent} is not a writable folder",
                where=str(target),
                hint="check the path and its permissions or choose another --out",
            )
    _check_space(target, inputs)
    return force


def _pending(target: Path) -> bool:
    """Whether a killed run left a set half moved into place (a staging folder with its
    record): the lock's recovery must finish it before the folder is judged."""
    with contextlib.suppress(OSError):
        return any(
            is_own_name(p.name) and (p / SET_NAME).is_file() and (p / STAGE_MARK).is_file()
            for p in target.iterdir()
            if p.name.startswith(".pamid-staging-")
        )
    return False


def _parent_is(p: Path, here: Path) -> bool:
    with contextlib.suppress(OSError, ValueError):
        return p.resolve().parent == here
    return False


def _check_space(target: Path, inputs: tuple[Path, ...]) -> None:
    """Refuse a file system with less free space than twice the inputs' size and a margin:
    a rough lower bound of what the results take."""
    size = 0
    for p in inputs:
        with contextlib.suppress(OSError):
            size += p.stat().st_size
    need = 2 * size + _SPACE_MARGIN
    with contextlib.suppress(OSError):
        free = shutil.disk_usage(_existing_ancestor(target)).free
        if free < need:
            raise OutputError(
                f"only {free / 2**20:.1f} MiB free where the results go; they need about {need / 2**20:.0f} MiB",
                where=str(target),
                hint="free some space, or choose another --out",
            )


@contextlib.contextmanager
def run_folder(
    out_dir: str | os.PathLike[str] | None,
    default: str | os.PathLike[str] | None = None,
    *,
    command: str,
    force: bool = False,
    resume: str | os.PathLike[str] | None = None,
    inputs: Iterable[str | os.PathLike[str]] = (),
    outputs: Iterable[str] = (),
    fresh_state: bool = False,
    replace_own: bool = False,
) -> Iterator[RunFolder]:
    """The output folder of one command run, checked before the run and locked during it.

    Parameters
    ----------
    out_dir : path or None
        ``--out`` (None: ``default``).
    default : path, optional
        The config's folder for the command.
    command : str
        The command (``"identify"``, ``"simulate"``, ``"assess"``, ``"control"``,
        ``"tune-controller"``, ``"reproduce"``).
    force : bool
        ``--force``: replace pamid's earlier results in the folder (never a user's file).
    resume : path, optional
        ``--resume``: the folder of an interrupted run, to continue (checked as with
        ``force``: its results will replace pamid's own).
    inputs : paths
        The run's input files: never overwritten (a run that would is refused).
    outputs : names
        The names the run will write (:func:`planned_outputs`; default: the command's
        patterns in :data:`OUTPUTS`): a user's file of one of these names is in the way.
    fresh_state : bool
        Refuse (without ``force``) a folder that holds an interrupted or a finished GA run,
        saying how to resume or replace it.
    replace_own : bool
        The folder is the command's default one: a set the command itself wrote there is
        replaced without ``force``.

    Yields
    ------
    RunFolder

    Raises
    ------
    OutputError, CheckpointError, PamidError
        The folder cannot take the run (before anything is created in it), or another
        process holds it.
    """
    ins = tuple(Path(p) for p in inputs)
    label = f"pamid {command}"
    opts: dict[str, Any] = {"inputs": ins, "replace_own": replace_own, "outputs": tuple(outputs)}
    if resume is not None:
        if out_dir is not None and Path(out_dir).resolve() != Path(resume).resolve():
            raise PamidError(
                "--out and --resume name different folders",
                where="--resume",
                hint="a resumed run writes into the folder it resumes",
            )
        target = check_out_path(resume)
        if not target.is_dir():
            raise CheckpointError(
                "no checkpoint found: the folder does not exist",
                where=str(target),
                hint="pass the output directory of an interrupted run to --resume",
            )
        opts.update(force=True, fresh_state=False)
    else:
        if out_dir is None and default is None:
            raise OutputError("no output folder", where="--out", hint="give --out")
        target = check_out_path(out_dir if out_dir is not None else default)  # type: ignore[arg-type]
        opts.update(force=force, fresh_state=fresh_state)
    if not (target.is_dir() and _pending(target)):
        _check(target, command, locked=False, **opts)  # before the lock: a refused folder is left as it was
    base = _existing_ancestor(target)
    ok = False
    with lock_folder(target, label) as lock:  # finishes a set that a killed run left half moved
        try:
            _check(target, command, locked=True, **opts)  # again, now that no other pamid process can change it
            yield RunFolder(target, target / "checkpoint", command, ins)
            ok = True
        finally:
            if not ok:
                _remove_if_unused(target, base, lock)


def _remove_if_unused(target: Path, base: Path, lock) -> None:
    """Remove the folders a failed run created (from ``target`` up to ``base``, the folder that
    existed), where nothing but the lock file is in them: a run refused on its inputs or
    interrupted before its first checkpoint leaves no empty folder behind."""
    lock.release()  # removes the lock file it created
    p = Path(os.path.abspath(target))
    stop = Path(os.path.abspath(base))
    while p != stop and stop in p.parents:
        try:
            p.rmdir()  # only where empty
        except OSError:
            return
        p = p.parent
