"""Parameter files: named values in the user's units, with optional declared units.

A parameter file is YAML ``{parameters: {name: value}}`` (or the ``parameters.yaml`` of an
identify run); values are in the units of the model's :class:`~pamid.models.base.ParamSpec`
unless the file declares its own (``units: {name: unit}``), which are converted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from pamid.errors import ConfigError, ModelError, shown
from pamid.io import units as U
from pamid.io.yamlfile import read_yaml
from pamid.models.arm import ARM_PARAMS
from pamid.models.base import ParamSpec


def _number(value, name: str, where: str) -> float:
    """``value`` (a YAML scalar, or ``{value: x}``) as a finite float; one-line ConfigError
    for a boolean, an integer too large for a float, a non-number or a non-finite value."""
    if isinstance(value, dict):
        value = value.get("value")
    if isinstance(value, bool):
        raise ConfigError(
            f"value of {name} must be a number, got the boolean {value!r}",
            where=where,
            hint="YAML reads true, false, yes, no, on and off as booleans; give a number",
        )
    try:
        out = float(value)
    except OverflowError:
        raise ConfigError(
            f"value of {name} is too large for a float (the largest is about 1.8e308)",
            where=where,
        ) from None
    except (TypeError, ValueError):
        raise ConfigError(f"value of {name} must be a number, got {shown(value)}", where=where) from None
    if not math.isfinite(out):
        raise ConfigError(f"value of {name} must be finite, got {shown(value)}", where=where)
    return out


def read_named_values(path: str | Path, key: str, known, what: str, data: dict | None = None) -> dict[str, float]:
    """``{name: float}`` from a YAML file's ``key`` section (or the whole file when it has none);
    names must be in ``known`` (None: any); one-line ConfigError otherwise (``data``: the file's
    content when already read)."""
    data = read_yaml(path) if data is None else data
    inside = key in data
    values = data.get(key, data)
    if not isinstance(values, dict):
        raise ConfigError(f"expected a mapping of {what} names to values", where=f"{path}: {key}")
    out: dict[str, float] = {}
    for name, v in values.items():
        name = str(name)
        if known is not None and name not in known:
            raise _unknown(name, known, what, f"{path}: {key}")
        out[name] = _number(v, name, f"{path}: {key}.{name}" if inside else f"{path}: {name}")
    return out


def _unknown(name: str, known, what: str, where: str) -> ConfigError:
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1)
    return ConfigError(
        f"unknown {what} {shown(name)}",
        where=where,
        hint=(f"did you mean {close[0]!r}? " if close else "") + f"known: {', '.join(known)}",
    )


#: spellings of the dimensionless unit that name the same unit
_DIMENSIONLESS = ("-", "1")


def _unit_factor(declared: str, expected: str) -> float | None:
    """The factor from ``declared`` to ``expected`` (1 when they are the same unit), or None
    when :mod:`pamid.io.units` does not convert between them."""
    if declared == expected or (declared in _DIMENSIONLESS and expected in _DIMENSIONLESS):
        return 1.0
    if not (U.is_unit(declared) and U.is_unit(expected)) or U.quantity_of(declared) != U.quantity_of(expected):
        return None
    return U.factor(declared) / U.factor(expected)


def _declared_units(path: str | Path, data: dict, spec: ParamSpec) -> dict[str, float]:
    """Per parameter whose ``units:`` entry is not the model's unit, the factor that converts its
    value to the model's unit; one-line ConfigError for a unit that cannot be converted."""
    declared = data.get("units")
    if declared is None:
        return {}
    if not isinstance(declared, dict):
        raise ConfigError(
            f"expected a mapping of parameter names to units, got {shown(declared)}",
            where=f"{path}: units",
            hint="e.g. units: {J_S: kg mm^2}; or leave units out: the values are then in the model's units",
        )
    out = {}
    for name, unit in declared.items():
        name = str(name)
        if name not in spec.names:
            raise _unknown(name, spec.names, "parameter", f"{path}: units")
        expected = spec[name].unit
        if not isinstance(unit, str):
            raise ConfigError(f"the unit of {name} must be a string, got {shown(unit)}", where=f"{path}: units.{name}")
        f = _unit_factor(unit, expected)
        if f is None:
            raise ConfigError(
                f"{name} is declared in {shown(unit)}, the model's unit is {expected!r}, and pamid does not "
                "convert between them",
                where=f"{path}: units.{name}",
                hint=f"give {name} in {expected!r}"
                + (
                    f", or in one of {', '.join(U.accepted_units(U.quantity_of(expected)))}"
                    if U.is_unit(expected)
                    else "; pamid converts only units of lengths, angles, pressures, times and voltages"
                ),
            )
        if f != 1.0:
            out[name] = f
    return out


def check_physical(spec: ParamSpec, values: Mapping[str, float], where: str = "parameters.") -> None:
    """Refuse parameter values (user units) outside the physical validity their model declares
    (:attr:`~pamid.models.base.Param.minimum` and :attr:`~pamid.models.base.Param.maximum`).

    Parameters
    ----------
    spec : ParamSpec
        The model's parameters.
    values : mapping of str to float
        Values by name, in the model's user units; names not in ``spec`` are not checked.
    where : str
        Where the values come from, for the message: the parameter's name is appended to it
        (``"FILE: parameters."``).

    Raises
    ------
    ModelError
        Naming the first parameter outside its validity, its value and the limit.
    """
    for p in spec:
        v = values.get(p.name)
        if v is not None and p.outside_limits(float(v)):
            unit = f" {p.unit}" if p.unit not in _DIMENSIONLESS else ""
            raise ModelError(
                f"{p.name} = {float(v):g}{unit} lies outside the model's physical validity: "
                f"{p.name} must be {p.limits_text()}",
                where=f"{where}{p.name}",
                hint=f"the search range of {p.name} is [{p.lower:g}, {p.upper:g}]{unit}",
            )


#: the hint of a parameter file that lacks some of the model's parameters (``--params``)
MISSING_HINT = (
    "give every parameter of the model, as a params.yaml of pamid identify does, or pass --defaults to fill "
    "the missing ones from the model's defaults; in the API: load_params(..., defaults=True)"
)
#: the same for a parameter file named in a config (synth, control)
MISSING_HINT_CONFIG = (
    "give every parameter of the model in the file, as a params.yaml of pamid identify does, or give the "
    "config's parameters: as a mapping {name: value}, where names not given take the model's defaults"
)


def load_params(
    path: str | Path,
    spec: ParamSpec = ARM_PARAMS,
    model: str | None = None,
    *,
    defaults: bool = False,
    missing_hint: str = MISSING_HINT,
) -> dict[str, float]:
    """Read a parameter file: a ``params.yaml`` written by identify (``parameters:`` key)
    or a plain mapping ``{name: value}`` in the model's user units (default: the arm's).

    Parameters
    ----------
    path : str or Path
        The file.
    spec : ParamSpec
        The model's parameters: their names, user units and physical validity.
    model : str, optional
        The config's model: a ``params.yaml`` names its model, which must match.
    defaults : bool
        Fill the parameters the file does not give from the model's defaults. Without it a
        missing parameter is an error.
    missing_hint : str
        The hint of the error for missing parameters (what fills them where the file is read).

    Returns
    -------
    dict of str to float
        Every parameter of ``spec``, in its order, in the model's user units.

    Raises
    ------
    ConfigError
        The file is missing, names another model or an unknown parameter, a value is not a
        finite number (a boolean, an integer too large for a float), a parameter is missing
        (without ``defaults``), or ``units:`` declares a unit that cannot be converted to the
        model's.
    ModelError
        A value lies outside the physical validity its parameter declares.

    Notes
    -----
    A ``params.yaml``'s ``units:`` entry that is not the model's unit is honoured: a value in
    a unit :mod:`pamid.io.units` converts to the model's (``m`` for a length in ``mm``) is
    converted, any other is refused naming the parameter, the declared and the model's unit.
    """
    if not Path(path).exists():
        raise ConfigError("parameter file not found", where=str(path), hint="check the --params path")
    data = read_yaml(path)
    document = isinstance(data.get("parameters"), dict)
    if model is not None:
        named = data.get("model") if document else None
        if named is not None and named != model:
            raise ConfigError(
                f"the parameter file is for model {named!r}, the config's model is {model!r}",
                where=f"{path}: model",
                hint="pass the params.yaml identified with this config",
            )
    given = read_named_values(path, "parameters", spec.names, "parameter", data)
    if document:
        for name, f in _declared_units(path, data, spec).items():
            if name in given:
                given[name] *= f
    missing = [n for n in spec.names if n not in given]
    if missing and not defaults:
        raise ConfigError(
            f"missing {len(missing)} of the model's {len(spec)} parameters: {', '.join(missing)}",
            where=str(path),
            hint=missing_hint,
        )
    check_physical(spec, given, f"{path}: parameters." if document else f"{path}: ")
    return spec.as_dict(spec.from_dict(given))
