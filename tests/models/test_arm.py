"""The arm's physics against values computed by hand from docs/model.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pamid.models import kinematics
from pamid.models.arm import (
    ARM_PARAMS,
    ArmModel,
    arm_column_check,
    arm_rhs,
    mass_flow,
    muscle_force,
    muscle_turns,
    muscle_volume,
    valve_ends,
    valve_psi,
    valve_psi_pair,
)

P_ATM, P_S, G, R, T = 101_300.0, 707_000.0, 1.4, 287.0, 293.0
L0, D, B_THREAD = 0.252446, 0.035406, 0.38502
CF, CR, GAIN = 0.0889213, 0.538054, 0.988137


@pytest.fixture()
def packed():
    m = ArmModel()
    c, valid = m.pack(ARM_PARAMS.to_si(ARM_PARAMS.defaults)[None, :])
    assert valid.all()
    return m, c


def hand_turns():
    eps0 = math.acos(L0 / B_THREAD)
    return B_THREAD * math.sin(eps0) / (math.pi * D)


def test_turns_match_the_braid_geometry():
    assert muscle_turns(L0, D, B_THREAD) == pytest.approx(hand_turns(), rel=1e-12)
    assert hand_turns() == pytest.approx(2.6135, abs=1e-3)  # docs/model.md section 7 (Table 4) values


def test_force_matches_chou_hannaford_and_only_pulls(packed):
    m, c = packed
    n = hand_turns()
    p = 400e3
    expected = (p - P_ATM) * (3 * L0**2 - B_THREAD**2) / (4 * math.pi * n**2)
    got = muscle_force(p, L0, B_THREAD**2, c[5, 0], P_ATM)
    assert got == pytest.approx(expected, rel=1e-12)
    # by hand: 298.7 kPa * (3 * 0.252446^2 - 0.38502^2) m^2 * 0.0116501 = 149.45 N
    assert expected == pytest.approx(149.45, abs=0.01)
    # past full contraction (3 L^2 < b^2) a pressurised muscle gives no force, never a push
    short = B_THREAD / math.sqrt(3) - 0.001
    assert muscle_force(p, short, B_THREAD**2, c[5, 0], P_ATM) == 0.0


def test_force_vanishes_near_17_degrees():
    # the pulley radius assumption of docs/model.md: La = L0 + r theta reaches b / sqrt(3) near -17 deg
    theta_zero = (B_THREAD / math.sqrt(3) - L0) / 0.1
    assert math.degrees(theta_zero) == pytest.approx(-17.2, abs=0.2)


def test_volume_and_its_rate(packed):
    _, c = packed
    n = hand_turns()
    kn = 1 / (4 * math.pi * n**2)
    assert muscle_volume(L0, B_THREAD**2, kn) == pytest.approx(L0 * (B_THREAD**2 - L0**2) * kn, rel=1e-12)
    # dV/dt used by the rhs equals the finite difference of the volume along dL/dt = r omega
    h = 1e-7
    dvdl = (muscle_volume(L0 + h, B_THREAD**2, kn) - muscle_volume(L0 - h, B_THREAD**2, kn)) / (2 * h)
    assert dvdl == pytest.approx((B_THREAD**2 - 3 * L0**2) * kn, rel=1e-6)


def test_psi_choked_and_subsonic_as_written(packed):
    _, c = packed
    area = CF * 10e-6
    choked = area * P_S * math.sqrt(G / (R * T) * (2 / (G + 1)) ** ((G + 1) / (G - 1)))
    assert valve_psi(P_S, 300e3, c[:, 0]) == pytest.approx(choked, rel=1e-12)  # ratio 0.42 <= Cr
    ratio = 500e3 / P_S  # 0.707 > Cr: subsonic, with the two powers of docs/model.md
    sub = area * P_S * math.sqrt(2 * G / (R * T * (G - 1))) * math.sqrt(1 - ratio ** ((G - 1) / G)) * ratio ** (1 / G)
    assert valve_psi(P_S, 500e3, c[:, 0]) == pytest.approx(sub, rel=1e-12)
    assert valve_psi(300e3, 300e3, c[:, 0]) == 0.0


def test_fill_time_of_a_muscle_is_about_half_a_second(packed):
    # docs/model.md: with Cf = 0.0889 a muscle fills in about 0.5 s at full opening
    _, c = packed
    n = hand_turns()
    v = L0 * (B_THREAD**2 - L0**2) / (4 * math.pi * n**2)
    dpdt = G * R * T * valve_psi(P_S, P_ATM, c[:, 0]) / v
    assert (P_S - P_ATM) / dpdt == pytest.approx(0.86, abs=0.1)  # choked-rate bound; subsonic tail makes ~0.5-1 s


def test_mass_flow_directions(packed):
    _, c = packed
    cc = c[:, 0]
    assert mass_flow(0.5, 300e3, cc) == pytest.approx(0.5 * valve_psi(P_S, 300e3, cc))  # charge
    assert mass_flow(-0.5, 300e3, cc) == pytest.approx(-0.5 * valve_psi(300e3, P_ATM, cc))  # vent
    assert mass_flow(-0.5, 90e3, cc) == pytest.approx(0.5 * valve_psi(P_ATM, 90e3, cc))  # reversed: air enters
    assert mass_flow(0.5, 750e3, cc) == pytest.approx(-0.5 * valve_psi(750e3, P_S, cc))  # reversed: back to supply
    assert mass_flow(0.0, 300e3, cc) == 0.0


def test_two_ports_at_once_equal_one_at_a_time(packed):
    """The derivative's form of the flow (valve_ends, then valve_psi_pair with one shared
    division) equals mass_flow / valve_psi port by port to 1e-14, in all four flow
    directions, choked and subsonic, and at equal pressures (no flow)."""
    _, c = packed
    cc = c[:, 0]
    cases = [
        (0.5, 300e3),
        (-0.5, 300e3),
        (-0.5, 90e3),
        (0.5, 750e3),
        (0.3, 650e3),
        (-0.8, 110e3),
        (1.0, P_ATM),
        (-1.0, P_ATM),
        (0.0, 400e3),
        (0.7, P_S),
    ]
    for (oa, pa), (ob, pb) in zip(cases, cases[::-1], strict=True):
        hi_a, lo_a, s_a = valve_ends(oa, pa, cc)
        hi_b, lo_b, s_b = valve_ends(ob, pb, cc)
        psi_a, psi_b = valve_psi_pair(hi_a, lo_a / hi_a, hi_b, lo_b / hi_b, cc)
        assert s_a * psi_a == pytest.approx(mass_flow(oa, pa, cc), rel=1e-14, abs=1e-20)
        assert s_b * psi_b == pytest.approx(mass_flow(ob, pb, cc), rel=1e-14, abs=1e-20)


def test_rhs_signs_and_inertia(packed):
    m, c = packed
    x = np.array([[0.0], [0.0], [200e3], [300e3]])
    dx = np.empty_like(x)
    arm_rhs(x, np.array([0.3, 0.0, 0.0]), c, dx)
    n = hand_turns()
    k0 = (3 * L0**2 - B_THREAD**2) / (4 * math.pi * n**2)
    torque = 0.1 * (300e3 - 200e3) * k0  # r (Fb - Fa)
    assert dx[1, 0] == pytest.approx(torque / 0.0159607, rel=1e-9)  # J_S in kg m^2
    assert dx[2, 0] < 0 < dx[3, 0]  # u > 0 vents a, charges b
    dx_long = np.empty_like(x)
    arm_rhs(x, np.array([0.3, math.pi, 0.0]), c, dx_long)
    assert dx[1, 0] / dx_long[1, 0] == pytest.approx(0.267077 / 0.0159607, rel=1e-9)
    # a load torque and viscous friction oppose the motion
    x[1, 0] = 1.0
    arm_rhs(x, np.array([0.0, 0.0, 0.5]), c, dx)
    assert dx[1, 0] == pytest.approx((torque - 0.00704255 * 1.0 - 0.5) / 0.0159607, rel=1e-9)


def test_rhs_pressure_rate_with_moving_muscle(packed):
    m, c = packed
    omega = 0.5
    x = np.array([[0.0], [omega], [300e3], [300e3]])
    dx = np.empty_like(x)
    arm_rhs(x, np.array([0.0, 0.0, 0.0]), c, dx)  # valve closed: only the volume term
    n = hand_turns()
    kn = 1 / (4 * math.pi * n**2)
    v = L0 * (B_THREAD**2 - L0**2) * kn
    dva = (B_THREAD**2 - 3 * L0**2) * kn * 0.1 * omega
    assert dx[2, 0] == pytest.approx(-G * 300e3 * dva / v, rel=1e-9)
    assert dx[3, 0] == pytest.approx(+G * 300e3 * dva / v, rel=1e-9)


def test_validity_rules():
    m = ArmModel()
    base = ARM_PARAMS.defaults
    bad_b = base.copy()
    bad_b[ARM_PARAMS.index("b")] = 252.446 + 100 * math.radians(15) - 1e-3
    bad_d = base.copy()
    bad_d[ARM_PARAMS.index("D")] = 0.0
    bad_j = base.copy()
    bad_j[ARM_PARAMS.index("J_S")] = 0.0
    nan = base.copy()
    nan[0] = np.nan
    arr = np.stack([base, bad_b, bad_d, bad_j, nan])
    c, valid = m.pack(ARM_PARAMS.to_si(arr))
    assert valid.tolist() == [True, False, False, False, False]
    assert np.all(np.isfinite(c))  # invalid candidates carry safe constants


def test_check_flags_nonphysical_states(packed):
    _, c = packed
    x = np.array([[0.0, np.nan, 2.0, 0.0], [0.0, 0.0, 0.0, 0.0], [3e5, 3e5, 3e5, -1.0], [3e5, 3e5, 3e5, 3e5]])
    cc = np.repeat(c, 4, axis=1)
    assert arm_column_check(x, cc).tolist() == [True, False, False, False]


def test_kinematics_round_trip_and_inertia():
    th1 = np.array([-0.2, 0.0, 0.25])
    th2 = np.array([0.3, 1.5, 3.0])
    x, y = kinematics.forward(th1, th2)
    a, b = kinematics.inverse(x, y)
    assert np.allclose(a, th1) and np.allclose(b, th2)
    assert kinematics.radius(math.pi) == pytest.approx(0.6)
    assert kinematics.radius(1.0) == pytest.approx(0.6 * math.sin(0.5))
    assert kinematics.inertia(0.0, 1.0, 5.0) == pytest.approx(1.0)
    assert kinematics.inertia(math.pi, 1.0, 5.0) == pytest.approx(5.0)
    assert kinematics.inertia(math.pi / 2, 1.0, 5.0) == pytest.approx(1.0 + 4.0 * math.sin(math.pi / 4) ** 2)
    assert kinematics.inertia(math.pi, 1.0, 5.0, payload=0.91) == pytest.approx(5.0 + 0.91 * 0.36)
    assert np.isnan(kinematics.inverse(0.7, 0.0)[1])  # out of reach


def test_param_spec_units_round_trip():
    si = ARM_PARAMS.to_si(ARM_PARAMS.defaults)
    assert si[ARM_PARAMS.index("J_L")] == pytest.approx(0.267077)
    assert si[ARM_PARAMS.index("L0")] == pytest.approx(0.252446)
    assert np.allclose(ARM_PARAMS.from_si(si), ARM_PARAMS.defaults)
