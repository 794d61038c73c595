"""Checkpoints of a GA run: the state and the random generator, never pickled.

A checkpoint is two files in one folder, each written atomically (temporary file, then
rename): ``checkpoint-GGGGGG-HASH.npz`` holds the arrays (population, fitness, best genome,
history columns) and ``checkpoint.json`` the scalars, the generator's state, a fingerprint
of the run's settings, and the name and SHA-256 of its npz. A new npz gets a new name and
the json is replaced last, so the json always names a complete npz: a run killed at any
instant (even between the two writes) leaves the previous checkpoint or the new one, never
a mix. Older npz files are removed once the new json is in place. Loading refuses a checkpoint whose fingerprint
differs from the run's (another config), with a message that says so.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import re
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pamid.errors import CheckpointError, shown
from pamid.ga.engine import HISTORY_KEYS, GAState
from pamid.interrupts import held
from pamid.io.files import special_kind

__all__ = [
    "save_checkpoint",
    "load_checkpoint",
    "fingerprint",
    "CHECKPOINT_FORMAT",
    "NPZ_NAME",
    "RESUMABLE",
    "save_island_checkpoint",
    "load_island_checkpoint",
    "checkpoint_kind",
    "GA_RESUMABLE",
    "fingerprint_settings",
    "save_cma_checkpoint",
    "load_cma_checkpoint",
]

#: 2: the fingerprint hashes every setting the run uses (format 1 left out settings at their
#: defaults that pamid had added since the format began)
CHECKPOINT_FORMAT = 2
_JSON = "checkpoint.json"

_log = logging.getLogger(__name__)


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_checkpoint(
    folder: str | os.PathLike,
    state: GAState,
    rng: np.random.Generator | Mapping[str, Any],
    fingerprint: str,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``state`` and ``rng``'s state to ``folder`` (created); returns the folder.

    Ctrl-C, SIGTERM and SIGHUP during the write are held until the checkpoint is complete,
    then raised (:func:`pamid.interrupts.held`): a checkpoint is never abandoned halfway, and
    an interrupt cannot land inside numpy's zip writer.

    Parameters
    ----------
    folder : path
        Where the two files go.
    state : GAState
        The state after a completed generation.
    rng : numpy.random.Generator or dict
        The run's generator, or a snapshot of its ``bit_generator.state`` taken when
        ``state`` was complete (after an interrupted generation the live generator has
        moved on); saved as plain JSON.
    fingerprint : str
        Identifies the settings the run depends on (e.g. a hash of the config).
    extra : dict, optional
        JSON-serialisable data to keep alongside (e.g. the command).
    """
    out = Path(folder)
    with held():
        return _save(out, state, rng, fingerprint, extra)


def _save(
    out: Path,
    state: GAState,
    rng: np.random.Generator | Mapping[str, Any],
    fingerprint: str,
    extra: dict[str, Any] | None,
) -> Path:
    arrays = {"population": state.population, "fitness": state.fitness, "best_x": state.best_x}
    arrays.update({f"history_{k}": np.asarray(state.history[k], dtype=float) for k in HISTORY_KEYS})
    meta = {
        "generation": int(state.generation),
        "best_fitness": float(state.best_fitness),
        "evaluations": int(state.evaluations),
        "stall": int(state.stall),
        "elapsed_s": float(state.elapsed_s),
        "rng": {"state": rng.bit_generator.state if isinstance(rng, np.random.Generator) else rng},
    }
    return _save_blob(out, arrays, meta, fingerprint, state.generation, extra, kind=None)


#: the name of a checkpoint's npz (a plain file name in the checkpoint folder)
NPZ_NAME = re.compile(r"checkpoint-\d{6,}-[0-9a-f]{12}\.npz")
#: the scalars of checkpoint.json and their types
_SCALARS = {
    "fingerprint": str,
    "npz_sha256": str,
    "generation": int,
    "best_fitness": float,
    "evaluations": int,
    "stall": int,
    "elapsed_s": float,
}


def _damaged(what: str, where: Path) -> CheckpointError:
    return CheckpointError(
        f"damaged checkpoint: {what}",
        where=str(where),
        hint="start afresh with --force, or restore the checkpoint folder from a backup",
    )


def _check_meta(meta: dict, jpath: Path) -> None:
    """Refuse a one-population checkpoint.json whose scalars or generator state are not what
    :func:`save_checkpoint` writes (the common checks are :func:`_read_meta`'s)."""
    for key, kind in _SCALARS.items():
        v = meta.get(key)
        ok = (isinstance(v, kind) and not isinstance(v, bool)) or (
            kind is float and isinstance(v, int) and not isinstance(v, bool)
        )
        if not ok:
            expected = "a number" if kind is float else "an integer" if kind is int else "a string"
            raise _damaged(f"{key!r} is {shown(v)}, not {expected}" if key in meta else f"no {key!r}", jpath)
        if kind is int and isinstance(v, int) and v < 0:
            raise _damaged(f"{key!r} is {v}, below 0", jpath)
    rng = meta.get("rng")
    state = rng.get("state") if isinstance(rng, dict) else None
    if not isinstance(state, dict):
        raise _damaged("no generator state ('rng': {'state': ...})", jpath)
    try:  # the state of the generator the runs use (numpy.random.default_rng: PCG64)
        bg: np.random.BitGenerator = np.random.PCG64()
        bg.state = state
    except (TypeError, ValueError, KeyError, OverflowError) as exc:
        raise _damaged(
            f"the generator state is not a PCG64 state ({' '.join(str(exc).split()) or type(exc).__name__})", jpath
        ) from None


def _arrays(blob: bytes, src: Path, name: str) -> dict[str, np.ndarray]:
    """The npz's arrays, checked: every one present, numeric, and of consistent shapes."""
    wanted = ["population", "fitness", "best_x"] + [f"history_{k}" for k in HISTORY_KEYS]
    where = src / name
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as z:
            missing = [k for k in wanted if k not in z.files]
            if missing:
                raise _damaged(f"the npz has no array {missing[0]!r}", where)
            arrays = {k: z[k] for k in wanted}
    except CheckpointError:
        raise
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        # an object array (refused: nothing is unpickled), or a file that is no npz
        raise _damaged(f"the npz cannot be read: {' '.join(str(exc).split()) or type(exc).__name__}", where) from None
    for k, a in arrays.items():
        if a.dtype.kind not in "fiu" or a.dtype.kind == "b":
            raise _damaged(f"array {k!r} holds {a.dtype}, not numbers", where)
    pop, fit, best = arrays["population"], arrays["fitness"], arrays["best_x"]
    if pop.ndim != 2 or fit.shape != (pop.shape[0],) or best.shape != (pop.shape[1],):
        raise _damaged(
            f"arrays of inconsistent shapes: population {pop.shape}, fitness {fit.shape}, best_x {best.shape}", where
        )
    if not (np.isfinite(pop).all() and (pop >= 0).all() and (pop <= 1).all()):
        raise _damaged("the population holds genomes outside [0, 1] or non-finite values", where)
    lengths = {arrays[f"history_{k}"].shape for k in HISTORY_KEYS}
    if len(lengths) != 1 or len(next(iter(lengths))) != 1:
        raise _damaged(f"history arrays of shapes {sorted(lengths)}, not one common length", where)
    return arrays


def load_checkpoint(
    folder: str | os.PathLike, fingerprint: str | None = None, settings: Mapping[str, Any] | None = None
) -> tuple[GAState, dict, dict]:
    """Read a checkpoint; returns ``(state, rng_state, meta)``.

    ``rng_state`` is the ``bit_generator.state`` dict to restore. With ``fingerprint``
    given, a checkpoint of other settings is refused (CheckpointError); with the run's
    ``settings`` (:func:`fingerprint_settings`) too, the message names the settings that
    differ from those the checkpoint keeps. A checkpoint reads
    only its own files: its json must name an npz in the same folder, by the pattern
    :data:`NPZ_NAME`; anything damaged (a json that is not what :func:`save_checkpoint`
    writes, a missing or non-numeric array) is a CheckpointError.
    """
    src = Path(folder)
    meta, blob = _read_meta(src, "ga")
    _check_meta(meta, src / _JSON)
    _check_identity(meta, fingerprint, settings, src)
    z = _arrays(blob, src, meta["npz"])
    hist = {k: z[f"history_{k}"].astype(float).tolist() for k in HISTORY_KEYS}
    for k in ("generation", "evaluations"):
        hist[k] = [int(v) for v in hist[k]]
    state = GAState(
        generation=int(meta["generation"]),
        population=z["population"].copy(),
        fitness=z["fitness"].copy(),
        best_x=z["best_x"].copy(),
        best_fitness=float(meta["best_fitness"]),
        evaluations=int(meta["evaluations"]),
        stall=int(meta["stall"]),
        elapsed_s=float(meta["elapsed_s"]),
        history=hist,
    )
    _log.info("checkpoint at generation %d read: %s", state.generation, src / meta["npz"])
    return state, meta["rng"]["state"], meta


#: settings that may change between a run and its resumption (termination and output only)
RESUMABLE = frozenset({"output_dir", "source", "compute"})
#: GA settings that may change between a run and its resumption
GA_RESUMABLE = frozenset(
    {"generations", "stall_generations", "stall_tol", "target_fitness", "max_time_s", "checkpoint_every"}
)


#: the ``ga`` settings that ``method: cma-es`` does not use
CMA_UNUSED = ("population", "pc", "pm", "elite", "tournament", "cutoff_quantile", "islands")

#: simulator settings that act only after the search (the step check of the result)
SIMULATOR_RESUMABLE = frozenset({"step_check", "tolerance"})
#: simulator settings of the estimated initial state, hashed only when it is estimated
INITIAL_STATE_KEYS = ("initial_state", "initial_signals", "initial_range")


def _settings_data(cfg) -> dict:
    """The settings a run's result depends on: the whole config, less what a resumed run may
    change (:data:`RESUMABLE`, :data:`GA_RESUMABLE`, :data:`SIMULATOR_RESUMABLE`) and what the
    run does not use (the GA's operators under CMA-ES, the initial-state estimate's settings
    when the first samples are measured). A new setting changes every fingerprint; the
    checkpoint format (:data:`CHECKPOINT_FORMAT`) says which settings a checkpoint hashed."""
    data = cfg.model_dump(mode="json", exclude=set(RESUMABLE))
    ga = data.get("ga", {})
    for k in GA_RESUMABLE:
        ga.pop(k, None)
    for k in SIMULATOR_RESUMABLE:
        data.get("simulator", {}).pop(k, None)
    if isinstance(ga, dict) and ga.get("method", "ga") != "ga":  # CMA-ES uses no GA operator
        for k in CMA_UNUSED:
            ga.pop(k, None)
    if isinstance(ga, dict) and ga.get("windows") is not None:
        # the default search's windows where the model cannot use them: the run has none
        if getattr(cfg, "uses_default_search", False) and cfg.windows_refusal() is not None:
            ga["windows"] = None
    sim = data.get("simulator", {})
    if sim.get("initial_state", "measured") == "measured":
        for k in INITIAL_STATE_KEYS:
            if k != "initial_state":
                sim.pop(k, None)
    return data


def fingerprint_settings(cfg) -> dict[str, Any]:
    """The settings :func:`fingerprint` hashes, flattened to ``{"ga.population": 500, ...}``
    (kept in a checkpoint, to name what differs when a resume is refused)."""
    flat: dict[str, Any] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, dict) and value:
            for k, v in value.items():
                walk(f"{prefix}.{k}" if prefix else str(k), v)
        else:
            flat[prefix] = value

    walk("", _settings_data(cfg))
    return flat


#: the command-line options that override a setting
_OPTIONS = {"seed": "--seed", "ga.population": "--population", "ga.generations": "--generations"}


def _differences(meta: dict, settings: Mapping[str, Any] | None) -> str:
    """What differs between the checkpoint's kept settings and the run's, in words."""
    kept = meta.get("extra", {}).get("settings") if isinstance(meta.get("extra"), dict) else None
    if not isinstance(kept, dict) or settings is None:
        return "its settings differ from this run's"
    diff = [k for k in sorted(set(kept) | set(settings)) if kept.get(k) != settings.get(k)]
    if not diff:
        return "the settings are the same, an input file (a log or a reference file) changed"
    parts = []
    for k in diff[:3]:
        opt = f" ({_OPTIONS[k]})" if k in _OPTIONS else ""
        parts.append(f"{k}{opt} is {shown(settings.get(k), 40)} here, {shown(kept.get(k), 40)} in the checkpoint")
    more = f" and {len(diff) - 3} more" if len(diff) > 3 else ""
    return "; ".join(parts) + more


def fingerprint(cfg, files=()) -> str:
    """SHA-256 of what a run's result depends on: a pydantic config (less its termination and
    output settings, :data:`RESUMABLE` and the ``ga`` section's :data:`GA_RESUMABLE`, which a
    resumed run may change) and the bytes of its input files."""
    data = _settings_data(cfg)
    h = hashlib.sha256(json.dumps(data, sort_keys=True).encode())
    for f in files:
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            pass
    return h.hexdigest()


# --------------------------------------------------------------------------- islands
_ISLAND_SCALARS = {"generation": int, "evaluations": int, "restarts": int, "stall": int, "elapsed_s": float}
_ISLAND_STATE = ("generation", "best_fitness", "evaluations", "stall", "elapsed_s")


def save_island_checkpoint(
    folder: str | os.PathLike, state, fingerprint: str, extra: dict[str, Any] | None = None
) -> Path:
    """Write an island run's :class:`~pamid.ga.islands.IslandState` to ``folder``: the same
    two files and the same atomic scheme as :func:`save_checkpoint` (the npz holds every
    island's arrays and the run's history, the json the generators' states)."""
    out = Path(folder)
    arrays = {"archive_x": state.archive_x, "archive_f": state.archive_f}
    arrays.update({f"history_{k}": np.asarray(state.history[k], dtype=float) for k in HISTORY_KEYS})
    islands = []
    for i, s in enumerate(state.islands):
        arrays[f"island{i}_population"] = s.population
        arrays[f"island{i}_fitness"] = s.fitness
        arrays[f"island{i}_best_x"] = s.best_x
        for k in HISTORY_KEYS:
            arrays[f"island{i}_history_{k}"] = np.asarray(s.history[k], dtype=float)
        islands.append({k: getattr(s, k) for k in _ISLAND_STATE})
    meta = {
        "islands": islands,
        "rngs": list(state.rngs),
        "master": state.master,
        "started": list(state.started),
        **{k: getattr(state, k) for k in _ISLAND_SCALARS},
    }
    if any(state.trail):  # only island runs with ga.islands.restart_tol keep one
        meta["trail"] = [[[int(g), float(f)] for g, f in t] for t in state.trail]
    with held():
        return _save_blob(out, arrays, meta, fingerprint, state.generation, extra, kind="islands")


def _save_blob(out: Path, arrays: dict, meta: dict, fingerprint: str, generation: int, extra, kind: str | None) -> Path:
    """Write the npz (a new name), then checkpoint.json naming it (``kind`` only for island
    runs; a one-population checkpoint has none), then remove older npz files. A checkpoint
    folder that is a symbolic link is refused: the npz files it removes are only ever its own."""
    if out.is_symlink():
        raise CheckpointError(
            "the checkpoint folder is a symbolic link",
            where=str(out),
            hint="checkpoints are written only into a real folder: remove the link or choose another --out",
        )
    try:
        out.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        blob = buf.getvalue()
        digest = hashlib.sha256(blob).hexdigest()
        npz_name = f"checkpoint-{int(generation):06d}-{digest[:12]}.npz"
        _atomic_write(out / npz_name, blob)
        full = {
            "format": CHECKPOINT_FORMAT,
            **({"kind": kind} if kind else {}),
            "fingerprint": fingerprint,
            "npz": npz_name,
            "npz_sha256": digest,
            **meta,
            "extra": extra or {},
        }
        _atomic_write(out / _JSON, json.dumps(full, indent=1, allow_nan=True).encode())
        for old in out.glob("checkpoint-*.npz"):
            if old.name != npz_name:
                old.unlink(missing_ok=True)
    except OSError as exc:
        raise CheckpointError(f"cannot write the checkpoint: {exc.strerror or exc}", where=str(out)) from None
    _log.info("checkpoint at generation %d written: %s", int(generation), out / npz_name)
    return out


def _read_meta(src: Path, kind: str) -> tuple[dict, bytes]:
    """checkpoint.json and the bytes of the npz it names, checked: a mapping of this
    format and ``kind`` (``"ga"`` or ``"islands"``), naming an npz of the folder whose
    SHA-256 matches. A checkpoint reads only its own files."""
    jpath = src / _JSON
    if not jpath.exists():
        raise CheckpointError(
            "no checkpoint found", where=str(src), hint="pass the output directory of an interrupted run to --resume"
        )
    if special_kind(jpath):
        raise _damaged(f"checkpoint.json is a {special_kind(jpath)}, not a regular file", jpath)
    try:
        meta = json.loads(jpath.read_text())
    except (OSError, ValueError, RecursionError) as exc:
        raise CheckpointError(
            f"unreadable checkpoint: {' '.join(str(exc).split()) or type(exc).__name__}", where=str(jpath)
        ) from None
    if not isinstance(meta, dict):
        raise _damaged(f"checkpoint.json holds a {type(meta).__name__}, not a mapping", jpath)
    if meta.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"checkpoint format {shown(meta.get('format'))} is not {CHECKPOINT_FORMAT}",
            where=str(jpath),
            hint="it was written by another version of pamid",
        )
    found = meta.get("kind", "ga")
    if found != kind:
        what = {"ga": "a run with one population", "islands": "an island run", "cma-es": "a CMA-ES run"}
        raise CheckpointError(
            f"the checkpoint is of {what.get(found, shown(found))}, not of {what[kind]}",
            where=str(src),
            hint="resume with the config that started the run (its ga.method and ga.islands), "
            "or start afresh with --force",
        )
    npz = meta.get("npz")
    if not isinstance(npz, str) or not NPZ_NAME.fullmatch(npz):
        raise _damaged(
            f"'npz' is {shown(npz)}, not the name of a checkpoint-GGGGGG-HASH.npz file in the checkpoint "
            "folder (a checkpoint reads only its own files)",
            jpath,
        )
    path = src / npz
    if special_kind(path):
        raise _damaged(f"{npz} is a {special_kind(path)}, not a regular file", path)
    try:
        blob = path.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"unreadable checkpoint: {exc}", where=str(jpath)) from None
    if hashlib.sha256(blob).hexdigest() != meta.get("npz_sha256"):
        raise CheckpointError(f"{npz} does not match checkpoint.json (damaged file)", where=str(src))
    return meta, blob


def _check_identity(meta: dict, fingerprint: str | None, settings: Mapping[str, Any] | None, src: Path) -> None:
    """Refuse a checkpoint of another run (its fingerprint differs), naming what differs."""
    if fingerprint is not None and meta.get("fingerprint") != fingerprint:
        raise CheckpointError(
            f"the checkpoint belongs to a different run: {_differences(meta, settings)}",
            where=str(src),
            hint="the config file, its input files and the command-line overrides (--population, "
            "--seed, ...) make a run's identity; resume with those that started the run, "
            "or start afresh with --force",
        )


def _check_scalars(meta: dict, kinds: Mapping[str, type], jpath: Path) -> None:
    """Each scalar of ``kinds`` in checkpoint.json has its type (an int passes for a float)."""
    for key, kind in kinds.items():
        v = meta.get(key)
        if not (isinstance(v, kind) or kind is float and isinstance(v, int)) or isinstance(v, bool):
            raise _damaged(f"{key!r} is {shown(v)}", jpath)


def checkpoint_kind(folder: str | os.PathLike) -> str | None:
    """``"islands"`` for an island run's checkpoint, ``"ga"`` for one population's, None
    when there is no readable checkpoint.json."""
    try:
        meta = json.loads((Path(folder) / _JSON).read_text())
    except (OSError, ValueError, RecursionError):
        return None
    return meta.get("kind", "ga") if isinstance(meta, dict) else None


def load_island_checkpoint(
    folder: str | os.PathLike, fingerprint: str | None = None, settings: Mapping[str, Any] | None = None
):
    """Read an island run's checkpoint; returns ``(IslandState, meta)``. Refuses a
    checkpoint of other settings (with ``fingerprint``) or a damaged one (CheckpointError)."""
    from pamid.ga.islands import IslandState

    src = Path(folder)
    meta, blob = _read_meta(src, "islands")
    jpath = src / _JSON
    _check_identity(meta, fingerprint, settings, src)
    _check_scalars(meta, _ISLAND_SCALARS, jpath)
    isl, rngs, started = meta.get("islands"), meta.get("rngs"), meta.get("started")
    if not (
        isinstance(isl, list)
        and isinstance(rngs, list)
        and isinstance(started, list)
        and len(isl) == len(rngs) == len(started) >= 1
    ):
        raise _damaged("'islands', 'rngs' and 'started' must be lists of one length", jpath)
    for r in rngs + [meta.get("master")]:
        try:
            np.random.PCG64().state = r  # type: ignore[assignment]  # checked here: that is the point
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise _damaged(f"a generator state is not a PCG64 state ({' '.join(str(exc).split())})", jpath) from None
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise _damaged(f"the npz cannot be read: {' '.join(str(exc).split()) or type(exc).__name__}", src) from None

    def arr(name):
        if name not in arrays:
            raise _damaged(f"the npz has no array {name!r}", src)
        a = arrays[name]
        if a.dtype.kind not in "fiu":
            raise _damaged(f"array {name!r} holds {a.dtype}, not numbers", src)
        return a

    def hist(prefix):
        h = {k: arr(f"{prefix}history_{k}").astype(float).tolist() for k in HISTORY_KEYS}
        for k in ("generation", "evaluations"):
            h[k] = [int(v) for v in h[k]]
        return h

    islands = []
    for i, m in enumerate(isl):
        if not isinstance(m, dict):
            raise _damaged(f"island {i} is {shown(m)}", jpath)
        pop, fit, bx = arr(f"island{i}_population"), arr(f"island{i}_fitness"), arr(f"island{i}_best_x")
        if (
            pop.ndim != 2
            or fit.shape != (pop.shape[0],)
            or bx.shape != (pop.shape[1],)
            or not (np.isfinite(pop).all() and (pop >= 0).all() and (pop <= 1).all())
        ):
            raise _damaged(f"island {i}'s arrays are inconsistent or outside [0, 1]", src)
        try:
            islands.append(
                GAState(
                    generation=int(m["generation"]),
                    population=pop.copy(),
                    fitness=fit.copy(),
                    best_x=bx.copy(),
                    best_fitness=float(m["best_fitness"]),
                    evaluations=int(m["evaluations"]),
                    stall=int(m["stall"]),
                    elapsed_s=float(m["elapsed_s"]),
                    history=hist(f"island{i}_"),
                )
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise _damaged(f"island {i} lacks {exc}", jpath) from None
    state = IslandState(
        generation=int(meta["generation"]),
        islands=islands,
        rngs=rngs,
        master=meta["master"],
        started=[int(v) for v in started],
        archive_x=arr("archive_x").astype(float).copy(),
        archive_f=arr("archive_f").astype(float).copy(),
        evaluations=int(meta["evaluations"]),
        restarts=int(meta["restarts"]),
        stall=int(meta["stall"]),
        elapsed_s=float(meta["elapsed_s"]),
        history=hist(""),
        trail=_trail(meta.get("trail"), len(islands), jpath),
    )
    return state, meta


def _trail(value: Any, n: int, jpath: Path) -> list[list[list]]:
    """The islands' trails of ``[generation, best]`` from a checkpoint (none kept: empty)."""
    if value is None:
        return [[] for _ in range(n)]
    try:
        out = [[[int(g), float(f)] for g, f in t] for t in value]
    except (TypeError, ValueError):
        raise _damaged(f"'trail' is {shown(value, 60)}", jpath) from None
    if len(out) != n:
        raise _damaged(f"'trail' has {len(out)} islands, not {n}", jpath)
    return out


# --------------------------------------------------------------------------- CMA-ES
_CMA_SCALARS = {
    "generation": int,
    "best_fitness": float,
    "evaluations": int,
    "stall": int,
    "elapsed_s": float,
    "restart": int,
    "digest": str,
}


def save_cma_checkpoint(
    folder: str | os.PathLike, state, fingerprint: str, extra: dict[str, Any] | None = None
) -> Path:
    """Write a CMA-ES run's :class:`~pamid.ga.cmaes.CMAState` to ``folder``: the same two
    files and atomic scheme as :func:`save_checkpoint`. The npz holds every generation's
    fitness values end to end (``told``) with their counts (``told_sizes``): with the seed,
    they rebuild the strategy (:mod:`pamid.ga.cmaes`)."""
    out = Path(folder)
    sizes = np.array([t.size for t in state.told], dtype=np.int64)
    told = np.concatenate(state.told) if state.told else np.empty(0)
    arrays = {"told": told, "told_sizes": sizes, "best_x": state.best_x}
    arrays.update({f"history_{k}": np.asarray(state.history[k], dtype=float) for k in HISTORY_KEYS})
    meta = {k: getattr(state, k) for k in _CMA_SCALARS}
    with held():
        return _save_blob(out, arrays, meta, fingerprint, state.generation, extra, kind="cma-es")


def load_cma_checkpoint(
    folder: str | os.PathLike, fingerprint: str | None = None, settings: Mapping[str, Any] | None = None
):
    """Read a CMA-ES run's checkpoint; returns ``(CMAState, meta)``. Refuses a checkpoint of
    other settings (with ``fingerprint``) or a damaged one (CheckpointError)."""
    from pamid.ga.cmaes import CMAState

    src = Path(folder)
    meta, blob = _read_meta(src, "cma-es")
    jpath = src / _JSON
    _check_identity(meta, fingerprint, settings, src)
    _check_scalars(meta, _CMA_SCALARS, jpath)
    try:
        with np.load(io.BytesIO(blob), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise _damaged(f"the npz cannot be read: {' '.join(str(exc).split()) or type(exc).__name__}", src) from None
    for name in ("told", "told_sizes", "best_x", *(f"history_{k}" for k in HISTORY_KEYS)):
        if name not in arrays or arrays[name].dtype.kind not in "fiu":
            raise _damaged(f"the npz has no numeric array {name!r}", src)
    told, sizes = arrays["told"].astype(float), arrays["told_sizes"].astype(np.int64)
    gen = int(meta["generation"])
    if (
        told.ndim != 1
        or sizes.ndim != 1
        or np.any(sizes < 1)
        or int(sizes.sum()) != told.size
        or sizes.size != gen
        or int(meta["evaluations"]) != told.size
    ):
        raise _damaged("'told' and 'told_sizes' do not agree with each other, the generation or the evaluations", src)
    if np.any(np.isnan(told)) or np.any(told == np.inf):
        raise _damaged("'told' holds NaN or +inf (a fitness is finite or -inf)", src)
    for k in HISTORY_KEYS:
        h = arrays[f"history_{k}"]
        if h.shape != (gen,):
            raise _damaged(f"'history_{k}' has shape {h.shape}, not ({gen},)", src)
        if k in ("generation", "evaluations") and not np.all(np.isfinite(h)):
            raise _damaged(f"'history_{k}' holds non-finite values", src)
    bx = arrays["best_x"].astype(float)
    if bx.ndim != 1 or not (np.isfinite(bx).all() and (bx >= 0).all() and (bx <= 1).all()):
        raise _damaged("'best_x' is not a genome in [0, 1]", src)
    history = {k: arrays[f"history_{k}"].astype(float).tolist() for k in HISTORY_KEYS}
    for k in ("generation", "evaluations"):
        history[k] = [int(v) for v in history[k]]
    state = CMAState(
        generation=int(meta["generation"]),
        told=[a.copy() for a in np.split(told, np.cumsum(sizes)[:-1])] if sizes.size else [],
        best_x=bx.copy(),
        best_fitness=float(meta["best_fitness"]),
        evaluations=int(meta["evaluations"]),
        stall=int(meta["stall"]),
        elapsed_s=float(meta["elapsed_s"]),
        restart=int(meta["restart"]),
        history=history,
        digest=str(meta["digest"]),
    )
    return state, meta
