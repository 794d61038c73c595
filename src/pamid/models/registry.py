"""The model registry: every model a config can name, described once.

Each model module exports one :class:`ModelDescriptor` (``DESCRIPTOR``): its name, its
:class:`~pamid.models.base.Model` class, the schema of its fixed constants, the report units
of its outputs, its default log format and the hooks a model may need (how a log becomes
its inputs and outputs, model-specific config checks, parameter values its options force).
The config layer, the API, the CLI and the reports loop over the registry. What one layer
alone does for one built-in model (the arm's closed loop, its closed-loop synthetic logs)
lives in that layer, keyed by the model's name (:mod:`pamid.control.plants`,
:mod:`pamid.synthesis`).

Three sources of models:

- the built-in ones (``pam-arm``, ``pam-joint``, ``cascaded-tanks``);
- installed packages, through the entry-point group ``pamid.models`` (an entry point names a
  :class:`ModelDescriptor` or a :class:`~pamid.models.base.Model` subclass);
- a user's own Python file, named in a config as ``model: {python: path/to/file.py:ClassName}``
  (the path relative to the config's folder), loaded by :func:`load_python_model`.

A model that is only a :class:`Model` subclass gets a descriptor made by
:func:`describe`: its constants are the dataclass fields of the class (given in the config's
``constants:`` under their own names, in the units the class documents), its signals are
its inputs and outputs, and the report unit of each output is the ``report_units`` class
attribute's or the SI unit of its ``quantities`` entry.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from pamid.errors import ModelError
from pamid.models.base import Model, ParamSpec
from pamid.models.descriptor import _QUANTITY_UNITS, ModelDescriptor, by_name

__all__ = [
    "ModelDescriptor",
    "describe",
    "builtin",
    "get",
    "names",
    "load_python_model",
    "resolve",
    "check_model",
    "by_name",
    "ENTRY_POINT_GROUP",
]

ENTRY_POINT_GROUP = "pamid.models"

# ---------------------------------------------------------------- descriptors of plain Model classes


def _constants_schema(cls: type) -> type | None:
    """A pydantic schema of a Model dataclass's fields (unknown keys refused), or None."""
    if not dataclasses.is_dataclass(cls):
        return None
    fields = [f for f in dataclasses.fields(cls) if f.init]
    if not fields:
        return None
    from pydantic import ConfigDict, create_model

    spec: dict[str, Any] = {}
    for f in fields:
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[operator]
        typ = type(default) if isinstance(default, (int, float, str, bool)) else Any
        if typ is int:
            typ = float
        spec[f.name] = (typ, default)
    schema = create_model(f"{cls.__name__}Constants", __config__=ConfigDict(extra="forbid"), **spec)
    schema.model = lambda self: cls(**self.model_dump())  # type: ignore[attr-defined]
    return schema


def describe(cls: type, name: str | None = None, source: str = "built-in") -> ModelDescriptor:
    """A :class:`ModelDescriptor` for a :class:`Model` subclass that brings none of its own."""
    if not (isinstance(cls, type) and issubclass(cls, Model)):
        raise ModelError(
            f"{getattr(cls, '__name__', cls)!r} is not a subclass of pamid.models.base.Model",
            where=source,
            hint="derive the model class from pamid.models.base.Model",
        )
    quantities = dict(getattr(cls, "quantities", {}) or {})
    chosen = dict(getattr(cls, "report_units", {}) or {})
    report = {}
    for out in cls.outputs:
        q = quantities.get(out, "dimensionless")
        accepted = _QUANTITY_UNITS.get(q, ("1",))
        first = chosen.get(out, accepted[0])
        report[out] = (first,) + tuple(u for u in accepted if u != first)
    return ModelDescriptor(
        name=name or cls.name,
        model_class=cls,
        constants=_constants_schema(cls),
        summary=(cls.__doc__ or "").strip().split("\n")[0],
        report_units=report,
        source=source,
    )


# ---------------------------------------------------------------- the registry

_BUILTIN: dict[str, ModelDescriptor] | None = None


def builtin() -> dict[str, ModelDescriptor]:
    """The built-in models and those of installed packages (entry points), by name."""
    global _BUILTIN
    if _BUILTIN is None:
        from pamid.models import arm, elbow, tanks

        found = {d.name: d for d in (arm.DESCRIPTOR, elbow.DESCRIPTOR, tanks.DESCRIPTOR)}
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            if ep.name in found:
                continue
            try:
                obj = ep.load()
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # an installed plug-in that does not import (or exits at import)
                raise ModelError(
                    f"the model plug-in {ep.name!r} ({ep.value}) does not load: {exc}",
                    where=f"entry point group {ENTRY_POINT_GROUP}",
                    hint="fix or uninstall the package that provides it",
                ) from None
            desc = obj if isinstance(obj, ModelDescriptor) else describe(obj, ep.name, f"entry point {ep.value}")
            found[ep.name] = dataclasses.replace(desc, name=ep.name)
        _BUILTIN = found
    return _BUILTIN


def names() -> tuple[str, ...]:
    """Names a config's ``model:`` may give."""
    return tuple(builtin())


def get(name: str) -> ModelDescriptor:
    """The descriptor of a registered model; ModelError listing the known ones."""
    found = builtin()
    if name not in found:
        import difflib

        close = difflib.get_close_matches(name, list(found), n=1)
        raise ModelError(
            f"unknown model {name!r}",
            where="model",
            hint=(f"did you mean {close[0]!r}? " if close else "")
            + f"known models: {', '.join(found)}; or {{python: file.py:ClassName}} for your own",
        )
    return found[name]


_LOADED: dict[tuple[str, str], ModelDescriptor] = {}


def load_python_model(spec: str, base: Path | None = None) -> ModelDescriptor:
    """Load ``"path/to/file.py:ClassName"`` (the path relative to ``base``) as a model.

    The file is imported as a module of a stable name (derived from its resolved path), so
    that numba's disk cache of the compiled kernels is found again by the next run. The
    class may be a :class:`Model` subclass or a :class:`ModelDescriptor` instance.
    """
    if not isinstance(spec, str) or ":" not in spec:
        raise ModelError(
            f"a python model is given as 'path/to/file.py:ClassName', got {spec!r}",
            where="model.python",
            hint="e.g. model: {python: model.py:MuscleBench}",
        )
    path_text, _, attr = spec.rpartition(":")
    path = Path(path_text).expanduser()
    if not path.is_absolute() and base is not None:
        path = base / path
    path = path.resolve()
    key = (str(path), attr)
    if key in _LOADED:
        return _LOADED[key]
    if not path.is_file():
        raise ModelError("model file not found", where=str(path), hint="check the path in model.python")
    mod_name = "pamid_user_model_" + hashlib.sha256(str(path).encode()).hexdigest()[:12]
    module = sys.modules.get(mod_name)
    if module is None:
        sp = importlib.util.spec_from_file_location(mod_name, path)
        if sp is None or sp.loader is None:
            raise ModelError("cannot import the model file", where=str(path), hint="give a .py file")
        module = importlib.util.module_from_spec(sp)
        sys.modules[mod_name] = module
        try:
            sp.loader.exec_module(module)
        except KeyboardInterrupt:  # Ctrl-C, SIGTERM or SIGHUP while importing: an interrupt, not an error
            del sys.modules[mod_name]
            raise
        except ModelError:  # a model written as equations that pamid cannot turn into kernels
            del sys.modules[mod_name]
            raise
        except BaseException as exc:  # an error, or sys.exit() or another BaseException at import
            del sys.modules[mod_name]
            line = _user_line(exc, path)
            exited = isinstance(exc, SystemExit)
            raise ModelError(
                f"the model file does not import: {type(exc).__name__}"
                + (f" (it calls sys.exit({getattr(exc, 'code', None)!r}) at import)" if exited else f": {exc}"),
                where=f"{path}{line}",
                hint="a model file is imported, not run: put its script code under if __name__ == '__main__':"
                if exited
                else "fix the error in the model file",
            ) from None
    obj = getattr(module, attr, None)
    if obj is None:
        known = [n for n, v in vars(module).items() if isinstance(v, type) and issubclass(v, Model) and v is not Model]
        raise ModelError(
            f"no {attr!r} in the model file", where=str(path), hint=f"model classes there: {', '.join(known) or 'none'}"
        )
    if isinstance(obj, ModelDescriptor):
        desc = dataclasses.replace(obj, source=str(path))
    else:
        desc = describe(
            obj, getattr(obj, "name", attr) if getattr(obj, "name", "model") != "model" else attr, source=str(path)
        )
    check_model(desc)
    _LOADED[key] = desc
    return desc


def resolve(model: Any, base: Path | None = None) -> ModelDescriptor:
    """The descriptor of a config's ``model:`` value: a registered name or ``{python: ...}``."""
    if isinstance(model, ModelDescriptor):
        return model
    if isinstance(model, str):
        return get(model)
    python = getattr(model, "python", None)
    if python is None and isinstance(model, Mapping):
        python = model.get("python")
    if python is not None:
        return load_python_model(python, base)
    raise ModelError(f"model must be a model name or {{python: file.py:ClassName}}, got {model!r}", where="model")


def _user_line(exc: BaseException, path: Path) -> str:
    """``:LINE`` of the innermost traceback frame in ``path``, or ''."""
    tb = exc.__traceback__
    line = ""
    while tb is not None:
        if Path(tb.tb_frame.f_code.co_filename).resolve() == path:
            line = f":{tb.tb_lineno}"
        tb = tb.tb_next
    if not line and isinstance(exc, SyntaxError) and exc.lineno:
        line = f":{exc.lineno}"
    return line


# ---------------------------------------------------------------- checking a model


def _where(desc: ModelDescriptor, fn, exc: BaseException | None = None) -> str:
    """``FILE:LINE: function`` of a model function: the line that raised ``exc`` when it is in
    the function's file, else the function's first line."""
    code = getattr(fn, "__code__", None)
    name = getattr(fn, "__name__", "?")
    if code is None:
        return f"{desc.source}: {name}"
    line = _user_line(exc, Path(code.co_filename).resolve()).lstrip(":") if exc is not None else ""
    return f"{code.co_filename}:{line or code.co_firstlineno}: {name}"


def check_model(desc: ModelDescriptor, y0: Mapping[str, float] | None = None) -> None:
    """Check a model's declarations and run its kernels once in numpy form at its default
    parameters, so that a mistake is one clear line naming the file and the function
    (wrong shapes, a kernel that raises), before the compiler sees it.

    With ``y0`` (the first sample of a log: measured outputs and inputs by name, SI), the
    kernels run at the state :meth:`Model.initial_state` makes of it, and a derivative or
    output that is NaN or left unwritten there is an error too."""
    cls = desc.model_class
    src = desc.source
    for attr in ("states", "inputs", "outputs"):
        val = getattr(cls, attr, ())
        if not (isinstance(val, tuple) and val and all(isinstance(v, str) for v in val)):
            raise ModelError(f"{cls.__name__}.{attr} must be a non-empty tuple of names, got {val!r}", where=src)
    for attr in ("derivative", "output", "check"):
        if not callable(getattr(cls, attr, None)):
            raise ModelError(
                f"{cls.__name__} has no {attr}(...) kernel",
                where=src,
                hint="see docs/models.md for the lane-form kernels a model provides",
            )
    try:
        model = desc.default_model()
        spec = model.params
    except ModelError:
        raise
    except Exception as exc:
        raise ModelError(
            f"{cls.__name__} cannot be built with its default constants: {type(exc).__name__}: {exc}", where=src
        ) from None
    if not isinstance(spec, ParamSpec):
        raise ModelError(f"{cls.__name__}.params must be a ParamSpec, got {type(spec).__name__}", where=src)
    S, U, Y = model.n_states, model.n_inputs, model.n_outputs
    theta = spec.to_si(spec.defaults)[None, :]
    try:
        c, valid = model.pack(theta)
    except ModelError as exc:
        if exc.where:  # it names the model's own line (a model written as equations)
            raise
        raise ModelError(f"pack() failed at the default parameters: {exc.what}", where=_where(desc, cls.pack)) from None
    except Exception as exc:
        raise ModelError(
            f"pack() failed at the default parameters: {type(exc).__name__}: {exc}",
            where=_where(desc, type(model).pack, exc),
        ) from None
    c = np.asarray(c, dtype=float)
    if c.ndim != 2 or c.shape[1] != 1 or np.shape(valid) != (1,):
        raise ModelError(
            f"pack() must return constants (K, N) and validity (N,); for N = 1 it gave {c.shape} and {np.shape(valid)}",
            where=_where(desc, type(model).pack),
        )
    at_log = y0 is not None
    y0 = dict(y0) if y0 is not None else {name: 0.0 for name in model.inputs + model.outputs}
    try:
        x0 = np.asarray(model.initial_state(y0, {}, c), dtype=float)
    except Exception as exc:
        raise ModelError(
            f"initial_state() failed: {type(exc).__name__}: {exc}", where=_where(desc, type(model).initial_state, exc)
        ) from None
    if x0.shape != (S, 1):
        raise ModelError(
            f"initial_state() must return ({S}, N) for the {S} states {', '.join(model.states)}; "
            f"for N = 1 it gave {x0.shape}",
            where=_where(desc, type(model).initial_state),
        )
    every = slice(None)
    u = np.array([[float(y0.get(name, 0.0))] for name in model.inputs]).reshape(U, 1)
    dx = np.full((S, 1), np.nan)
    y = np.full((Y, 1), np.nan)
    for fn, args in (
        (cls.prepare, (u, c, every)),
        (cls.derivative, (x0.copy(), u, c, dx, every)),
        (cls.output, (x0.copy(), u, c, y, every) if cls.output_inputs else (x0.copy(), c, y, every)),
        (cls.check, (x0.copy(), c, every)),
    ):
        try:
            with np.errstate(all="ignore"):
                fn(*args)
        except IndexError as exc:
            raise ModelError(
                f"index out of range ({exc}): the blocks are x ({S} states), u ({U} inputs), "
                f"c ({c.shape[0]} constants), y ({Y} outputs), indexed [row, w]",
                where=_where(desc, fn),
            ) from None
        except Exception as exc:
            raise ModelError(
                f"{type(exc).__name__}: {exc} (called in numpy form, w = slice(None))",
                where=_where(desc, fn, exc),
                hint="use numpy functions and pamid.models.ops helpers "
                "(where, maximum, clip) instead of if / min / max",
            ) from None
    if not at_log:
        return
    bad = [model.states[j] for j in range(S) if np.isnan(dx[j, 0])]
    if bad and bool(np.all(valid)):
        raise ModelError(
            f"derivative gives NaN (or leaves unwritten) d{', d'.join(bad)}/dt at the default "
            "parameters and the first sample of the first log",
            where=_where(desc, cls.derivative),
            hint="write every dx[j, w]; guard divisions and roots that fail at that state",
        )
    missing = [model.outputs[j] for j in range(Y) if np.isnan(y[j, 0])]
    if missing:
        raise ModelError(
            f"output left {', '.join(missing)} unwritten or NaN",
            where=_where(desc, cls.output),
            hint="write every y[j, w]",
        )


# ---------------------------------------------------------------- compile errors


def _standalone_error(model) -> str | None:
    """numba's error for the first of ``model``'s lane kernels that does not compile on its
    own (lane arguments typed as in the simulator), or None. Inlined into the simulator's
    kernel, a kernel's error is reported in the simulator's context (a name of the model's
    module then reads as undefined, without its file and line); compiled on its own it
    points at the model's file, line and function."""
    from numba import njit, types

    block, lane = types.float64[:, ::1], types.int64
    signatures = {
        "derivative": (block, block, block, block, lane),
        "output": (block, block, block, lane),
        "check": (block, block, lane),
        "prepare": (block, block, lane),
    }
    for name, sig in signatures.items():
        fn = getattr(type(model), name, None)
        fn = getattr(fn, "py_func", fn)
        if fn is None:
            continue
        try:
            njit(sig, cache=False, error_model="numpy")(fn)
        except Exception as exc:  # numba's errors have no common base here
            return str(exc)
    return None


def compile_error(exc: BaseException, model) -> ModelError:
    """A one-line :class:`ModelError` for a numba error raised while compiling ``model``'s
    kernels: the innermost reason and the model file, line and function it points at (the
    deepest frame outside numba and pamid), e.g. a plain Python function called from a
    kernel without ``@kernel``."""
    import re

    text = re.sub(r"\x1b\[[0-9;]*m", "", _standalone_error(model) or str(exc))  # no terminal colours
    lines = text.splitlines()
    frame = re.compile(r'File "(.+?)", line (\d+):')
    skip = (str(Path(np.__file__).parents[1]), str(Path(__file__).parents[1]))
    where, reason = None, None
    for i, line in enumerate(lines):
        m = frame.search(line)
        if m is None:
            continue
        path = Path(m.group(1))
        full = str(path.resolve()) if not path.is_absolute() else str(path)
        if "site-packages" in full or full.startswith(skip):
            continue
        func = ""
        for nxt in lines[i + 1 : i + 4]:
            d = re.search(r"def (\w+)\(", nxt)
            if d:
                func = d.group(1)
                break
        where = f"{full}:{m.group(2)}" + (f": {func}" if func else "")
        for prev in reversed(lines[:i]):
            p = prev.strip()
            if p and not p.startswith(("During", "Rejected", ">>>", "raised from", "^", "File")):
                reason = p
                break
    if reason is None:
        first = next((ln.strip() for ln in lines if ln.strip()), type(exc).__name__)
        reason = first
    name = getattr(model, "name", type(model).__name__)
    return ModelError(
        f"numba cannot compile the kernels of model {name}: {reason}",
        where=where or getattr(type(model), "__module__", ""),
        hint="a function called from a kernel needs @kernel (pamid.models.base.kernel); use numpy "
        "functions and pamid.models.ops helpers only",
    )
