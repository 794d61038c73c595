"""Logarithm and exponential in plain arithmetic, so that compiled loops vectorise.

numba compiles ``x ** y``, ``math.log`` and ``math.exp`` to calls of the C library, which
LLVM cannot turn into SIMD code (numba's vector math library, SVML, needs an SVML-patched
LLVM that the PyPI wheels do not have). The valve's flow function needs
``r ** ((gamma - 1) / gamma)`` at every RK4 stage, and that one call kept the whole
replay kernel scalar. These functions use only bit operations, multiplies, adds and one
division, which the loop vectoriser handles; they mean the same thing on numba scalars
and on numpy arrays (the numpy backend), and agree with ``numpy.log`` / ``numpy.exp`` to
about 2e-16 relative (``tests/models/test_vmath.py`` checks 4e-16 over their ranges).

Domains: :func:`vlog` for finite ``x > 0`` with a normal exponent (``x >= 2.3e-308``);
:func:`vexp` for ``-708 <= z <= 709`` (results are normal numbers); :func:`vcos` for
``|x| <= 1e4`` rad (absolute error below 4e-15 there). Outside, the results are finite
garbage, not errors: callers clamp their arguments first. Compiled with
reassociating fast-math flags, the two-part constants of the range reductions no longer
cancel exactly: the error grows to about ``3e-14`` relative for ``exp`` at ``|z| = 700``
and ``1e-12`` absolute for ``cos`` at ``|x| = 1e4`` (the tests allow that); where pamid
uses them (``|z| < 6``, ``|x| <= 10``) they stay within ``6e-16`` and ``4e-15``.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic, overload

from pamid.models.ops import inlined, where

__all__ = ["vlog", "vlog2", "vexp", "vcos", "float_bits", "bits_float"]

_LN2_HI = 6.93147180369123816490e-01  # ln 2 split in two (fdlibm): hi has 32 trailing zero bits
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.0 / math.log(2.0)
_TWO_PI_HI = 6.283185243606567  # 2 pi split in two: hi has 25 bits (n * hi exact), lo the rest
_TWO_PI_LO = 6.357301909411278e-08
_INV_TWO_PI = 1.0 / (2.0 * math.pi)
_SQRT2 = math.sqrt(2.0)
_MANTISSA = 0x000FFFFFFFFFFFFF
_ONE_BITS = 0x3FF0000000000000
_TWO52 = 4503599627370496.0  # 2^52
_TWO52_BITS = 0x4330000000000000


def float_bits(x):
    """The IEEE-754 bits of float64 ``x`` as int64 (scalar or array)."""
    return np.asarray(x, dtype=np.float64).view(np.int64)


def bits_float(i):
    """The float64 whose IEEE-754 bits are int64 ``i`` (scalar or array)."""
    return np.asarray(i, dtype=np.int64).view(np.float64)


# an intrinsic is called without the typing context numba passes it: its calls carry
# `type: ignore[call-arg]`
@intrinsic
def _f64_to_i64(typingctx, x):
    if isinstance(x, types.Float) and x.bitwidth == 64:

        def codegen(context, builder, signature, args):  # pragma: no cover - compiled
            return builder.bitcast(args[0], ir.IntType(64))

        return types.int64(x), codegen
    return None


@intrinsic
def _i64_to_f64(typingctx, i):
    if isinstance(i, types.Integer) and i.bitwidth == 64:  # type: ignore[attr-defined]  # set in __init__

        def codegen(context, builder, signature, args):  # pragma: no cover - compiled
            return builder.bitcast(args[0], ir.DoubleType())

        return types.float64(i), codegen
    return None


@overload(float_bits, inline="always")
def _float_bits_numba(x):
    if isinstance(x, types.Float):
        return lambda x: _f64_to_i64(x)  # type: ignore[call-arg]  # pragma: no cover - compiled
    return None


@overload(bits_float, inline="always")
def _bits_float_numba(i):
    if isinstance(i, types.Integer):
        return lambda i: _i64_to_f64(i)  # type: ignore[call-arg]  # pragma: no cover - compiled
    return None


@inlined
def _log_reduce(x):
    """``(e, m)`` with ``x = m 2^e``, ``m`` in ``[sqrt(1/2), sqrt(2))``, ``e`` a float."""
    i = float_bits(x)
    # the biased exponent as a float without an int -> float conversion: 2^52 + n has n in
    # its low mantissa bits
    e = bits_float(((i >> 52) & 0x7FF) | _TWO52_BITS) - (_TWO52 + 1023.0)
    m = bits_float((i & _MANTISSA) | _ONE_BITS)
    big = m > _SQRT2
    return e + where(big, 1.0, 0.0), where(big, 0.5 * m, m)


@inlined
def _log_series(e, t):
    """``e ln 2 + 2 atanh(t)`` for ``|t| <= 0.1716`` (the series to ``t^19``)."""
    t2 = t * t
    s = 1.0 / 19.0
    s = s * t2 + 1.0 / 17.0
    s = s * t2 + 1.0 / 15.0
    s = s * t2 + 1.0 / 13.0
    s = s * t2 + 1.0 / 11.0
    s = s * t2 + 1.0 / 9.0
    s = s * t2 + 1.0 / 7.0
    s = s * t2 + 1.0 / 5.0
    s = s * t2 + 1.0 / 3.0
    return e * _LN2_HI + (e * _LN2_LO + 2.0 * t * (1.0 + t2 * s))


@inlined
def vlog(x):
    """Natural logarithm of ``x > 0`` (scalar or array), branch-free.

    ``x = m 2^e`` with ``m`` in ``[sqrt(1/2), sqrt(2))``; ``ln m = 2 atanh(t)``,
    ``t = (m - 1) / (m + 1)``, ``|t| <= 0.1716``, by its series to ``t^19`` (truncation
    below 1e-17 relative).
    """
    e, m = _log_reduce(x)
    return _log_series(e, (m - 1.0) / (m + 1.0))


@inlined
def vlog2(x, y):
    """``(ln x, ln y)`` for ``x, y > 0`` with one division for both (:func:`vlog`'s two
    ``t = (m - 1) / (m + 1)`` from ``1 / ((m_x + 1)(m_y + 1))``); within about 1e-15
    relative of :func:`vlog` (a division costs as much as a dozen multiplies in SIMD code).
    """
    ex, mx = _log_reduce(x)
    ey, my = _log_reduce(y)
    px = mx + 1.0
    py = my + 1.0
    inv = 1.0 / (px * py)
    return _log_series(ex, (mx - 1.0) * (py * inv)), _log_series(ey, (my - 1.0) * (px * inv))


@inlined
def vexp(z):
    """``e**z`` for ``-708 <= z <= 709`` (scalar or array), branch-free.

    ``z = k ln 2 + f`` with integer ``k`` and ``|f| <= ln(2) / 2``; ``e^f`` by its Taylor
    series to ``f^13`` (truncation below 4e-18); ``2^k`` built from its exponent bits.
    """
    k = np.floor(z * _INV_LN2 + 0.5)
    f = (z - k * _LN2_HI) - k * _LN2_LO
    p = 1.0 / 6227020800.0
    p = p * f + 1.0 / 479001600.0
    p = p * f + 1.0 / 39916800.0
    p = p * f + 1.0 / 3628800.0
    p = p * f + 1.0 / 362880.0
    p = p * f + 1.0 / 40320.0
    p = p * f + 1.0 / 5040.0
    p = p * f + 1.0 / 720.0
    p = p * f + 1.0 / 120.0
    p = p * f + 1.0 / 24.0
    p = p * f + 1.0 / 6.0
    p = p * f + 0.5
    p = p * f + 1.0
    p = p * f + 1.0
    # 2^k from its exponent bits k + 1023, read off the low bits of 2^52 + k + 1023 (no
    # float -> int conversion, whose overflow would be undefined in vector code)
    return p * bits_float(float_bits(k + (_TWO52 + 1023.0)) << 52)


@inlined
def vcos(x):
    """``cos(x)`` (scalar or array, rad), branch-free, absolute error below 4e-15 for
    ``|x| <= 1e4``.

    ``x`` is reduced by whole turns to ``y`` in ``[-pi, pi]``; ``cos(y / 4)`` by its Taylor
    series to ``(y/4)^20`` (truncation below 2e-19); then the double angle twice,
    ``cos 2a = 2 cos^2 a - 1``.
    """
    n = np.floor(x * _INV_TWO_PI + 0.5)
    y = (x - n * _TWO_PI_HI) - n * _TWO_PI_LO
    z = 0.25 * y
    z2 = z * z
    p = 1.0 / 2432902008176640000.0
    p = -p * z2 + 1.0 / 6402373705728000.0
    p = -p * z2 + 1.0 / 20922789888000.0
    p = -p * z2 + 1.0 / 87178291200.0
    p = -p * z2 + 1.0 / 479001600.0
    p = -p * z2 + 1.0 / 3628800.0
    p = -p * z2 + 1.0 / 40320.0
    p = -p * z2 + 1.0 / 720.0
    p = -p * z2 + 1.0 / 24.0
    p = -p * z2 + 0.5
    c = 1.0 - p * z2
    c = 2.0 * c * c - 1.0
    return 2.0 * c * c - 1.0
