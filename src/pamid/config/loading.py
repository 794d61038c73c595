"""Reading a config file: YAML, kind, paths relative to the config's folder, overrides."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ValidationError,
)

from pamid.config.common import _expand, _log
from pamid.config.identify import IdentifyConfig
from pamid.config.messages import _suggest_key, _validation_message
from pamid.config.search import default_search
from pamid.config.synth import SynthConfig
from pamid.errors import ConfigError
from pamid.io.yamlfile import MAX_CONFIG_BYTES, MAX_CONFIG_DEPTH, MAX_CONFIG_VALUES, BoundedLoader, read_yaml  # noqa: F401 - re-exported


def _absolute_model(data: dict, base: Path) -> dict:
    """``model: {python: FILE:Class}`` with FILE made absolute against the config's folder, before
    validation, so that the config validates the same wherever it is used from (a copy, an
    assignment that re-validates it, another working directory)."""
    ref = data.get("model")
    if isinstance(ref, dict) and isinstance(ref.get("python"), str) and ":" in ref["python"]:
        path, _, attr = ref["python"].rpartition(":")
        return {**data, "model": {**ref, "python": f"{_resolve(base, Path(path))}:{attr}"}}
    return data


def _validate(schema: type[BaseModel], data: dict, path: Path):
    data = _absolute_model(data, Path(path).resolve().parent)
    try:
        cfg = schema.model_validate(data, context={"base": Path(path).resolve().parent})
    except ValidationError as exc:
        where, msg = _validation_message(exc)
        raise ConfigError(
            msg, where=f"{path}: {where}" if where else str(path), hint=_suggest_key(exc, schema, _extensions(data))
        ) from None
    return cfg


def _extensions(data) -> dict:
    """The extensions of the model a raw config names ({} where it names none that loads)."""
    from pamid.config.model import _model_ref, descriptor_of

    ref = _model_ref(data.get("model", "pam-arm")) if isinstance(data, dict) else None
    try:
        return dict(descriptor_of(ref).extensions or {}) if ref is not None else {}
    except Exception:  # the model's own error is reported
        return {}


def _resolve(base: Path, p: Path) -> Path:
    """A config's path: ``~`` expanded, then relative paths against the config's folder."""
    p = _expand(p)
    return p if p.is_absolute() else (base / p).resolve()


#: each config kind: the top-level key it cannot do without, and the commands that read it
CONFIG_KINDS = {
    "identify": ("experiments", "pamid identify, simulate or assess"),
    "control": ("scenarios", "pamid control or tune-controller"),
    "synth": ("logs", "pamid synth"),
}


def check_kind(data: Any, kind: str, path: str | Path) -> None:
    """Refuse, in one line that names the right command, a config of another kind: one without
    ``kind``'s own top-level key that has another kind's (a control config given to identify).

    Raises
    ------
    ConfigError
        When ``data`` is a config of another kind; nothing otherwise (validation reports the rest).
    """
    key, commands = CONFIG_KINDS[kind]
    if not isinstance(data, dict) or key in data:
        return
    for other, (other_key, other_commands) in CONFIG_KINDS.items():
        if other != kind and other_key in data:
            raise ConfigError(
                f"a config for {other_commands} (it has `{other_key}:` and no `{key}:`), not for {commands}",
                where=str(path),
                hint="docs/config.md shows the config of each command",
            )


def load_identify_config(path: str | Path, overrides: dict | None = None) -> IdentifyConfig:
    """Read and validate an identify config; relative paths resolve against its folder.

    ``overrides`` is a nested mapping merged over the file's content before validation
    (the CLI's ``--seed``, ``--population`` ...).
    """
    p = Path(path)
    raw = read_yaml(p)
    check_kind(raw, "identify", p)
    default = isinstance(raw, dict) and "ga" not in raw
    if default:  # the default search, which overrides then change
        raw = {**raw, "ga": default_search((overrides or {}).get("ga"))}
    data = _merge(raw, overrides or {})
    cfg = _validate(IdentifyConfig, data, p)
    cfg._default_ga = default
    base = p.resolve().parent
    for e in (*cfg.experiments, *cfg.validation):
        e.log = _resolve(base, e.log)
    cfg.output_dir = _resolve(base, cfg.output_dir)
    cfg.source = p.resolve()
    _log.info(
        "config %s: identify, model %s, %d experiment(s), %d validation log(s), output_dir %s",
        cfg.source,
        cfg.model_name,
        len(cfg.experiments),
        len(cfg.validation),
        cfg.output_dir,
    )
    return cfg


def load_synth_config(path: str | Path, overrides: dict | None = None) -> SynthConfig:
    """Read and validate a synth config; relative paths resolve against its folder."""
    p = Path(path)
    raw = read_yaml(p)
    check_kind(raw, "synth", p)
    data = _merge(raw, overrides or {})
    cfg = _validate(SynthConfig, data, p)
    base = p.resolve().parent
    cfg.output_dir = _resolve(base, cfg.output_dir)
    for lg in cfg.logs:
        lg.path = _expand(lg.path)  # relative paths are relative to the output folder
    if isinstance(cfg.parameters, Path):
        cfg.parameters = _resolve(base, cfg.parameters)
    cfg.source = p.resolve()
    _log.info("config %s: synth, %d log(s), output_dir %s", cfg.source, len(cfg.logs), cfg.output_dir)
    return cfg


def load_config(path: str | Path, overrides: dict | None = None) -> IdentifyConfig:
    """Alias of :func:`load_identify_config` (the main config kind)."""
    return load_identify_config(path, overrides)


def _merge(base: dict, over: dict) -> dict:
    """``over`` merged into ``base`` recursively; None values in ``over`` mean "not given"."""
    out = dict(base)
    for k, v in over.items():
        if v is None:
            continue
        if isinstance(v, dict):
            if k in out and not isinstance(out[k], dict):
                continue  # the file's value is not a mapping (`ga: 5`, an empty `ga:`): validation refuses it
            out[k] = _merge(out.get(k, {}), v)
            if not out[k] and k not in base:
                del out[k]
        else:
            out[k] = v
    return out
