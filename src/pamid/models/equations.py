"""A model written as its equations: ``rhs(x, u, p)`` and ``output(x, u, p)`` by name.

A subclass of :class:`Equations` declares its states, inputs, outputs and parameters and
writes plain, scalar functions of named quantities, in the style of python-control's
``updfcn`` / ``outfcn``::

    @dataclass(frozen=True)
    class Tank(Equations):
        area_cm2: float = 50.0                    # a constant: a dataclass field
        states, inputs, outputs = ("h",), ("q_in",), ("h",)
        parameters = (Param("k", "m^2.5/s", 1.0, "m^2.5/s", 1e-4, 1e-6, 1e-2, "outflow", **POSITIVE),)

        def derived(self, p):                     # once per candidate (numpy rows)
            return {"inv_area": 1.0 / (self.area_cm2 * 1e-4)}

        @staticmethod
        def rhs(x, u, p):                         # the state derivatives, in ``states`` order
            return ((u.q_in - p.k * np.sqrt(maximum(x.h, 0.0))) * p.inv_area,)

        @staticmethod
        def output(x, u, p):                      # the outputs, in ``outputs`` order
            return (x.h,)

``x.NAME``, ``u.NAME`` and ``p.NAME`` (or ``p["NAME"]``) name a state, an input and a
per-candidate number: a parameter (SI), a numeric constant of the dataclass (as given), or a
value :meth:`Equations.derived` returns. From these functions pamid generates the lane-form
kernels of :mod:`pamid.models.base` (``derivative``, ``output``, ``check``), the packed
constants' layout and :meth:`~pamid.models.base.Model.pack`; the numpy backend and the
float32 copy (:mod:`pamid.sim.single`) follow from the kernels as for a hand-written model.
An output may read the inputs (a measured command, a voltage). The functions follow the
kernels' rules: arithmetic, ``numpy`` functions and the branch-free helpers of
:mod:`pamid.models.ops` (``where``, ``maximum``, ``clip``) instead of ``if``, ``min`` and
``max``; a helper function they call is decorated with :func:`~pamid.models.base.kernel`.

The default :meth:`Equations.initial_state` starts each state from the measured output or
the input of the same name (an array per candidate under ``simulator.initial_state:
estimate``), or from the declared :attr:`Equations.rates` (a state that is the time
derivative of an output starts at that output's measured rate), else at 0; override
:meth:`Equations.start` for anything else.
"""

from __future__ import annotations

import ast
import functools
import inspect
import itertools
import linecache
import sys
import textwrap
from collections.abc import Callable, Mapping
from dataclasses import fields, is_dataclass
from typing import Any, ClassVar

import numpy as np

from pamid.errors import ModelError
from pamid.models.base import Model, Param, ParamSpec, as_population
from pamid.models.ops import Inlined

__all__ = ["Equations", "Named"]

_ids = itertools.count()
#: where each packed number is first read in a model's equations, for the message of a missing one
_FIRST_USE: dict[tuple[int, str], str] = {}


class Named:
    """Named rows of a ``(K, N)`` block: ``p.J_S`` and ``p["J_S"]`` are row ``J_S`` (N,).

    What :meth:`Equations.derived`, :meth:`Equations.valid` and :meth:`Equations.start`
    receive: the parameters (SI) and constants of every candidate, by name.
    """

    def __init__(self, rows: Mapping[str, np.ndarray]) -> None:
        self.__dict__["_rows"] = dict(rows)

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["_rows"][name]
        except KeyError:
            raise AttributeError(f"no parameter or constant named {name!r}") from None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.__getattr__(name)

    def __contains__(self, name: str) -> bool:
        return name in self.__dict__["_rows"]


def _source(fn: Callable) -> tuple[ast.FunctionDef, str, int]:
    """The parsed function, its file and its first line."""
    py = fn.__func__ if isinstance(fn, staticmethod) else fn
    try:
        lines, first = inspect.getsourcelines(py)
    except (OSError, TypeError):
        raise ModelError(
            f"the source of {py.__qualname__} is not available",
            hint="write the model's equations in a file (a notebook cell keeps no source)",
        ) from None
    tree = ast.parse(textwrap.dedent("".join(lines)))
    node = tree.body[0]
    assert isinstance(node, ast.FunctionDef)
    node.decorator_list = []
    return node, inspect.getsourcefile(py) or "<equations>", first


class _Names(ast.NodeTransformer):
    """``x.NAME`` -> ``x[i, w]``, ``u.NAME`` -> ``u[j, w]``, ``p.NAME`` -> ``c[k, w]``."""

    def __init__(self, roles: dict[str, tuple[str, dict[str, int]]], rows: dict[str, int], where: Callable) -> None:
        self.roles, self.rows, self.where = roles, rows, where

    def _name(self, node: ast.expr) -> str | None:
        if isinstance(node, ast.Attribute):
            return node.attr
        if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
            return node.slice.value if isinstance(node.slice.value, str) else None
        return None

    def _visit_ref(self, node: ast.Attribute | ast.Subscript) -> ast.AST:
        base = node.value
        if isinstance(base, ast.Name) and base.id in self.roles:
            name = self._name(node)
            target, index = self.roles[base.id]
            if name is None:
                raise ModelError(
                    f"{base.id}[...] must name a quantity by a string, e.g. {base.id}['theta']", where=self.where(node)
                )
            if target == "c":
                row = self.rows.setdefault(name, len(self.rows))
                _FIRST_USE.setdefault((id(self.rows), name), self.where(node))
            elif name in index:
                row = index[name]
            else:
                raise ModelError(
                    f"{base.id}.{name}: no such {'state' if target == 'x' else 'input'}",
                    where=self.where(node),
                    hint=f"known: {', '.join(index) or 'none'}",
                )
            return ast.copy_location(
                ast.Subscript(
                    value=ast.Name(id=target, ctx=ast.Load()),
                    slice=ast.Tuple(elts=[ast.Constant(row), ast.Name(id="w", ctx=ast.Load())], ctx=ast.Load()),
                    ctx=ast.Load(),
                ),
                node,
            )
        return self.generic_visit(node)

    visit_Attribute = _visit_ref
    visit_Subscript = _visit_ref


def _generate(cls: type[Model], fn: Callable, kind: str, rows: dict[str, int]) -> tuple[Inlined, bool]:
    """The lane-form kernel of one equation function; whether it reads the inputs."""
    node, path, first = _source(fn)
    args = [a.arg for a in node.args.args]
    if len(args) != 3:
        raise ModelError(
            f"{cls.__name__}.{node.name} must take (x, u, p), got ({', '.join(args)})",
            where=f"{path}:{first}",
        )
    xs, us, ps = args

    def where(n: ast.AST) -> str:
        return f"{path}:{first + getattr(n, 'lineno', 1) - 1}: {cls.__name__}.{node.name}"

    states = {n: i for i, n in enumerate(cls.states)}
    inputs = {n: i for i, n in enumerate(cls.inputs)}
    uses_u = any(isinstance(n, ast.Name) and n.id == us for n in ast.walk(node))
    body = [_Names({xs: ("x", states), us: ("u", inputs), ps: ("c", {})}, rows, where).visit(s) for s in node.body]
    if kind == "check" and uses_u:
        raise ModelError(f"{cls.__name__}.check reads the inputs; a check sees the state only", where=where(node))
    out = {"derivative": "dx", "output": "y"}.get(kind)
    size = {"derivative": len(cls.states), "output": len(cls.outputs)}.get(kind)
    if out is not None:
        last = body[-1]
        if not isinstance(last, ast.Return) or last.value is None:
            raise ModelError(f"{cls.__name__}.{node.name} must end with `return (...)`", where=where(last))
        ret = last.value
        elts = ret.elts if isinstance(ret, (ast.Tuple, ast.List)) else None
        if elts is not None and len(elts) != size:
            what = "states" if kind == "derivative" else "outputs"
            raise ModelError(
                f"{cls.__name__}.{node.name} returns {len(elts)} values for {size} {what}", where=where(ret)
            )
        stmts: list[ast.stmt] = []
        if elts is None:  # a tuple built before the return
            stmts.append(ast.Assign(targets=[ast.Name(id="_ret", ctx=ast.Store())], value=ret))
            elts = [
                ast.Subscript(value=ast.Name(id="_ret", ctx=ast.Load()), slice=ast.Constant(j), ctx=ast.Load())
                for j in range(size or 0)
            ]
        for j, e in enumerate(elts):
            target = ast.Subscript(
                value=ast.Name(id=out, ctx=ast.Load()),
                slice=ast.Tuple(elts=[ast.Constant(j), ast.Name(id="w", ctx=ast.Load())], ctx=ast.Load()),
                ctx=ast.Store(),
            )
            stmts.append(ast.Assign(targets=[target], value=e))
        body = body[:-1] + [ast.copy_location(s, last) for s in stmts]
    signature = {
        "derivative": ["x", "u", "c", "dx", "w"],
        "output": ["x", "u", "c", "y", "w"] if uses_u else ["x", "c", "y", "w"],
        "check": ["x", "c", "w"],
    }[kind]
    gen = f"_pamid_{cls.__name__}_{kind}_{next(_ids)}"
    module = ast.parse(f"def {gen}({', '.join(signature)}):\n    pass\n")
    module.body[0].body = body  # type: ignore[attr-defined]
    ast.copy_location(module.body[0], node)
    ast.fix_missing_locations(module)
    src = ast.unparse(module) + "\n"
    ast.increment_lineno(module, first - 1)  # the user's lines: errors name them
    py = fn.__func__ if isinstance(fn, staticmethod) else fn
    return _publish(cls, gen, src, module, path, py.__globals__), uses_u


def _publish(cls: type[Model], gen: str, src: str, code: Any, filename: str, scope: dict) -> Inlined:
    """Compile a generated kernel (``code``: an AST with the user's file and lines, or the
    source ``src``) as an :class:`Inlined` attribute of the model's module; ``src`` is kept as
    ``__pamid_source__`` for :mod:`pamid.sim.single`'s float32 copy."""
    space: dict[str, Any] = {}
    exec(compile(code, filename, "exec"), scope, space)  # noqa: S102 - the model's own code, rewritten
    space[gen].__pamid_source__ = src
    kern = Inlined(space[gen])
    kern.__module__ = cls.__module__
    kern.__qualname__ = kern.__name__ = gen  # type: ignore[attr-defined]  # set by functools.update_wrapper
    mod = sys.modules.get(cls.__module__)
    if mod is not None:  # pickled by reference in numba's cache key (Inlined.__reduce__)
        setattr(mod, gen, kern)
    return kern


def _default_check(cls: type[Model]) -> Inlined:
    """A check that every state is finite."""
    gen = f"_pamid_{cls.__name__}_check_{next(_ids)}"
    terms = " & ".join(f"np.isfinite(x[{j}, w])" for j in range(len(cls.states))) or "True"
    src = f"def {gen}(x, c, w):\n    return {terms}\n"
    filename = f"<pamid: the default check of {cls.__module__}.{cls.__qualname__}>"
    linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
    return _publish(cls, gen, src, src, filename, {"np": np})


@functools.lru_cache(maxsize=256)
def _derived_names(model: Equations) -> frozenset[str]:
    spec = model.params
    return frozenset(model._given(spec.to_si(spec.defaults)[None, :]))


@functools.lru_cache(maxsize=256)
def _layout(model: Equations) -> dict[str, int]:
    rows = dict(type(model).rows)
    spec = model.params
    given = model._given(spec.to_si(spec.defaults)[None, :])
    missing = [name for name in rows if name not in given]
    if missing:
        raise ModelError(
            f"p.{missing[0]} is no parameter, constant or derived value",
            where=type(model)._first_use.get(missing[0]) or type(model).__name__,
            hint=f"parameters: {', '.join(spec.names)}; return {missing[0]!r} from derived()",
        )
    for name in given:
        rows.setdefault(name, len(rows))
    return rows


class Equations(Model):
    """Base class of a model written as its equations (see the module docstring).

    Class attributes to set: ``name``, ``states``, ``inputs``, ``outputs``, ``parameters``
    (a tuple of :class:`~pamid.models.base.Param`, or override :attr:`params`), and
    optionally ``quantities``, ``report_units``, ``rates``, ``step_tolerance``,
    ``window_starts``. Functions (static methods): ``rhs(x, u, p)`` -> the state
    derivatives (SI per s), ``output(x, u, p)`` -> the outputs (SI), ``check(x, u, p)`` ->
    whether the state is physical (default: every state finite; it may not read ``u``).
    Methods on the instance: :meth:`derived`, :meth:`valid`, :meth:`start`. Constants are the
    dataclass fields of the subclass.
    """

    #: the identifiable parameters
    parameters: ClassVar[tuple[Param, ...]] = ()
    #: ``{state: output}``: states that are the time derivative of an output (a velocity),
    #: started at that output's measured rate
    rates: ClassVar[Mapping[str, str]] = {}
    #: the packed constants' rows, by name (generated)
    rows: ClassVar[Mapping[str, int]] = {}
    _first_use: ClassVar[Mapping[str, str]] = {}

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        rhs, out, chk = cls.__dict__.get("rhs"), cls.__dict__.get("output"), cls.__dict__.get("check")
        if rhs is None and out is None:
            return  # an intermediate base class
        if rhs is None or out is None:
            raise ModelError(f"{cls.__name__} must define both rhs(x, u, p) and output(x, u, p)")
        rows: dict[str, int] = {}
        derivative, _ = _generate(cls, rhs, "derivative", rows)
        output, output_inputs = _generate(cls, out, "output", rows)
        check = _generate(cls, chk, "check", rows)[0] if chk is not None else _default_check(cls)
        cls.rhs_equations, cls.output_equations = rhs, out  # type: ignore[attr-defined]
        cls.derivative = staticmethod(derivative)  # type: ignore[assignment]
        cls.output = staticmethod(output)  # type: ignore[assignment]
        cls.check = staticmethod(check)  # type: ignore[assignment]
        cls.output_inputs = output_inputs
        cls.rows = dict(rows)
        cls._first_use = {name: _FIRST_USE.pop((id(rows), name), "") for name in rows}

    # ---------------------------------------------------------------- what a subclass may override
    @property
    def params(self) -> ParamSpec:
        """The identifiable parameters (:attr:`parameters`)."""
        return ParamSpec(tuple(type(self).parameters))

    def derived(self, p: Named) -> Mapping[str, Any]:
        """Numbers the equations read as ``p.NAME``, computed once per candidate from the
        parameters (SI) and constants in ``p`` (rows ``(N,)``); default none."""
        return {}

    def valid(self, p: Named) -> np.ndarray | bool:
        """Which candidates are physical beyond their parameters' declared limits (``(N,)``
        bool); default all."""
        return True

    def start(self, y0: Mapping[str, Any], dy0: Mapping[str, float], p: Named) -> Mapping[str, Any]:
        """The state at a log's first sample by name (SI; scalars or ``(N,)`` arrays); a state
        left out starts by the rule of the module docstring. Default: none given."""
        return {}

    # ---------------------------------------------------------------- generated
    def _constants(self) -> dict[str, float]:
        if not is_dataclass(self):
            return {}
        return {
            f.name: float(getattr(self, f.name))
            for f in fields(self)
            if isinstance(getattr(self, f.name), (int, float)) and not isinstance(getattr(self, f.name), bool)
        }

    def layout(self) -> dict[str, int]:
        """Every row of the packed constants by name: first those the equations read
        (:attr:`rows`, in the kernels' order), then the other parameters, constants and
        derived numbers (for :meth:`start`)."""
        return _layout(self)

    def __getattr__(self, name: str) -> float:
        """A derived number that is the same for every candidate (``model.p_atm``, which the
        log loader adds to gauge pressures), as a float."""
        if name.startswith("_") or name not in type(self).rows and name not in _derived_names(self):
            raise AttributeError(name)
        spec = self.params
        value = np.asarray(self._given(spec.to_si(np.stack([spec.lower, spec.upper])))[name], dtype=float)
        if value.size and np.all(value == value.flat[0]):
            return float(value.flat[0])
        raise AttributeError(f"{name} depends on the parameters")

    def _named(self, c: np.ndarray) -> Named:
        return Named({name: c[k] for name, k in self.layout().items()})

    def _given(self, th: np.ndarray) -> dict[str, Any]:
        n = th.shape[0]
        given: dict[str, Any] = {name: th[:, k] for k, name in enumerate(self.params.names)}
        for name, value in self._constants().items():
            given.setdefault(name, np.full(n, value))
        with np.errstate(all="ignore"):
            given.update({k: v for k, v in self.derived(Named(given)).items() if k not in given})
        return given

    def pack(self, theta_si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constants ``(K, N)`` in the order of :meth:`layout`: each parameter (SI), constant
        and derived number; valid: finite parameters inside their declared limits, finite
        derived numbers and :meth:`valid`. Invalid candidates get finite placeholders."""
        spec = self.params
        th = as_population(theta_si, len(spec))
        ok = np.all(np.isfinite(th), axis=1)
        for k, prm in enumerate(spec):
            v = th[:, k] / prm.scale
            if prm.minimum is not None:
                ok &= v > prm.minimum if prm.minimum_open else v >= prm.minimum
            if prm.maximum is not None:
                ok &= v < prm.maximum if prm.maximum_open else v <= prm.maximum
        safe = np.where(ok[:, None], th, spec.to_si(spec.defaults)[None, :])
        given, layout, n = self._given(safe), self.layout(), th.shape[0]
        with np.errstate(all="ignore"):
            ok &= np.broadcast_to(np.asarray(self.valid(Named(given)), dtype=bool), (n,))
        c = np.empty((len(layout), n))
        for name, k in layout.items():
            c[k] = np.broadcast_to(np.asarray(given[name], dtype=float), (n,))
        finite = np.all(np.isfinite(c), axis=0)
        ok &= finite
        c[:, ~finite] = np.nan_to_num(c[:, ~finite], nan=0.0, posinf=0.0, neginf=0.0)
        return np.ascontiguousarray(c), ok

    def initial_state(self, y0, dy0, c) -> np.ndarray:
        """Each state from :meth:`start`, else the measured output or input of its name, else
        its output's rate (:attr:`rates`), else 0; ``(S, N)`` SI."""
        n = c.shape[1]
        given = self.start(y0, dy0, self._named(c))
        x0 = np.zeros((len(self.states), n))
        for j, s in enumerate(self.states):
            if s in given:
                x0[j] = given[s]
            elif s in y0:
                x0[j] = y0[s]
            elif s in type(self).rates:
                x0[j] = dy0.get(type(self).rates[s], 0.0)
        return x0
