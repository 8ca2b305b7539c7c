"""Wire units: the one place where SI values of the models meet the integers on the wires.

Models work in SI (rad, rad/s, A, N, m, °C, V, s). Every wire (CAN, host link, SPI) carries scaled
integers; each scale is stated here once and every codec converts through these functions.

| quantity | wire unit (LSB) | typical wire type | range on the wire |
| --- | --- | --- | --- |
| joint angle | 0.01° | int16 | ±327.67° |
| joint velocity | 0.1 °/s | int16 | ±3276.7 °/s |
| motor current | 1 mA | int16 | ±32767 mA |
| force | 1 mN | uint16 (int16 signed targets) | 0…65535 mN |
| contact position | 0.01 mm | int16 | ±327.67 mm |
| temperature | 0.1 °C | int16 | ±3276.7 °C |
| supply / detection voltage | 1 mV | uint16 | 0…65.535 V |
| distance (grasp) | 0.1 mm | uint16 | 0…6553.5 mm |

Force targets travel in mN; the vendor GUI shows grams-force, which is converted at the user-facing
edge only (:func:`gram_force_to_newton`).
"""

from __future__ import annotations

import math

ANGLE_LSB_DEG = 0.01
VELOCITY_LSB_DPS = 0.1
CURRENT_LSB_A = 0.001
FORCE_LSB_N = 0.001
POSITION_LSB_M = 0.01e-3
TEMPERATURE_LSB_C = 0.1
VOLTAGE_LSB_V = 0.001
DISTANCE_LSB_M = 0.1e-3

STANDARD_GRAVITY = 9.80665
"""m/s², for grams-force (the vendor GUI's force unit) at the user-facing edge."""


def _to_wire(value: float, lsb: float) -> int:
    return round(value / lsb)


def _from_wire(counts: float, lsb: float) -> float:
    # Divide by the whole number of counts per unit rather than multiply by the LSB: 700 / 1000
    # is exactly the double nearest 0.7, while 700 * 0.001 is not (a limit check of "700 mA <=
    # 0.7 A" must pass).
    return counts / round(1.0 / lsb)


def rad_to_wire(angle_rad: float) -> int:
    """Angle in rad → wire counts of 0.01°."""
    return _to_wire(math.degrees(angle_rad), ANGLE_LSB_DEG)


def wire_to_rad(counts: float) -> float:
    """Wire counts of 0.01° → rad."""
    return math.radians(_from_wire(counts, ANGLE_LSB_DEG))


def deg_to_wire(angle_deg: float) -> int:
    """Angle in degrees → wire counts of 0.01°."""
    return _to_wire(angle_deg, ANGLE_LSB_DEG)


def wire_to_deg(counts: float) -> float:
    """Wire counts of 0.01° → degrees."""
    return _from_wire(counts, ANGLE_LSB_DEG)


def radps_to_wire(velocity_rad_s: float) -> int:
    """Angular velocity in rad/s → wire counts of 0.1 °/s."""
    return _to_wire(math.degrees(velocity_rad_s), VELOCITY_LSB_DPS)


def wire_to_radps(counts: float) -> float:
    """Wire counts of 0.1 °/s → rad/s."""
    return math.radians(_from_wire(counts, VELOCITY_LSB_DPS))


def amp_to_wire(current_a: float) -> int:
    """Current in A → wire mA."""
    return _to_wire(current_a, CURRENT_LSB_A)


def wire_to_amp(counts: float) -> float:
    """Wire mA → A."""
    return _from_wire(counts, CURRENT_LSB_A)


def newton_to_wire(force_n: float) -> int:
    """Force in N → wire mN."""
    return _to_wire(force_n, FORCE_LSB_N)


def wire_to_newton(counts: float) -> float:
    """Wire mN → N."""
    return _from_wire(counts, FORCE_LSB_N)


def metre_to_wire(position_m: float) -> int:
    """Contact position in m → wire counts of 0.01 mm."""
    return _to_wire(position_m, POSITION_LSB_M)


def wire_to_metre(counts: float) -> float:
    """Wire counts of 0.01 mm → m."""
    return _from_wire(counts, POSITION_LSB_M)


def celsius_to_wire(temperature_c: float) -> int:
    """Temperature in °C → wire counts of 0.1 °C."""
    return _to_wire(temperature_c, TEMPERATURE_LSB_C)


def wire_to_celsius(counts: float) -> float:
    """Wire counts of 0.1 °C → °C."""
    return _from_wire(counts, TEMPERATURE_LSB_C)


def volt_to_wire(voltage_v: float) -> int:
    """Voltage in V → wire mV."""
    return _to_wire(voltage_v, VOLTAGE_LSB_V)


def wire_to_volt(counts: float) -> float:
    """Wire mV → V."""
    return _from_wire(counts, VOLTAGE_LSB_V)


def gram_force_to_newton(grams_force: float) -> float:
    """Grams-force (the vendor GUI's force unit) → N; for the user-facing edge only."""
    return grams_force * 1e-3 * STANDARD_GRAVITY


def newton_to_gram_force(force_n: float) -> float:
    """N → grams-force; for the user-facing edge only."""
    return force_n / (1e-3 * STANDARD_GRAVITY)
