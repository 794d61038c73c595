"""Tests of pamid.io.units: the boundary unit conversion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from pamid.errors import LogError
from pamid.io import units as U


@pytest.mark.parametrize(
    ("value", "unit", "expected"),
    [
        (180.0, "deg", math.pi),
        (90.0, "degree", math.pi / 2),
        (1.0, "rad", 1.0),
        (2.5, "kPa", 2500.0),
        (1.5, "bar", 150_000.0),
        (0.3, "MPa", 300_000.0),
        (1.0, "psi", 6894.757293168361),
        (250.0, "ms", 0.25),
        (12.0, "mm", 0.012),
        (3.0, "m", 3.0),
        (7.5, "V", 7.5),
        (0.4, "1", 0.4),
    ],
)
def test_to_si_hand_computed(value, unit, expected):
    out = U.to_si([value], unit)
    assert isinstance(out, np.ndarray) and out.dtype == float
    assert out[0] == pytest.approx(expected, rel=1e-12)


def test_gauge_adds_p_atm_after_conversion():
    out = U.to_si([0.0, 200.0], "kPa", reference="gauge", p_atm=101_300.0)
    np.testing.assert_allclose(out, [101_300.0, 301_300.0])
    np.testing.assert_allclose(U.to_si([2.0], "bar", reference="absolute"), [200_000.0])
    # psi gauge: 14.7 psi gauge is about 2 atm absolute
    assert U.to_si(14.7, "psi", reference="gauge", p_atm=101_325.0) == pytest.approx(
        14.7 * 6894.757293168361 + 101_325.0
    )


def test_from_si_inverts_gauge():
    np.testing.assert_allclose(U.from_si([301_300.0], "kPa", reference="gauge", p_atm=101_300.0), [200.0])
    np.testing.assert_allclose(U.from_si([math.pi], "deg"), [180.0])


def test_to_si_returns_new_array():
    a = np.array([1.0, 2.0])
    out = U.to_si(a, "rad")
    out[0] = 99.0
    assert a[0] == 1.0


def test_quantity_of_and_accepted_units():
    assert U.quantity_of("deg") == "angle"
    assert U.quantity_of("psi") == "pressure"
    assert U.quantity_of("m") == "length"
    assert U.quantity_of("1") == "dimensionless"
    assert U.accepted_units("pressure") == ["Pa", "kPa", "bar", "MPa", "psi"]
    assert U.si_unit("angle") == "rad"
    assert U.factor("kPa") == 1000.0
    # a level (tank) is given in length units
    np.testing.assert_allclose(U.to_si([250.0], "mm", quantity="level"), [0.25])


def test_unknown_unit_lists_accepted_units():
    with pytest.raises(LogError) as exc:
        U.to_si([1.0], "kpa")
    msg = str(exc.value)
    assert "unknown unit 'kpa'" in msg and "case-sensitive" in msg
    assert "'kPa'" in msg and "'deg'" in msg and "'psi'" in msg
    assert "\n" not in msg


def test_unit_of_wrong_quantity():
    with pytest.raises(LogError, match=r"unit 'deg' is not a unit of pressure.*'Pa', 'kPa'"):
        U.to_si([1.0], "deg", quantity="pressure")
    with pytest.raises(LogError, match="unknown quantity 'speed'"):
        U.accepted_units("speed")


def test_reference_errors():
    with pytest.raises(LogError, match="not a pressure"):
        U.to_si([1.0], "deg", reference="gauge", p_atm=1e5)
    with pytest.raises(LogError, match="p_atm"):
        U.to_si([1.0], "kPa", reference="gauge")
    with pytest.raises(LogError, match="unknown pressure reference"):
        U.to_si([1.0], "kPa", reference="relative", p_atm=1e5)  # type: ignore[arg-type]


def test_non_string_unit():
    with pytest.raises(LogError, match="unit must be a string"):
        U.to_si([1.0], 1)  # type: ignore[arg-type]
    assert not U.is_unit(1) and U.is_unit("1")


finite = st.floats(min_value=-1e9, max_value=1e9, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(finite, min_size=1, max_size=20), st.sampled_from(U.accepted_units()))
def test_round_trip(values, unit):
    back = U.from_si(U.to_si(values, unit), unit)
    np.testing.assert_allclose(back, values, rtol=1e-12, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(finite, min_size=1, max_size=20),
    st.sampled_from(U.accepted_units("pressure")),
    st.floats(min_value=5e4, max_value=1.2e5),
)
def test_gauge_round_trip(values, unit, p_atm):
    si = U.to_si(values, unit, reference="gauge", p_atm=p_atm)
    np.testing.assert_allclose(si - p_atm, np.asarray(values) * U.factor(unit), rtol=1e-9, atol=1e-3)
    back = U.from_si(si, unit, reference="gauge", p_atm=p_atm)
    np.testing.assert_allclose(back, values, rtol=1e-9, atol=1e-3)


@settings(max_examples=40, deadline=None)
@given(finite, st.sampled_from(["deg", "kPa", "bar", "ms", "mm"]))
def test_to_si_is_linear(x, unit):
    f = U.factor(unit)
    assert U.to_si([x], unit)[0] == pytest.approx(x * f, rel=1e-12, abs=1e-12)
