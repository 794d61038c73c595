"""Kinematics of the two-axis arm (docs/model.md section 2) and the theta1 inertia (section 2).

All lengths in metres, angles in radians. Functions accept scalars or arrays.
theta2 is the fold angle between links 2 and 3: 0 folded (closest), pi straight.
"""

from __future__ import annotations

import numpy as np

__all__ = ["radius", "inertia_fraction", "inertia", "forward", "inverse"]


def radius(theta2, l2: float = 0.3, l3: float = 0.3):
    """Polar radius rho (m) of the end effector for fold angle ``theta2`` (rad).

    rho = sqrt(l2^2 + l3^2 - 2 l2 l3 cos(theta2)); equals 2 l sin(theta2/2) for equal links.
    """
    return np.sqrt(np.maximum(l2 * l2 + l3 * l3 - 2.0 * l2 * l3 * np.cos(theta2), 0.0))


def inertia_fraction(theta2, l2: float = 0.3, l3: float = 0.3):
    """(rho^2 - rho_min^2) / (rho_max^2 - rho_min^2) in [0, 1] for ``theta2`` (rad).

    0 at theta2 = 0 (short, inertia J_S), 1 at theta2 = pi (long, inertia J_L).
    """
    rmin2 = (l2 - l3) ** 2
    rmax2 = (l2 + l3) ** 2
    rho2 = l2 * l2 + l3 * l3 - 2.0 * l2 * l3 * np.cos(theta2)
    return (rho2 - rmin2) / (rmax2 - rmin2)


def inertia(theta2, j_short, j_long, payload: float = 0.0, l2: float = 0.3, l3: float = 0.3):
    """Inertia of the theta1 axis (kg m^2), docs/model.md section 2.

    Parameters
    ----------
    theta2 : float or ndarray
        Fold angle (rad).
    j_short, j_long : float or ndarray
        J_S and J_L (kg m^2).
    payload : float
        Point mass at the end effector (kg); adds ``payload * rho^2``.
    l2, l3 : float
        Link lengths (m).
    """
    frac = inertia_fraction(theta2, l2, l3)
    return j_short + (j_long - j_short) * frac + payload * radius(theta2, l2, l3) ** 2


def forward(theta1, theta2, l2: float = 0.3, l3: float = 0.3):
    """End-effector position ``(x, y)`` (m) in the horizontal plane for joint angles (rad)."""
    rho = radius(theta2, l2, l3)
    return rho * np.cos(theta1), rho * np.sin(theta1)


def inverse(x, y, l2: float = 0.3, l3: float = 0.3):
    """Joint angles ``(theta1, theta2)`` (rad) that put the end effector at ``(x, y)`` (m).

    theta1 = atan2(y, x); theta2 = acos((l2^2 + l3^2 - rho^2) / (2 l2 l3)). Points outside
    the reachable annulus give NaN for theta2.
    """
    rho2 = np.asarray(x) ** 2 + np.asarray(y) ** 2
    cos2 = (l2 * l2 + l3 * l3 - rho2) / (2.0 * l2 * l3)
    with np.errstate(invalid="ignore"):
        theta2 = np.where(np.abs(cos2) <= 1.0, np.arccos(np.clip(cos2, -1.0, 1.0)), np.nan)
    return np.arctan2(y, x), theta2
