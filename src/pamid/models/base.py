"""The model interface shared by every simulated plant.

A model is *data plus pure functions*: it declares its states, inputs, outputs and
parameters (with units and bounds), and provides three kernels written once for both
backends of the simulator:

``rhs(x, u, c, dx)``
    the right-hand side of ``dx/dt = f(x, u; c)``; writes ``dx``.
``output(x, c, y)``
    the output map ``y = g(x; c)``; writes ``y``.
``check(x, c) -> bool``
    whether a state is physically meaningful (finite, positive volumes, ...); a candidate
    whose state fails the check is flagged unstable and scored worst.

The kernels index only the *first* axis of ``x``, ``u``, ``c``, ``dx`` and ``y`` and use
numpy ufuncs (``np.where``, ``np.maximum``...) instead of ``if``. Called from the numba
kernel, each argument is one candidate's 1-D array and every ``x[i]`` is a scalar; called
from the numpy backend, each is a 2-D array (quantity x candidates) and every ``x[i]`` is a
row over the whole population. So one source gives both backends the same arithmetic.
They must be decorated with :func:`numba.extending.register_jitable` so that the numba
simulator can inline them and cache its compiled kernel.

``c`` is the model's *packed constants*: a ``(K, N)`` array of per-candidate numbers (SI)
made once per run by :meth:`Model.pack` from the physical parameters and the
experiment's context, so the hot loop does no unit conversion or derived-quantity work.
"""

from __future__ import annotations

import hashlib
import inspect
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from pamid.errors import ModelError

__all__ = ["Param", "ParamSpec", "Model"]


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
    """

    name: str
    unit: str
    scale: float
    si_unit: str
    default: float
    lower: float
    upper: float
    description: str = ""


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
                raise ModelError(
                    f"default {p.default} of {p.name} lies outside its range [{p.lower}, {p.upper}]"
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
        return {n: float(v) for n, v in zip(self.names, values)}

    def from_dict(self, values: Mapping[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """Array ``(d,)`` from ``{name: value}``; missing names come from ``base`` (default: defaults)."""
        out = (self.defaults if base is None else np.asarray(base, dtype=float)).copy()
        for name, v in values.items():
            out[self.index(name)] = float(v)
        return out


class Model:
    """Base class of simulated plants; see the module docstring for the kernel contract.

    Subclasses set the class attributes below (kernels as ``staticmethod`` of
    ``register_jitable`` functions) and implement :attr:`params`, :meth:`pack` and
    :meth:`initial_state`. Subclasses are frozen dataclasses: constants (``p_atm``,
    geometry...) are their fields, never module globals.
    """

    name: str = "model"
    states: tuple[str, ...] = ()
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    #: quantity (of :mod:`pamid.io.units`) of each input and output, checked against the log's units
    quantities: Mapping[str, str] = {}
    rhs: Callable
    output: Callable
    check: Callable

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

    def initial_state(self, y0: Mapping[str, float], dy0: Mapping[str, float], c: np.ndarray) -> np.ndarray:  # pragma: no cover
        """State ``(S, N)`` at the first sample from measured outputs ``y0`` (SI; it also holds
        the first inputs under their names) and their time derivatives ``dy0`` (SI per
        second; missing entries mean 0)."""
        raise NotImplementedError

    def kernel_key(self) -> str:
        """A hash of the source of the kernels, so compiled caches follow code edits."""
        from pamid.models import ops, vmath

        h = hashlib.sha256()
        modules = {inspect.getmodule(fn) for fn in (self.rhs, self.output, self.check)} | {ops, vmath}
        for mod in sorted(modules, key=lambda m: m.__name__):
            h.update(inspect.getsource(mod).encode())
        return h.hexdigest()[:16]

    def default_inputs(self) -> dict[str, float]:
        """Values used for inputs a log does not provide (override per model)."""
        return {name: 0.0 for name in self.inputs}


def as_population(values: np.ndarray | Sequence[float], d: int) -> np.ndarray:
    """Return ``values`` as a C-contiguous ``(N, d)`` float array (a single set becomes N=1)."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != d:
        raise ModelError(f"expected parameter array of shape (N, {d}), got {arr.shape}")
    return np.ascontiguousarray(arr)

