"""Shared pieces of every config schema: the strict base, step and size limits, names."""

from __future__ import annotations

import logging
import math
import unicodedata
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
)

from pamid.errors import ConfigError, shown

# --------------------------------------------------------------------------- loading

_log = logging.getLogger("pamid.config")

#: Default internal RK4 step (ms), from the convergence study in docs/model.md.
DEFAULT_STEP_MS = 5.0  #: identification's RK4 step (docs/model.md section 11)
SYNTH_STEP_MS = 2.0  #: a synthetic log's truth simulation, finer than identification's
#: smaller internal steps (ms) are refused: almost surely seconds given for milliseconds
MIN_STEP_MS = 0.01


def yaml_switch(v):
    """YAML 1.1 reads an unquoted ``off`` / ``on`` (and ``no`` / ``yes``) as a boolean: give a
    setting whose values are words the word back (False -> 'off', True -> 'on'); anything else
    unchanged, for the field's own check."""
    if v is False:
        return "off"
    if v is True:
        return "on"
    return v


def check_step_ms(v: float) -> float:
    """Refuse an RK4 step below :data:`MIN_STEP_MS` ms (a value in seconds given for ms)."""
    if v < MIN_STEP_MS:
        raise ValueError(
            f"step_ms is in milliseconds: {v:g} ms is below {MIN_STEP_MS:g} ms and would take "
            f"{1 / v:g} RK4 steps per ms (did you give seconds? 2 ms is step_ms: 2)"
        )
    return v


#: the largest GA population (individuals per generation)
MAX_POPULATION = 10_000_000
#: the most generations a search may be given (and the largest generation count of any key:
#: stall, screening, checkpoint, migration and restart periods); a run meant to end on its
#: time budget (ga.max_time_s) can still be given this many
MAX_GENERATIONS = 1_000_000_000
#: the most local Dask worker processes per CPU core (compute.workers, --workers)
WORKERS_PER_CPU = 4


def _max_workers() -> int:
    import os

    return WORKERS_PER_CPU * (os.cpu_count() or 1)


def _not_null_folder(v: Any) -> Any:
    """Refuse a null output folder in words: ``output_dir: ~`` and ``output_dir:`` are null in
    YAML, not the home folder."""
    if v is None:
        raise ValueError(
            "output_dir is empty (null): in YAML `~` and a missing value are null, not the home folder; "
            "give a folder, e.g. output_dir: runs/identify, or quote a path in the home folder: '~/runs'"
        )
    return v


#: an output folder: a path, never null
OutputDir = Annotated[Path, BeforeValidator(_not_null_folder)]


#: the most samples of one simulated log or scenario (duration / sample time)
MAX_SAMPLES = 50_000_000


def check_samples(duration_s: float, sample_time_ms: float, where: str = "duration_s") -> None:
    """Refuse a duration that makes more than :data:`MAX_SAMPLES` samples at the sample time
    (ValueError, before anything is simulated or allocated)."""
    n = duration_s / (sample_time_ms * 1e-3) + 1
    if not math.isfinite(n) or n > MAX_SAMPLES:
        raise ValueError(
            f"{where}: {duration_s:g} s at sample_time_ms {sample_time_ms:g} makes {n:.3g} samples; "
            f"a simulated log holds at most {MAX_SAMPLES:,} (is the duration in seconds and the "
            "sample time in milliseconds?)"
        )


def _whole_number(v: Any) -> Any:
    """Refuse true/false where a whole number belongs (pydantic would read true as 1)."""
    if isinstance(v, bool):
        raise ValueError(f"must be a whole number, got {str(v).lower()} (a yes/no value)")
    return v


#: a whole number that is not a bool (``seed: true`` is an error, not seed 1)
Int = Annotated[int, BeforeValidator(_whole_number)]


def check_name(v: Any) -> Any:
    """Refuse a name that is not a plain name: it goes into file names (``fit_NAME.png``), so it
    must not hold a path separator or a control character, nor be ``.`` or ``..``."""
    if not isinstance(v, str):
        return v
    bad = next((c for c in v if c in "/\\" or unicodedata.category(c) == "Cc"), None)
    if bad is not None or v.strip() in (".", ".."):
        what = f"it contains {bad!r}" if bad is not None else "it is a path component"
        raise ValueError(
            f"name {shown(v)} is not a plain name ({what}): names go into file names; give one "
            "without '/', '\\', control characters, and not '.' or '..'"
        )
    return v


class Strict(BaseModel):
    """Base of every config section: unknown keys are errors, values are checked on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


def _expand(p: Path) -> Path:
    """``p`` with a leading ``~`` or ``~user`` made the home folder, as a shell does."""
    if not str(p).startswith("~"):
        return p
    try:
        return p.expanduser()
    except RuntimeError:
        raise ConfigError(
            f"cannot expand {shown(str(p))}: no such user or no home folder",
            where=str(p),
            hint="give the path without ~",
        ) from None
