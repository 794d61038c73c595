"""The vectorisable log / exp / cos against numpy's (libm's) on their domains, in numpy and
compiled, and the valve flow function built on them against the textbook formula.

The accuracy stated in :mod:`pamid.models.vmath` is what these tests hold it to.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st
from numba import njit

from pamid.models.vmath import vcos, vexp, vlog, vlog2
from pamid.sim.replay import FASTMATH


@njit(fastmath=set(FASTMATH), error_model="numpy", cache=False)
def _compiled(x, z, a, out):
    for i in range(x.shape[0]):
        out[0, i] = vlog(x[i])
        out[1, i] = vexp(z[i])
        out[2, i] = vcos(a[i])


@njit(fastmath=set(FASTMATH), error_model="numpy", cache=False)
def _compiled_log2(x, y, out):
    for i in range(x.shape[0]):
        out[0, i], out[1, i] = vlog2(x[i], y[i])


def _grid(n=200_001):
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            np.exp(rng.uniform(-700.0, 700.0, n)),
            np.linspace(1e-9, 2.0, n),
            [1.0, 0.5, 2.0, math.sqrt(2.0), np.nextafter(math.sqrt(2.0), 2.0), 2.3e-308],
        ]
    )
    z = np.concatenate(
        [
            rng.uniform(-708.0, 709.0, n),
            np.linspace(-1.0, 1.0, n),
            [0.0, -708.0, 709.0, math.log(2.0) / 2, -math.log(2.0) / 2, 0.0],
        ]
    )
    a = np.concatenate(
        [rng.uniform(-1e4, 1e4, n), np.linspace(-7.0, 7.0, n), [0.0, math.pi, -math.pi, math.pi / 2, 2 * math.pi, 1e4]]
    )
    return x, z, a


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "numba"])
def test_against_libm_on_the_whole_domain(compiled):
    x, z, a = _grid()
    if compiled:
        out = np.empty((3, x.size))
        _compiled(x, z, a, out)
        lg, ex, co = out
    else:
        lg, ex, co = vlog(x), vexp(z), vcos(a)
    ref_l, ref_e, ref_c = np.log(x), np.exp(z), np.cos(a)
    # log: relative where |ln x| is not tiny, absolute near x = 1
    assert np.max(np.abs(lg - ref_l) / np.maximum(np.abs(ref_l), 1.0)) < 4e-16
    rel_e = np.abs(ex / ref_e - 1.0)
    small = np.abs(z) <= 10.0  # the valve's range: |z| < 6
    assert np.max(rel_e[small]) < 6e-16
    # compiled with reassociation the split of ln 2 no longer cancels exactly: error ~ |z| ulp
    assert np.max(rel_e) < (3e-14 if compiled else 4e-16)
    err_c = np.abs(co - ref_c)
    assert np.max(err_c[np.abs(a) <= 10.0]) < 4e-15  # the arm's fold angle: 0 to pi
    assert np.max(err_c) < (1e-12 if compiled else 4e-15)


@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "numba"])
def test_log_of_two_numbers_with_one_division(compiled):
    """vlog2(x, y) = (ln x, ln y) to libm's accuracy but for a few ulps of the shared
    reciprocal: within 1e-15 (relative, absolute near 1) over the whole domain, pairs drawn
    independently, both orders."""
    x, _, _ = _grid()
    y = np.random.default_rng(1).permutation(x)
    if compiled:
        out = np.empty((2, x.size))
        _compiled_log2(x, y, out)
        lx, ly = out
    else:
        lx, ly = vlog2(x, y)
    for got, arg in ((lx, x), (ly, y)):
        ref = np.log(arg)
        assert np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1.0)) < 1e-15


def test_exact_points():
    assert vlog(1.0) == 0.0
    assert vexp(0.0) == 1.0
    assert vcos(0.0) == 1.0
    assert vexp(1.0) == pytest.approx(math.e, rel=3e-16)
    assert vlog(2.0) == pytest.approx(math.log(2.0), rel=2e-16)


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=1e-300, max_value=1e300), st.floats(min_value=0.05, max_value=2.0))
def test_power_identity_fuzz(x, a):
    """x^a = exp(a ln x), the form the valve's flow function uses, to a few ulps."""
    assume(abs(a * math.log(x)) <= 700.0)  # vexp's domain
    got = float(vexp(a * vlog(x)))
    want = x**a
    assert got == pytest.approx(want, rel=2e-15 * max(1.0, abs(a * math.log(x))))


def test_flow_function_matches_the_textbook_power():
    """docs/model.md's subsonic flow, C2 sqrt(1 - r^((g-1)/g)) r^(1/g), with ** as reference."""
    from pamid.models.arm import ARM_PARAMS, ArmModel, valve_psi

    m = ArmModel()
    c, _ = m.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    cc = c[:, 0]
    g = m.gamma
    p_up = m.p_supply
    for p_down in np.linspace(0.6 * p_up, p_up, 41):  # above the critical ratio 0.538
        r = p_down / p_up
        want = (
            cc[6]
            * p_up
            * math.sqrt(2 * g / (m.gas_constant * m.temperature * (g - 1)))
            * math.sqrt(max(1 - r ** ((g - 1) / g), 0.0))
            * r ** (1 / g)
        )
        assert float(valve_psi(p_up, p_down, cc)) == pytest.approx(want, rel=1e-13, abs=1e-18)
