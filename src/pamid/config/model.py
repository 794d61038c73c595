"""A config's ``model:`` and ``constants:``: the registry's model and its declared constants schema."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from pydantic import (
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from pamid.config.common import Strict
from pamid.config.messages import _validation_message
from pamid.errors import PamidError, shown
from pamid.io.logs import LogFormat

# --------------------------------------------------------------------------- loading
from pamid.models import registry
from pamid.models.arm import ArmConstants
from pamid.models.base import Model, ParamSpec
from pamid.models.registry import ModelDescriptor

#: the arm's constants schema (it lives with the arm, :mod:`pamid.models.arm`)
ConstantsConfig = ArmConstants


class PythonModel(Strict):
    """A model in the user's own Python file: ``model: {python: path/to/file.py:ClassName}``."""

    python: str = Field(description="'path/to/file.py:ClassName', the path relative to the config's folder")


ModelRef = str | PythonModel


def _base_of(info) -> Path | None:
    ctx = getattr(info, "context", None) or {}
    base = ctx.get("base")
    return Path(base) if base is not None else None


def descriptor_of(model: ModelRef, base: Path | None = None) -> ModelDescriptor:
    """The registry's descriptor of a config's ``model:`` value (ModelError if unknown)."""
    return registry.resolve(model, base)


def _model_ref(name: Any) -> Any:
    """A config's raw ``model:`` value as a name or a :class:`PythonModel`, or None if malformed."""
    if isinstance(name, dict) and set(name) == {"python"} and isinstance(name["python"], str):
        return PythonModel(python=name["python"])
    if isinstance(name, (str, PythonModel)):
        return name
    return None


def _raw_descriptor(data: Any, info=None) -> ModelDescriptor | None:
    """The descriptor of the model a raw config mapping names, for a before-validator; None
    where ``data`` is no mapping or its ``model`` is malformed or unknown (the model field
    reports that); ValueError where the model does not load."""
    if not isinstance(data, dict):
        return None
    ref = _model_ref(data.get("model", "pam-arm"))
    if ref is None or (isinstance(ref, str) and ref not in registry.names()):
        return None
    try:
        return descriptor_of(ref, _base_of(info))
    except PamidError as exc:
        raise ValueError(
            f"model: {exc.what}" + (f" ({exc.where})" if exc.where else "") + (f"; {exc.hint}" if exc.hint else "")
        ) from None


def _constants_for(data: Any, info=None) -> Any:
    """Validate ``constants`` with the schema of the config's ``model`` (a before-validator)."""
    desc = _raw_descriptor(data, info)
    if desc is None:
        return data
    given = data.get("constants")
    if desc.constants is None:
        if given:
            raise ValueError(f"constants: model {desc.name} has no constants; remove the section")
        return {**data, "constants": None}
    if isinstance(given, desc.constants):
        return data
    if given is not None and not isinstance(given, dict):
        raise ValueError(f"constants must be a mapping, got {shown(given)}")
    try:
        obj = desc.constants.model_validate(given or {})
    except ValidationError as exc:
        where, msg = _validation_message(exc)
        known = ", ".join(desc.constants.model_fields) or "none"
        raise ValueError(f"constants.{where}: {msg} (constants of model {desc.name}: {known})") from None
    return {**data, "constants": obj}


def _extensions_for(data: Any, info, section: str, children: dict[str, str]) -> Any:
    """Split the model's own keys off a config's raw mapping (section ``section``) and off each
    item of its list fields ``children`` (``{field: section}``), as the model declares them
    (:attr:`ModelDescriptor.extensions`); a before-validator."""
    from pamid.config.common import extension_owners, split_extension

    desc = _raw_descriptor(data, info)
    if desc is None:
        return data
    known = registry.builtin().values()
    ext = desc.extensions or {}
    out = split_extension(data, ext.get(section), "", desc.name, extension_owners(section, known))
    for key, sub in children.items():
        items = out.get(key)
        if isinstance(items, list):
            owners = extension_owners(sub, known)
            out[key] = [
                split_extension(item, ext.get(sub), f"{key}[{i}].", desc.name, owners) for i, item in enumerate(items)
            ]
    return out


def _check_model_name(v: Any) -> Any:
    if _model_ref(v) is None:
        raise ValueError(
            f"model must be a model name ({', '.join(registry.names())}) or "
            f"{{python: path/to/file.py:ClassName}}, got {shown(v)}"
        )
    if isinstance(v, str) and v not in registry.names():
        import difflib

        known = registry.names()
        close = difflib.get_close_matches(v, list(known), n=1)
        raise ValueError(
            f"unknown model {shown(v)}; "
            + (f"did you mean {close[0]!r}? " if close else "")
            + f"known models: {', '.join(known)}, or {{python: file.py:ClassName}} for your own"
        )
    return v


def _default_format() -> LogFormat:
    """The arm's built-in column mapping."""
    return LogFormat.model_validate(registry.get("pam-arm").default_format)


def _check_param_names(v: dict, spec: ParamSpec, model: str) -> dict:
    spec.check_names(v, model)
    return v


class ModelSection(Strict):
    """What every config that names a model shares: its ``model`` and ``constants`` fields
    (declared by each config), the constants validated with the model's schema, and the
    model's :class:`~pamid.models.registry.ModelDescriptor`."""

    _desc: ModelDescriptor | None = PrivateAttr(None)
    if TYPE_CHECKING:  # the fields each config declares
        model: ModelRef
        constants: Any
        source: Path | None

    @model_validator(mode="before")
    @classmethod
    def _constants(cls, data, info):
        return _constants_for(data, info)

    _model_name = field_validator("model", mode="before", check_fields=False)(
        classmethod(lambda cls, v: _check_model_name(v))
    )

    @property
    def descriptor(self) -> ModelDescriptor:
        """The registry's description of the chosen model."""
        if self._desc is None:
            self._desc = descriptor_of(self.model, self.source.parent if self.source is not None else None)
        return self._desc

    def build_model(self) -> Model:
        """The model object with the config's constants (SI)."""
        return self.descriptor.default_model() if self.constants is None else self.constants.model()
