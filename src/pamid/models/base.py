"""The model protocol: what every simulated plant declares once, for every path.

A model is *data plus pure functions*. It declares its states, inputs, outputs and
parameters (:class:`ParamSpec`, with units and bounds), packs its constants, and provides
its kernels in **lane form**, written once for both backends of the simulator:

``derivative(x, u, c, dx, w)``
    writes lane ``w`` of ``dx`` = f(x, u; c): the time derivatives of the states (SI per s).
``output(x, c, y, w)``
    writes lane ``w`` of the outputs ``y`` = g(x; c).
``check(x, c, w) -> bool``
    whether lane ``w``'s state is physically meaningful (finite, positive volumes, ...); a
    candidate whose state fails the check is flagged unstable and scored worst.
``prepare(u, c, w)`` (optional)
    turns lane ``w``'s held inputs into what ``derivative`` takes, in place, once per sample
    (the arm: theta2 into 1 / J(theta2)); the default leaves them as they are.

Blocks have the quantity on the first axis and the lane on the second: ``x`` ``(S, W)``,
``u`` ``(U, W)``, ``c`` ``(K, W)``, ``dx`` ``(S, W)``, ``y`` ``(Y, W)``. In the compiled
simulator ``w`` is one lane's index, every ``x[j, w]`` is a scalar, and the loop over the
lanes with the kernel inlined is what LLVM vectorises (:mod:`pamid.sim.rk4`); in the numpy
backend ``w`` is ``slice(None)`` and every ``x[j, w]`` is a row over the population. So one
source gives both backends the same arithmetic. Kernels use the branch-free helpers of
:mod:`pamid.models.ops` (``where``, ``maximum``, ``clip``, ``col``) instead of ``if``,
``min`` or ``max``, and are decorated with :func:`kernel` (an :class:`~pamid.models.ops.Inlined`
function) so that the simulator can inline them and cache its compiled code.

``c`` is the model's *packed constants*: a ``(K, N)`` array of per-candidate numbers (SI)
made once per run by :meth:`Model.pack` from the physical parameters and the model's fixed
constants, so the hot loop does no unit conversion or derived-quantity work. Its rows are
named by a :class:`Layout`.
"""

from __future__ import annotations

import hashlib
import inspect
from collections import namedtuple
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from pamid.errors import ModelError
from pamid.models.ops import Inlined

__all__ = [
    "Param",
    "ParamSpec",
    "POSITIVE",
    "NON_NEGATIVE",
    "Model",
    "Layout",
    "extend_layout",
    "kernel",
    "no_prepare",
    "as_population",
    "column_forms",
]


@dataclass(frozen=True)
class Param:
    """One identifiable parameter.

    Parameters
    ----------
    name : str
        Gene name as used in configs and reports (e.g. ``"J_S"``).
    unit : str
        The user's unit (the paper's), in which ``default``, ``lower`` and ``upper``
        are given (e.g. ``"kg mm^2"``).
    scale : float
        Factor that turns a value in ``unit`` into SI (``1e-6`` for kg mm^2 -> kg m^2).
    si_unit : str
        The SI unit used inside (e.g. ``"kg m^2"``).
    default : float
        Default value, in ``unit`` (the paper's optimum for the arm).
    lower, upper : float
        Default search range, in ``unit``.
    description : str
        One line for reports and docs.
    minimum, maximum : float, optional
        The physical validity, in ``unit``: outside it the model is meaningless (a negative
        inertia) and :meth:`Model.pack` refuses the set; None: no limit on that side. A
        parameter file with a value outside is refused naming the limit; the search range
        (``lower``, ``upper``) is only where the search looks.
    minimum_open, maximum_open : bool
        Whether the limit itself is outside (``J_S > 0``) rather than inside (``B >= 0``).
    """

    name: str
    unit: str
    scale: float
    si_unit: str
    default: float
    lower: float
    upper: float
    description: str = ""
    minimum: float | None = None
    maximum: float | None = None
    minimum_open: bool = False
    maximum_open: bool = False

    def limits_text(self) -> str:
        """The physical validity as text (``> 0``, ``>= 0 and <= 1``); empty without one."""
        parts = []
        if self.minimum is not None:
            parts.append(f"{'>' if self.minimum_open else '>='} {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"{'<' if self.maximum_open else '<='} {self.maximum:g}")
        return " and ".join(parts)

    def outside_limits(self, value: float) -> bool:
        """True when ``value`` (``unit``) lies outside the declared physical validity (a NaN too)."""
        if value != value:
            return True
        lo, hi = self.minimum, self.maximum
        if lo is not None and (value <= lo if self.minimum_open else value < lo):
            return True
        return hi is not None and (value >= hi if self.maximum_open else value > hi)


#: keyword arguments of :class:`Param` for a parameter that must be > 0 (an inertia, a length)
POSITIVE: dict[str, Any] = {"minimum": 0.0, "minimum_open": True}
#: keyword arguments of :class:`Param` for a parameter that must be >= 0 (a friction)
NON_NEGATIVE: dict[str, Any] = {"minimum": 0.0}


@dataclass(frozen=True)
class ParamSpec:
    """An ordered, immutable set of :class:`Param` with unit conversion.

    Arrays of parameter values have the parameters on the *last* axis, in this order:
    ``(d,)`` for one set or ``(N, d)`` for a population.
    """

    params: tuple[Param, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ModelError(f"duplicate parameter names in {names}")
        for p in self.params:
            if not p.lower <= p.default <= p.upper:
                raise ModelError(f"default {p.default} of {p.name} lies outside its range [{p.lower}, {p.upper}]")
            if p.outside_limits(p.default):
                raise ModelError(
                    f"default {p.default} of {p.name} lies outside its physical validity {p.limits_text()}"
                )

    def __len__(self) -> int:
        return len(self.params)

    def __iter__(self):
        return iter(self.params)

    def __getitem__(self, name: str) -> Param:
        return self.params[self.index(name)]

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in order."""
        return tuple(p.name for p in self.params)

    def check_names(self, values: Mapping[str, Any], model: str) -> Mapping[str, Any]:
        """``values`` if every key is a parameter name; ValueError naming the closest known one
        and all of ``model``'s otherwise (for a config validator)."""
        import difflib

        for name in values:
            if name not in self.names:
                close = difflib.get_close_matches(name, self.names, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                raise ValueError(
                    f"parameters: unknown parameter {name!r}; {hint}known ({model}): {', '.join(self.names)}"
                )
        return values

    def index(self, name: str) -> int:
        """Position of parameter ``name``; raises :class:`ModelError` naming the known ones."""
        for i, p in enumerate(self.params):
            if p.name == name:
                return i
        raise ModelError(
            f"unknown parameter {name!r}",
            hint=f"known parameters: {', '.join(self.names)}",
        )

    @property
    def defaults(self) -> np.ndarray:
        """Default values, user units, shape ``(d,)``."""
        return np.array([p.default for p in self.params], dtype=float)

    @property
    def lower(self) -> np.ndarray:
        """Default lower bounds, user units, shape ``(d,)``."""
        return np.array([p.lower for p in self.params], dtype=float)

    @property
    def upper(self) -> np.ndarray:
        """Default upper bounds, user units, shape ``(d,)``."""
        return np.array([p.upper for p in self.params], dtype=float)

    @property
    def scales(self) -> np.ndarray:
        """User-unit to SI factors, shape ``(d,)``."""
        return np.array([p.scale for p in self.params], dtype=float)

    def to_si(self, values: np.ndarray) -> np.ndarray:
        """Convert values in user units (last axis = parameters) to SI."""
        values = np.asarray(values, dtype=float)
        if values.shape[-1] != len(self):
            raise ModelError(f"expected {len(self)} parameters on the last axis, got shape {values.shape}")
        return values * self.scales

    def from_si(self, values: np.ndarray) -> np.ndarray:
        """Convert SI values (last axis = parameters) to user units."""
        values = np.asarray(values, dtype=float)
        if values.shape[-1] != len(self):
            raise ModelError(f"expected {len(self)} parameters on the last axis, got shape {values.shape}")
        return values / self.scales

    def as_dict(self, values: np.ndarray) -> dict[str, float]:
        """One parameter set ``(d,)`` as ``{name: float}``."""
        values = np.asarray(values, dtype=float).reshape(-1)
        return {n: float(v) for n, v in zip(self.names, values, strict=True)}

    def from_dict(self, values: Mapping[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """Array ``(d,)`` from ``{name: value}``; missing names come from ``base`` (default: defaults)."""
        out = (self.defaults if base is None else np.asarray(base, dtype=float)).copy()
        for name, v in values.items():
            out[self.index(name)] = float(v)
        return out


def kernel(fn: Callable) -> Callable:
    """Mark a lane-form model function for the compiled simulator: numba inlines it into the
    compiled kernels before typing them (:class:`~pamid.models.ops.Inlined`); the function
    stays callable from Python, where the numpy backend runs it on population rows."""
    return Inlined(fn)


@kernel
def no_prepare(u, c, w):
    """The default :attr:`Model.prepare`: the held inputs enter the derivative as they are."""
    return None


class Layout(tuple):
    """Named rows of a packed-constant array, generated from one tuple of names.

    ``K = Layout.of("ArmRows", ("J_S", "J_L", ...))`` gives ``K.J_S == 0``,
    ``K.J_L == 1``, ... and ``len(K)``; a namedtuple, so compiled kernels read ``K.J_S`` as
    a constant. :meth:`extend` appends rows after an existing layout's (a composed plant).
    """

    @staticmethod
    def of(name: str, names: Sequence[str]):
        names = tuple(names)
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ModelError(f"duplicate constant names in layout {name}: {', '.join(dup)}")
        cls = namedtuple(name, names)  # type: ignore[misc]  # the layout's name and rows are data
        return cls(*range(len(names)))


def extend_layout(base, name: str, names: Sequence[str]):
    """A layout with ``base``'s rows first, then ``names``."""
    return Layout.of(name, tuple(base._fields) + tuple(names))


class Model:
    """Base class of simulated plants; see the module docstring for the kernel contract.

    Subclasses set the class attributes below (kernels as ``staticmethod`` of
    :func:`kernel` functions) and implement :attr:`params`, :meth:`pack` and
    :meth:`initial_state`. Subclasses are frozen dataclasses: constants (``p_atm``,
    geometry...) are their fields, never module globals.
    """

    # class constants, not fields of the dataclass subclasses
    name: ClassVar[str] = "model"
    states: ClassVar[tuple[str, ...]] = ()
    inputs: ClassVar[tuple[str, ...]] = ()
    outputs: ClassVar[tuple[str, ...]] = ()
    #: quantity (of :mod:`pamid.io.units`) of each input and output, checked against the log's units
    quantities: ClassVar[Mapping[str, str]] = {}
    #: largest RK4 error (SI) each output may carry by default (the step check of
    #: :mod:`pamid.identification.steps`); an output not named here gets 1 % of the standard
    #: deviation of its measured signal
    step_tolerance: ClassVar[Mapping[str, float]] = {}
    #: parameters in which the model's right-hand side is not smooth (a switch whose place the
    #: parameter sets), with the reason: the fitness is then not quadratic in them near an
    #: optimum, and the assessment reports their intervals as approximate, not as determined
    #: (:mod:`pamid.identification.uncertainty`)
    irregular: ClassVar[Mapping[str, str]] = {}
    #: the state at any sample follows from the measured outputs there and their time
    #: derivatives (:meth:`initial_state`), so that a log cut into windows can start each
    #: window from its own first sample (``ga.windows``, multiple shooting); False where a
    #: state is neither measured nor the derivative of an output (a regulator's pressure, a
    #: tank's unmeasured level), which would start each window wrong
    window_starts: ClassVar[bool] = False
    #: the output kernel reads the inputs of the same sample: ``output(x, u, c, y, w)``
    #: (a measured command, a voltage) instead of ``output(x, c, y, w)``
    output_inputs: ClassVar[bool] = False
    derivative: Callable
    output: Callable
    check: Callable
    prepare: Callable = staticmethod(no_prepare)

    @property
    def params(self) -> ParamSpec:  # pragma: no cover - abstract
        """The identifiable parameters."""
        raise NotImplementedError

    @property
    def n_states(self) -> int:
        return len(self.states)

    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    @property
    def n_outputs(self) -> int:
        return len(self.outputs)

    def pack(self, theta_si: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
        """Per-candidate constants for the kernels.

        Parameters
        ----------
        theta_si : ndarray, shape (N, d)
            Parameter sets in SI units.

        Returns
        -------
        c : ndarray, shape (K, N)
            Packed constants (SI), C-contiguous.
        valid : ndarray of bool, shape (N,)
            False for physically invalid candidates (they are not simulated and score worst).
        """
        raise NotImplementedError

    def initial_state(
        self, y0: Mapping[str, float], dy0: Mapping[str, float], c: np.ndarray
    ) -> np.ndarray:  # pragma: no cover
        """State ``(S, N)`` at the first sample from measured outputs ``y0`` (SI; it also holds
        the first inputs under their names) and their time derivatives ``dy0`` (SI per
        second; missing entries mean 0)."""
        raise NotImplementedError

    def kernel_key(self) -> str:
        """A hash of the source of the kernels (the model's modules and the kernel helpers of
        :mod:`pamid.models.ops` and :mod:`pamid.models.vmath`), so compiled caches follow code
        edits; the simulator adds its own integrator's source."""
        from pamid.models import ops, vmath

        h = hashlib.sha256()
        fns = (type(self).derivative, type(self).output, type(self).check, type(self).prepare)
        modules = {inspect.getmodule(fn) for fn in fns} | {ops, vmath}
        for mod in sorted((m for m in modules if m is not None), key=lambda m: m.__name__):
            try:
                h.update(inspect.getsource(mod).encode())
            except (OSError, TypeError):  # no source (a model built in a notebook cell)
                h.update(mod.__name__.encode())
        return h.hexdigest()[:16]

    def default_inputs(self) -> dict[str, float]:
        """Values used for inputs a log does not provide (override per model)."""
        return {name: 0.0 for name in self.inputs}


def _rows(a, n_rows: int, n: int | None = None) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    a = a.reshape(n_rows, -1) if a.ndim <= 1 or a.shape[0] != n_rows else a
    return a if n is None else np.array(np.broadcast_to(a, (n_rows, n)))


def column_forms(model_cls):
    """Plain-Python (numpy) column forms of a model's lane kernels, for tests, references
    and interactive use: ``rhs(x, u, c, dx)``, ``output(x, c, y)`` and ``check(x, c)``, where
    ``x`` is ``(S,)`` or ``(S, N)``, ``u`` ``(U,)`` or ``(U, N)``, ``c`` ``(K,)`` or ``(K, N)``
    (SI), ``dx`` and ``y`` are written in place in ``x``'s shape; ``prepare`` is applied to
    the inputs first. Not for hot paths: the simulator calls the lane kernels directly."""
    every = slice(None)

    def rhs(x, u, c, dx):
        xx = _rows(x, len(model_cls.states))
        n = xx.shape[1]
        cc = _rows(c, np.asarray(c).shape[0], n)
        uu = _rows(u, len(model_cls.inputs), n)
        model_cls.prepare(uu, cc, every)
        out = np.empty_like(xx)
        model_cls.derivative(xx, uu, cc, out, every)
        dx[...] = out.reshape(np.shape(dx))

    def output(x, c, y, u=None):
        xx = _rows(x, len(model_cls.states))
        cc = _rows(c, np.asarray(c).shape[0], xx.shape[1])
        out = np.empty((len(model_cls.outputs), xx.shape[1]))
        if model_cls.output_inputs:
            model_cls.output(xx, _rows(u, len(model_cls.inputs), xx.shape[1]), cc, out, every)
        else:
            model_cls.output(xx, cc, out, every)
        y[...] = out.reshape(np.shape(y))

    def check(x, c):
        xx = _rows(x, len(model_cls.states))
        cc = _rows(c, np.asarray(c).shape[0], xx.shape[1])
        return np.asarray(model_cls.check(xx, cc, every), dtype=bool)

    return rhs, output, check


def as_population(values: np.ndarray | Sequence[float], d: int) -> np.ndarray:
    """Return ``values`` as a C-contiguous ``(N, d)`` float array (a single set becomes N=1)."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != d:
        raise ModelError(f"expected parameter array of shape (N, {d}), got {arr.shape}")
    return np.ascontiguousarray(arr)
