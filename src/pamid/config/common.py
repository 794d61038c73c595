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
    Field,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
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


class Extensible(Strict):
    """A config section that a model may extend with keys of its own.

    A model declares them as data (:attr:`~pamid.models.descriptor.ModelDescriptor.extensions`,
    a closed-loop adapter's ``extensions``): a pydantic schema per section. The section's
    parent splits them off before the section is validated (:func:`split_extension`) and
    keeps them, validated, in ``extension``; they read as the section's own attributes
    (``cfg.muscles``, ``experiment.theta2_rad``) and are dumped with it.
    """

    extension: Any = Field(None, exclude=True, repr=False)

    def __getattr__(self, name: str) -> Any:
        ext = object.__getattribute__(self, "__dict__").get("extension")
        if (
            ext is not None
            and not name.startswith("_")
            and (name in type(ext).model_fields or hasattr(type(ext), name))
        ):
            return getattr(ext, name)
        return super().__getattr__(name)  # type: ignore[misc]

    @model_serializer(mode="wrap")
    def _with_extension(self, handler: SerializerFunctionWrapHandler, info) -> Any:
        data = handler(self)
        ext = self.__dict__.get("extension")
        if ext is not None and isinstance(data, dict):
            data.update(ext.model_dump(mode=info.mode, exclude_unset=info.exclude_unset))
        return data


def split_extension(
    data: Any, schema: type[BaseModel] | None, where: str, model: str, owners: dict[str, list[str]]
) -> Any:
    """``data`` (a section's raw mapping) with the model's own keys split off and validated by
    ``schema`` into ``extension``: ValueError ``WHERE.KEY: ...`` for a bad value, and for a key
    that another model declares here (``owners``: key -> models) ``applies to model X only``."""
    if not isinstance(data, dict) or isinstance(data.get("extension"), BaseModel):
        return data
    if data.get("extension") is not None:  # None: a section re-validated on assignment
        raise ValueError(f"{where}extension: unknown key")
    own_keys = set(schema.model_fields) if schema is not None else set()
    for key in data:
        if key not in own_keys and key in owners and model not in owners[key]:
            raise ValueError(f"{where}{key}: applies to model {' / '.join(owners[key])} only, not {model}; remove it")
    if schema is None:
        return data
    from pamid.config.messages import _validation_message

    own = {k: v for k, v in data.items() if k in own_keys}
    if "extension" in data and not own:  # re-validated on assignment: it had none
        return data
    try:
        ext = schema.model_validate(own)
    except ValidationError as exc:
        at, msg = _validation_message(exc)
        raise ValueError(f"{where}{at}: {msg}" if at else f"{where.rstrip('.')}: {msg}") from None
    return {**{k: v for k, v in data.items() if k not in own_keys}, "extension": ext}


def extension_owners(section: str, models) -> dict[str, list[str]]:
    """``{key: [model names]}`` of the keys the ``models`` (descriptors, or objects with an
    ``extensions`` mapping and a ``name``) add to ``section``."""
    owners: dict[str, list[str]] = {}
    for d in models:
        schema = (getattr(d, "extensions", None) or {}).get(section)
        for key in getattr(schema, "model_fields", {}):
            owners.setdefault(key, []).append(d.name)
    return owners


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
