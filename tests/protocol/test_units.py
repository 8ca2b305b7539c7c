"""protocol.units: wire scales convert exactly at the limits users set."""

import math

from hypothesis import given
from hypothesis import strategies as st

from protocol import units


def test_limits_in_wire_units_convert_to_the_exact_si_values() -> None:
    # A limit check such as "700 mA <= 0.7 A" must pass: 700 * 0.001 would give 0.7000000000000001.
    assert units.wire_to_amp(700) == 0.7
    assert units.wire_to_amp(400) == 0.4
    assert units.wire_to_deg(9000) == 90.0
    assert units.wire_to_newton(25_000) == 25.0
    assert units.wire_to_rad(9000) == math.radians(90.0)


@given(st.integers(min_value=-32768, max_value=32767))
def test_wire_counts_survive_a_round_trip_through_si(counts: int) -> None:
    assert units.rad_to_wire(units.wire_to_rad(counts)) == counts
    assert units.amp_to_wire(units.wire_to_amp(counts)) == counts
    assert units.radps_to_wire(units.wire_to_radps(counts)) == counts
    assert units.metre_to_wire(units.wire_to_metre(counts)) == counts
    assert units.celsius_to_wire(units.wire_to_celsius(counts)) == counts


def test_grams_force_convert_at_the_user_edge() -> None:
    assert units.gram_force_to_newton(1000.0) == units.STANDARD_GRAVITY
    assert math.isclose(units.newton_to_gram_force(units.gram_force_to_newton(250.0)), 250.0)
