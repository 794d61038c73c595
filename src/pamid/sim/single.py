"""Single-precision (float32) copies of a model's lane kernels, for a cheaper screening pass.

A float32 SIMD register holds twice the lanes of a float64 one, so a replay in float32 runs
about twice the candidates per instruction. The GA can rank its early generations with it
(``ga.screening``, docs/ga.md) and rank the rest, and report everything, in float64.

:func:`single_precision` makes the float32 copy of a lane-form kernel (and, recursively, of
every :class:`~pamid.models.ops.Inlined` function it calls) from its source: every float
literal becomes ``float32(literal)``, an integer literal that is an operand of arithmetic
too, and every module-level float the function reads becomes a float32. numba types a
Python float as float64 and promotes ``float32 * float64`` to float64, so without this one
literal would turn the whole expression back to float64. :mod:`pamid.models.vmath`'s
logarithm, exponential and cosine are replaced by their float32 forms below (the same
branch-free reductions on float32 bits, shorter series). A model whose kernels do not
compile in float32 (or that has no source) keeps its float64 kernels.

Accuracy: the float32 forms of ``log``, ``exp`` and ``cos`` agree with numpy's to a few
float32 ulps (``tests/sim/test_single.py``); a float32 replay of the shipped sample's arm
near the optimum gives RMSEs within about 4e-4 relative of float64 (docs/performance.md).
"""

from __future__ import annotations

import ast
import inspect
import math
import textwrap
from collections.abc import Callable

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

from pamid.errors import ModelError
from pamid.models import vmath
from pamid.models.ops import Inlined, inlined, where

__all__ = ["single_precision", "vlog32", "vlog2_32", "vexp32", "vcos32", "float32_bits", "bits_float32"]

F = np.float32


def float32_bits(x):
    """The IEEE-754 bits of float32 ``x`` as int32 (scalar or array)."""
    return np.asarray(x, dtype=np.float32).view(np.int32)


def bits_float32(i):
    """The float32 whose IEEE-754 bits are int32 ``i`` (scalar or array)."""
    return np.asarray(i, dtype=np.int32).view(np.float32)


@intrinsic
def _f32_to_i32(typingctx, x):
    if isinstance(x, types.Float) and x.bitwidth == 32:

        def codegen(context, builder, signature, args):  # pragma: no cover - compiled
            return builder.bitcast(args[0], ir.IntType(32))

        return types.int32(x), codegen
    return None


@intrinsic
def _i32_to_f32(typingctx, i):
    if isinstance(i, types.Integer):

        def codegen(context, builder, signature, args):  # pragma: no cover - compiled
            v = args[0]
            if i.bitwidth > 32:  # type: ignore[attr-defined]  # set in __init__
                v = builder.trunc(v, ir.IntType(32))
            return builder.bitcast(v, ir.FloatType())

        return types.float32(i), codegen
    return None


@overload(float32_bits, inline="always")
def _float32_bits_numba(x):
    if isinstance(x, types.Float):
        return lambda x: _f32_to_i32(x)  # type: ignore[call-arg]  # pragma: no cover - compiled
    return None


@overload(bits_float32, inline="always")
def _bits_float32_numba(i):
    if isinstance(i, types.Integer):
        return lambda i: _i32_to_f32(i)  # type: ignore[call-arg]  # pragma: no cover - compiled
    return None


_LN2_HI = F(0.693145751953125)  # ln 2 split in two: hi has 12 trailing zero bits
_LN2_LO = F(1.428606765330187e-06)
_INV_LN2 = F(1.0 / math.log(2.0))
_SQRT2 = F(math.sqrt(2.0))
_TWO23 = F(8388608.0)  # 2^23
_TWO23_BITS = np.int32(0x4B000000)
_MANTISSA = np.int32(0x007FFFFF)
_ONE_BITS = np.int32(0x3F800000)
_EXPONENT = np.int32(0xFF)
_SHIFT = np.int32(23)
_BIAS = F(127.0)
_TWO_PI_HI = F(6.28125)  # 2 pi split in two: hi has 7 bits (n * hi exact for |n| < 2^16)
_TWO_PI_LO = F(2.0 * math.pi - 6.28125)
_INV_TWO_PI = F(1.0 / (2.0 * math.pi))
_ONE = F(1.0)
_HALF = F(0.5)
_ZERO = F(0.0)
_TWO = F(2.0)


@inlined
def _log_reduce32(x):
    """``(e, m)`` with ``x = m 2^e``, ``m`` in ``[sqrt(1/2), sqrt(2))`` (float32)."""
    i = float32_bits(x)
    e = bits_float32(((i >> _SHIFT) & _EXPONENT) | _TWO23_BITS) - (_TWO23 + _BIAS)
    m = bits_float32((i & _MANTISSA) | _ONE_BITS)
    big = m > _SQRT2
    return e + where(big, _ONE, _ZERO), where(big, _HALF * m, m)


@inlined
def _log_series32(e, t):
    """``e ln 2 + 2 atanh(t)`` for ``|t| <= 0.1716`` (the series to ``t^11``)."""
    t2 = t * t
    s = F(1.0 / 11.0)
    s = s * t2 + F(1.0 / 9.0)
    s = s * t2 + F(1.0 / 7.0)
    s = s * t2 + F(1.0 / 5.0)
    s = s * t2 + F(1.0 / 3.0)
    return e * _LN2_HI + (e * _LN2_LO + _TWO * t * (_ONE + t2 * s))


@inlined
def vlog32(x):
    """:func:`~pamid.models.vmath.vlog` in float32: ``ln x`` for finite normal ``x > 0``."""
    e, m = _log_reduce32(x)
    return _log_series32(e, (m - _ONE) / (m + _ONE))


@inlined
def vlog2_32(x, y):
    """:func:`~pamid.models.vmath.vlog2` in float32: ``(ln x, ln y)`` with one division."""
    ex, mx = _log_reduce32(x)
    ey, my = _log_reduce32(y)
    px = mx + _ONE
    py = my + _ONE
    inv = _ONE / (px * py)
    return _log_series32(ex, (mx - _ONE) * (py * inv)), _log_series32(ey, (my - _ONE) * (px * inv))


@inlined
def vexp32(z):
    """:func:`~pamid.models.vmath.vexp` in float32: ``e**z`` for ``-87 <= z <= 88``."""
    k = np.floor(z * _INV_LN2 + _HALF)
    f = (z - k * _LN2_HI) - k * _LN2_LO
    p = F(1.0 / 40320.0)
    p = p * f + F(1.0 / 5040.0)
    p = p * f + F(1.0 / 720.0)
    p = p * f + F(1.0 / 120.0)
    p = p * f + F(1.0 / 24.0)
    p = p * f + F(1.0 / 6.0)
    p = p * f + _HALF
    p = p * f + _ONE
    p = p * f + _ONE
    return p * bits_float32(float32_bits(k + (_TWO23 + _BIAS)) << _SHIFT)


@inlined
def vcos32(x):
    """:func:`~pamid.models.vmath.vcos` in float32: ``cos x`` (rad) for ``|x| <= 1e3``."""
    n = np.floor(x * _INV_TWO_PI + _HALF)
    y = (x - n * _TWO_PI_HI) - n * _TWO_PI_LO
    z = F(0.25) * y
    z2 = z * z
    p = F(1.0 / 3628800.0)
    p = -p * z2 + F(1.0 / 40320.0)
    p = -p * z2 + F(1.0 / 720.0)
    p = -p * z2 + F(1.0 / 24.0)
    p = -p * z2 + _HALF
    c = _ONE - p * z2
    c = _TWO * c * c - _ONE
    return _TWO * c * c - _ONE


#: the float64 vector math and its float32 forms
_VMATH = {
    vmath.vlog.py_func: vlog32,
    vmath.vlog2.py_func: vlog2_32,
    vmath.vexp.py_func: vexp32,
    vmath.vcos.py_func: vcos32,
}


def _f32(node: ast.expr) -> ast.expr:
    return ast.copy_location(ast.Call(ast.Name("_pamid_float32", ast.Load()), [node], []), node)


class _Literals(ast.NodeTransformer):
    """Float literals, and integer literals that are operands of arithmetic, as float32."""

    def visit_Constant(self, node: ast.Constant) -> ast.expr:
        return _f32(node) if type(node.value) is float else node

    def visit_BinOp(self, node: ast.BinOp) -> ast.expr:
        self.generic_visit(node)
        if not isinstance(node.op, (ast.LShift, ast.RShift, ast.BitAnd, ast.BitOr, ast.BitXor)):
            for side in ("left", "right"):
                v = getattr(node, side)
                if isinstance(v, ast.Constant) and type(v.value) is int:
                    setattr(node, side, _f32(v))
        return node


def _names(code) -> set[str]:
    out = set(code.co_names)
    for const in code.co_consts:
        if hasattr(const, "co_names"):
            out |= _names(const)
    return out


def single_precision(fn: Callable, _memo: dict | None = None) -> Inlined:
    """The float32 copy of a lane-form kernel ``fn`` (an :class:`~pamid.models.ops.Inlined`
    function or a plain one), with every Inlined function it calls copied too.

    Raises
    ------
    ModelError
        If ``fn``'s source cannot be read (a function typed at a prompt), or it is a closure.
    """
    memo: dict = {} if _memo is None else _memo
    py = fn.py_func if isinstance(fn, Inlined) else fn
    if py in _VMATH:
        return _VMATH[py]
    if py in memo:
        return memo[py]
    if py.__closure__:
        raise ModelError(f"{py.__qualname__} is a closure: no float32 copy is made of it")
    try:
        # a kernel generated from a model's equations (pamid.models.equations) carries its source
        src = getattr(py, "__pamid_source__", None) or textwrap.dedent(inspect.getsource(py))
    except (OSError, TypeError) as exc:
        raise ModelError(f"the source of {py.__qualname__} cannot be read ({exc})") from None
    tree = ast.parse(src)
    fdef = tree.body[0]
    if not isinstance(fdef, ast.FunctionDef):
        raise ModelError(f"{py.__qualname__} is not a plain function")
    fdef.decorator_list = []
    tree = ast.fix_missing_locations(_Literals().visit(tree))
    scope = dict(py.__globals__)
    scope["_pamid_float32"] = np.float32
    for name in _names(py.__code__):
        value = scope.get(name)
        if isinstance(value, Inlined):
            scope[name] = single_precision(value, memo)
        elif type(value) is float:
            scope[name] = np.float32(value)
    exec(compile(tree, f"<float32 {py.__module__}.{py.__qualname__}>", "exec"), scope)
    out = Inlined(scope[fdef.name])
    memo[py] = out
    return out
