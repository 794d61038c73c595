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

import contextlib
import hashlib
import io
import json
import os
import signal
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np

from pamid.errors import CheckpointError
from pamid.ga.engine import HISTORY_KEYS, GAState

__all__ = ["save_checkpoint", "load_checkpoint", "fingerprint", "CHECKPOINT_FORMAT", "RESUMABLE", "GA_RESUMABLE"]

CHECKPOINT_FORMAT = 1
_JSON = "checkpoint.json"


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


@contextlib.contextmanager
def _ctrl_c_held():
    """Hold Ctrl-C (SIGINT) until the block is done, then deliver it to the handler that was
    in place (Python's: KeyboardInterrupt). A checkpoint is then never abandoned halfway,
    and an interrupt cannot land inside numpy's zip writer, whose half-built ZipFile printed
    a traceback when collected. Outside the main thread, where signals cannot be handled, the
    block just runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(frame))
    if previous is None:  # installed outside Python: restore Python's
        previous = signal.default_int_handler
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, caught[0])
            elif previous == signal.SIG_DFL:
                signal.raise_signal(signal.SIGINT)


def save_checkpoint(folder: str | os.PathLike, state: GAState, rng: np.random.Generator | dict, fingerprint: str,
                    extra: dict[str, Any] | None = None) -> Path:
    """Write ``state`` and ``rng``'s state to ``folder`` (created); returns the folder.

    Ctrl-C during the write is held until the checkpoint is complete, then raised.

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
    with _ctrl_c_held():
        return _save(out, state, rng, fingerprint, extra)


def _save(out: Path, state: GAState, rng: np.random.Generator | dict, fingerprint: str,
          extra: dict[str, Any] | None) -> Path:
    try:
        out.mkdir(parents=True, exist_ok=True)
        buf = io.BytesIO()
        arrays = {"population": state.population, "fitness": state.fitness, "best_x": state.best_x}
        arrays.update({f"history_{k}": np.asarray(state.history[k], dtype=float) for k in HISTORY_KEYS})
        np.savez(buf, **arrays)
        blob = buf.getvalue()
        digest = hashlib.sha256(blob).hexdigest()
        npz_name = f"checkpoint-{int(state.generation):06d}-{digest[:12]}.npz"
        _atomic_write(out / npz_name, blob)
        meta = {
            "format": CHECKPOINT_FORMAT,
            "fingerprint": fingerprint,
            "npz": npz_name,
            "npz_sha256": digest,
            "generation": int(state.generation),
            "best_fitness": float(state.best_fitness),
            "evaluations": int(state.evaluations),
            "stall": int(state.stall),
            "elapsed_s": float(state.elapsed_s),
            "rng": {"state": rng if isinstance(rng, dict) else rng.bit_generator.state},
            "extra": extra or {},
        }
        _atomic_write(out / _JSON, json.dumps(meta, indent=1, allow_nan=True).encode())
        for old in out.glob("checkpoint-*.npz"):
            if old.name != npz_name:
                old.unlink(missing_ok=True)
    except OSError as exc:
        raise CheckpointError(f"cannot write the checkpoint: {exc.strerror or exc}", where=str(out)) from None
    return out


def load_checkpoint(folder: str | os.PathLike, fingerprint: str | None = None) -> tuple[GAState, dict, dict]:
    """Read a checkpoint; returns ``(state, rng_state, meta)``.

    ``rng_state`` is the ``bit_generator.state`` dict to restore. With ``fingerprint``
    given, a checkpoint of other settings is refused (CheckpointError).
    """
    src = Path(folder)
    jpath = src / _JSON
    if not jpath.exists():
        raise CheckpointError("no checkpoint found", where=str(src),
                              hint="pass the output directory of an interrupted run to --resume")
    try:
        meta = json.loads(jpath.read_text())
        blob = (src / str(meta.get("npz", ""))).read_bytes()
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"unreadable checkpoint: {exc}", where=str(jpath)) from None
    if meta.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"checkpoint format {meta.get('format')!r} is not {CHECKPOINT_FORMAT}",
                              where=str(jpath), hint="it was written by another version of pamid")
    if hashlib.sha256(blob).hexdigest() != meta.get("npz_sha256"):
        raise CheckpointError(f"{meta.get('npz')} does not match checkpoint.json (damaged file)",
                              where=str(src))
    if fingerprint is not None and meta.get("fingerprint") != fingerprint:
        raise CheckpointError("the checkpoint belongs to a different config", where=str(src),
                              hint="resume with the config that started the run, or start afresh with --force")
    with np.load(io.BytesIO(blob), allow_pickle=False) as z:
        hist = {k: z[f"history_{k}"].tolist() for k in HISTORY_KEYS}
        for k in ("generation", "evaluations"):
            hist[k] = [int(v) for v in hist[k]]
        state = GAState(generation=int(meta["generation"]), population=z["population"].copy(),
                        fitness=z["fitness"].copy(), best_x=z["best_x"].copy(),
                        best_fitness=float(meta["best_fitness"]), evaluations=int(meta["evaluations"]),
                        stall=int(meta["stall"]), elapsed_s=float(meta["elapsed_s"]), history=hist)
    return state, meta["rng"]["state"], meta


#: settings that may change between a run and its resumption (termination and output only)
RESUMABLE = frozenset({"output_dir", "source"})
#: GA settings that may change between a run and its resumption
GA_RESUMABLE = frozenset({"generations", "stall_generations", "stall_tol", "target_fitness", "max_time_s",
                          "checkpoint_every"})


def fingerprint(cfg, files=()) -> str:
    """SHA-256 of what a run's result depends on: a pydantic config (less its termination and
    output settings, :data:`RESUMABLE` and the ``ga`` section's :data:`GA_RESUMABLE`, which a
    resumed run may change) and the bytes of its input files."""
    data = cfg.model_dump(mode="json", exclude=set(RESUMABLE))
    for k in GA_RESUMABLE:
        data.get("ga", {}).pop(k, None)
    h = hashlib.sha256(json.dumps(data, sort_keys=True).encode())
    for f in files:
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            pass
    return h.hexdigest()
