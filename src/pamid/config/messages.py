"""How a pydantic validation error becomes one line: the key path, what is wrong, a suggestion."""

from __future__ import annotations

import difflib
from typing import Any

from pydantic import (
    BaseModel,
    ValidationError,
)

from pamid.errors import shown

# --------------------------------------------------------------------------- loading


def _loc(loc: tuple) -> str:
    parts = []
    for x in loc:
        if isinstance(x, int):
            parts.append(f"[{x}]")
        elif x in ("function-after", "function-before", "function-plain", "lax-or-strict"):
            continue
        elif isinstance(x, str) and (
            x.startswith("literal[") or x in ("float", "int", "str", "bool", "tuple[float, float]", "list[float]")
        ):
            continue
        else:
            parts.append(("." if parts else "") + str(x))
    return "".join(parts)


def _validation_message(exc: ValidationError) -> tuple[str, str]:
    errs = exc.errors(include_url=False)
    # a union (configuration: 'short' | 'long' | number) reports one error per branch: show one
    first = errs[0]
    where = _loc(first["loc"])
    msg = first["msg"].removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
        key = str(first["loc"][-1])
        msg = f"unknown key {shown(key)}"
    elif first["type"] == "missing":
        msg = "required key is missing"
    elif first["type"] in ("model_type", "model_attributes_type", "dict_type") and where:
        given = first.get("input")
        msg = (
            "is empty: give its keys, or remove the line for the defaults"
            if given is None
            else f"must be a mapping of keys (key: value lines indented below it), got {shown(given)}"
        )
    else:
        if "input" in first and first["type"] not in ("value_error",) and not isinstance(first["input"], dict):
            msg = f"{msg} (got {shown(first['input'])})"
    more = len({_loc(e["loc"]) for e in errs}) - 1
    if more > 0:
        msg += f" [and {more} more problem{'s' if more > 1 else ''}]"
    return where, msg


def _model_in(ann: Any):
    """The pydantic model class inside an annotation (``X``, ``X | None``, ``list[X]``, ``dict[str, X]``)."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in getattr(ann, "__args__", ()):
        m = _model_in(a)
        if m is not None:
            return m
    return None


def _is_container(ann: Any) -> bool:
    origin = getattr(ann, "__origin__", None)
    if origin in (list, dict, tuple):
        return True
    return any(_is_container(a) for a in getattr(ann, "__args__", ()) if a is not type(None))


def _suggest_key(exc: ValidationError, schema: type[BaseModel], extensions=None) -> str | None:
    """``did you mean ...? allowed: ...`` for an unknown key, the keys the config's model adds
    to the section included (``extensions``: its :attr:`ModelDescriptor.extensions`)."""
    first = exc.errors(include_url=False)[0]
    if first["type"] != "extra_forbidden":
        return None
    model: Any = schema
    loc = list(first["loc"])
    i = 0
    while i < len(loc) - 1:
        field = getattr(model, "model_fields", {}).get(loc[i])
        if field is None:
            return None
        model = _model_in(field.annotation)
        if model is None:
            return None
        if _is_container(field.annotation):  # skip the list index or dict key
            i += 1
        i += 1
    known = [k for k in getattr(model, "model_fields", {}) if k not in ("source", "extension")]
    section = getattr(model, "extension_section", None)
    own = (extensions or {}).get(section) if section else None
    known += list(getattr(own, "model_fields", {}))
    close = difflib.get_close_matches(str(loc[-1]), known, n=1)
    allowed = ", ".join(known)
    return (f"did you mean {close[0]!r}? " if close else "") + f"allowed: {allowed}"
