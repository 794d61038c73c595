"""References: exact derivatives against finite differences of the analytic signal."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pamid.control import references as refs
from pamid.control.jets import jdiv, jmul, jsqrt
from pamid.models import kinematics


def fd_check(jet, t, tol):
    h = t[1] - t[0]
    for k in range(3):
        fd = np.gradient(jet[k], h)[3:-3]
        scale = max(np.max(np.abs(jet[k + 1])), 1e-12)
        assert np.max(np.abs(fd - jet[k + 1][3:-3])) <= tol * scale, k


T = np.linspace(0.0, 10.0, 200_001)


def test_sine_by_hand():
    jet = refs.sine(np.array([0.0, 2.5]), 0.22, 0.1)
    w = 2 * math.pi * 0.1
    assert jet[:, 0] == pytest.approx([0.0, 0.22 * w, 0.0, -0.22 * w**3])
    assert jet[0, 1] == pytest.approx(0.22)  # a quarter period


@pytest.mark.parametrize(
    "make, tol",
    [
        (lambda t: refs.sine(t, 0.3, 0.4, 0.1, 0.2), 1e-5),
        (lambda t: refs.multisine(t, [0.1, 0.05], [0.2, 0.7], [0.3, 1.0]), 1e-5),
        # C3 ramps: the fourth derivative jumps at the ramp ends, where central differences
        # of the second derivative lose an order
        (lambda t: refs.step(t, [2.0, 6.0], [0.1, -0.05], rise=1.0), 5e-4),
        (lambda t: refs.from_samples(t, np.linspace(0, 10, 41), np.sin(np.linspace(0, 10, 41))), 1e-4),
    ],
)
def test_jets_match_finite_differences(make, tol):
    fd_check(make(T), T, tol)


def test_circle_through_inverse_kinematics():
    th1, th2, xy = refs.circle(T, (0.4, 0.0), 0.1, 10.0)
    fd_check(th1, T, 1e-5)
    fd_check(th2, T, 1e-5)
    x, y = kinematics.forward(th1[0], th2[0])
    assert np.allclose(x, xy[0], atol=1e-12) and np.allclose(y, xy[1], atol=1e-12)
    assert np.allclose(np.hypot(xy[0] - 0.4, xy[1]), 0.1)
    assert np.degrees(np.max(np.abs(th1[0]))) == pytest.approx(math.degrees(math.asin(0.25)), rel=1e-9)


def test_circle_out_of_reach():
    with pytest.raises(Exception, match="reachable annulus"):
        refs.circle(T[:10], (0.55, 0.0), 0.1, 10.0)


def test_jet_algebra_by_hand():
    t = np.array([0.7])
    f = np.stack([t**3, 3 * t**2, 6 * t, 6 + 0 * t])  # t^3
    g = np.stack([1 + t, 1 + 0 * t, 0 * t, 0 * t])  # 1 + t
    prod = jmul(f, g)  # t^3 + t^4
    assert prod[:, 0] == pytest.approx([0.7**3 + 0.7**4, 3 * 0.49 + 4 * 0.343, 6 * 0.7 + 12 * 0.49, 6 + 24 * 0.7])
    back = jdiv(prod, g)
    assert np.allclose(back, f)
    sq = jsqrt(jmul(g, g))
    assert np.allclose(sq, g)


def test_contour_error():
    assert refs.contour_error(0.5, 0.0, (0.4, 0.0), 0.1) == pytest.approx(0.0)
    assert refs.contour_error(0.4, 0.12, (0.4, 0.0), 0.1) == pytest.approx(0.02)
