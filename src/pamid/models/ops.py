"""Elementwise helpers that mean the same thing on scalars (numba) and arrays (numpy).

Model kernels (see :mod:`pamid.models.base`) run on one candidate's scalars inside the
numba kernel and on whole population rows in the numpy backend. ``np.where`` works in
both but allocates a 0-d array per call on numba scalars, which is slow in the hot loop;
these helpers compile to a plain branch-free select on scalars and stay ``np.where`` /
``np.clip`` on arrays. On scalars they are one LLVM ``select`` each, inlined
(``inline="always"``): a call left in a loop body, even to a one-line function, stops LLVM
from vectorising the loop (the builtins ``min`` / ``max`` are such calls too), and an
inlined ``a if c else b`` makes numba warn about its branch variables.
"""

from __future__ import annotations

import functools
import importlib

import numpy as np
from numba import njit, types
from numba.extending import intrinsic, overload, typeof_impl

__all__ = ["inlined", "Inlined", "where", "clip", "maximum", "minimum", "col", "put"]


class Inlined:
    """A function that numba inlines into its compiled caller *before* typing it, and that
    stays an ordinary function when called from Python (the numpy backend, references).

    numba's ``InlineInlinables`` pass inlines a call whose callee carries
    ``targetoptions["inline"] == "always"`` and a ``py_func``: the callee's untyped IR replaces
    the call, and the caller is typed once, as one function. ``register_jitable(inline=
    "always")`` gives the same machine code but inlines *after* typing: every call site, and
    every round of the caller's type inference, types the callee again, nested functions
    once per enclosing inlining, which made compiling a model's lane kernel take minutes.

    Parameters
    ----------
    fn : function
        The implementation; numba compiles its body (with numpy semantics on scalars).
    """

    targetoptions = {"inline": "always"}  # what numba's InlineInlinables pass looks for

    def __init__(self, fn):
        functools.update_wrapper(self, fn)
        self.py_func = fn

    def __call__(self, *args, **kwargs):
        return self.py_func(*args, **kwargs)

    def dispatcher(self):
        """The numba dispatcher numba types a leftover reference to this function with (the
        inliner leaves the global's load in the caller's IR; it is never called)."""
        d = self.__dict__.get("_dispatcher")
        if d is None:
            d = self.__dict__["_dispatcher"] = njit(inline="always")(self.py_func)
        return d

    @property
    def __code__(self):
        return self.py_func.__code__

    def __reduce__(self):
        # by reference where the object is a module's attribute (numba keys its on-disk cache
        # with the pickled closure of a kernel); by value (its function) otherwise
        name = self.py_func.__qualname__
        try:
            if getattr(importlib.import_module(self.__module__), name, None) is self:
                return (_import_inlined, (self.__module__, name))
        except ImportError:
            pass
        return (Inlined, (self.py_func,))


@typeof_impl.register(Inlined)
def _typeof_inlined(val, c):
    return types.Dispatcher(val.dispatcher())


def _import_inlined(module: str, name: str) -> Inlined:
    return getattr(importlib.import_module(module), name)


def inlined(fn) -> Inlined:
    """Decorator: ``fn`` as an :class:`Inlined` function."""
    return Inlined(fn)


def where(cond, a, b):
    """``a`` where ``cond`` else ``b`` (numpy semantics)."""
    return np.where(cond, a, b)


def clip(x, lo, hi):
    """``x`` limited to ``[lo, hi]``."""
    return np.minimum(np.maximum(x, lo), hi)


def maximum(a, b):
    """Elementwise maximum."""
    return np.maximum(a, b)


def minimum(a, b):
    """Elementwise minimum."""
    return np.minimum(a, b)


# an intrinsic is called without the typing context numba passes it: its calls carry
# `type: ignore[call-arg]`
@intrinsic
def _select(typingctx, cond, a, b):
    """LLVM ``select``: ``a`` if ``cond`` else ``b``, in the numbers' common type."""
    if not (isinstance(cond, types.Boolean) and isinstance(a, types.Number) and isinstance(b, types.Number)):
        return None
    out = typingctx.unify_types(a, b)

    def codegen(context, builder, signature, args):  # pragma: no cover - compiled
        c, x, y = args
        x = context.cast(builder, x, a, out)
        y = context.cast(builder, y, b, out)
        return builder.select(c, x, y)

    return out(cond, a, b), codegen


def _scalars(*args):
    return all(isinstance(t, types.Number) for t in args)


@overload(maximum, inline="always")
def _maximum_numba(a, b):
    if _scalars(a, b):
        return lambda a, b: _select(a >= b, a, b)  # type: ignore[call-arg]  # pragma: no cover - compiled
    return lambda a, b: np.maximum(a, b)  # pragma: no cover - compiled


@overload(minimum, inline="always")
def _minimum_numba(a, b):
    if _scalars(a, b):
        return lambda a, b: _select(a <= b, a, b)  # type: ignore[call-arg]  # pragma: no cover - compiled
    return lambda a, b: np.minimum(a, b)  # pragma: no cover - compiled


@overload(where, inline="always")
def _where_numba(cond, a, b):
    if isinstance(cond, types.Boolean) and _scalars(a, b):
        return lambda cond, a, b: _select(cond, a, b)  # type: ignore[call-arg]  # pragma: no cover - compiled
    return lambda cond, a, b: np.where(cond, a, b)  # pragma: no cover - compiled


@overload(clip, inline="always")
def _clip_numba(x, lo, hi):
    if _scalars(x, lo, hi):
        return lambda x, lo, hi: _select(x < lo, lo, _select(x > hi, hi, x))  # type: ignore[call-arg]  # pragma: no cover - compiled
    return lambda x, lo, hi: np.minimum(np.maximum(x, lo), hi)  # pragma: no cover - compiled


def col(c, k, w):
    """Constant ``k`` of a packed constant array: ``c[k]`` when ``w`` is None (a column
    ``(K,)``, or population rows ``(K, N)`` in the numpy backend), else ``c[k, w]`` (lane
    ``w`` of a block ``(K, W)`` in a lane kernel, read without making a view)."""
    return c[k] if w is None else c[k, w]


@overload(col, inline="always")
def _col_numba(c, k, w):
    if w is None or isinstance(w, (types.NoneType, types.Omitted)):

        def impl(c, k, w):  # pragma: no cover - compiled
            return c[k]
    else:

        def impl(c, k, w):  # pragma: no cover - compiled
            return c[k, w]

    return impl


def put(a, k, w, value):
    """Write ``value`` to row ``k`` of ``a``: ``a[k]`` when ``w`` is None, else ``a[k, w]``
    (lane ``w`` of a block), the counterpart of :func:`col` for a function's state."""
    if w is None:
        a[k] = value
    else:
        a[k, w] = value


@overload(put, inline="always")
def _put_numba(a, k, w, value):
    if w is None or isinstance(w, (types.NoneType, types.Omitted)):

        def impl(a, k, w, value):  # pragma: no cover - compiled
            a[k] = value
    else:

        def impl(a, k, w, value):  # pragma: no cover - compiled
            a[k, w] = value

    return impl
