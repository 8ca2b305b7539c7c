"""The finger board's factory tuning: nominal motor data and loop gains, per joint (SI units).

The firmware knows its motors as their datasheets give them (nominal resistance, back-EMF constant,
gear ratio); these feed the current loop's feed-forward. The gains are the board's factory
calibration (the vendor's values are not public; these were tuned on the plant in
:mod:`firmware_sim.plant`, see docs/finger.md): a velocity loop of about 40 rad/s bandwidth,
a position loop of 8 /s, a current loop that corrects the feed-forward, and a force loop
(kp 0.4 (rad/s)/N, ki 0.05, kd 0.01 rad/N on the filtered force rate, output capped at the
20 °/s approach speed; tuned on 5 and 10 kN/m obstacles, see docs/finger.md).
Integral bands: 2° (position), 250 °/s (velocity: wider than the speed limit plus a back-driven
joint's speed, so that a joint pushed back under load still gets its integral), 300 mA (current),
1 N (force).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_sim.firmware.control import (
    CascadeGains,
    JointCascade,
    JointLimits,
    PidGains,
)

COPPER_TEMPERATURE_COEFFICIENT = 0.00393
"""1/K: the winding resistance the firmware assumes rises with its measured temperature."""
SAMPLE_PERIOD_S = 1e-3
"""1 kHz sampling and control (spec §4)."""
MOTOR_SUPPLY_V = 12.0
"""The motor rail (spec §1: the palm's power module makes 12 V)."""


@dataclass(frozen=True)
class MotorDatasheet:
    """What the firmware knows of a joint's motor and gear (nominal values)."""

    resistance_ohm: float
    back_emf_v_s_per_rad: float
    gear_ratio: float
    output_torque_nm_per_a: float
    drive_inertia_kgm2: float
    groove_pitch_rad: float
    max_current_a: float


DATASHEETS = (
    MotorDatasheet(
        resistance_ohm=6.0,
        back_emf_v_s_per_rad=0.0125,
        gear_ratio=480.0,
        output_torque_nm_per_a=0.0125 * 480.0 * 0.67,
        drive_inertia_kgm2=1.0e-7 * 480.0**2 + 3.0e-4,
        groove_pitch_rad=2.0 * math.pi / 24,
        max_current_a=0.700,
    ),
    MotorDatasheet(
        resistance_ohm=7.5,
        back_emf_v_s_per_rad=0.011,
        gear_ratio=750.0,
        output_torque_nm_per_a=0.011 * 750.0 * 0.405,
        drive_inertia_kgm2=6.0e-8 * 750.0**2 + 4.0e-5,
        groove_pitch_rad=2.0 * math.pi / 24,
        max_current_a=0.400,
    ),
)
"""Joint 0 and joint 1 (the values of :mod:`firmware_sim.plant.motor` / ``gears``; a test
checks)."""

VELOCITY_BANDWIDTH_RAD_S = 40.0
VELOCITY_I_BAND_DPS = 250.0
"""Velocity loop integral band, °/s (design parameter): wider than the largest error a joint under
load can show — a position loop asking for the 100 °/s ceiling while an outside torque back-drives
the joint at up to about 150 °/s. At 120 °/s such a joint lost its integral and the P term alone
(0.23 A per rad/s on joint 0) settled at about 0.55 A, short of the 700 mA limit, so joint 0 was
back-driven by 5.5 N·m that the drive holds at 700 mA (issue 20)."""

FACTORY_PWM_PERIOD = 5000
"""PWM timer period in counts (vendor default)."""
FACTORY_MAX_SPEED_DPS = 100.0
"""Config speed ceiling (°/s): the most a LIMITS frame may set; the motors give about 110/85 °/s."""
DEFAULT_SPEED_DPS = 70.0
"""Speed limit in force after power-up (°/s): the spec's measured joint speed (hand-spec §1)."""


def factory_gains(joint: int) -> CascadeGains:
    """The factory gains of ``joint``'s four loops (SI units)."""
    m = DATASHEETS[joint]
    kpv = VELOCITY_BANDWIDTH_RAD_S * m.drive_inertia_kgm2 / m.output_torque_nm_per_a
    r_over_v = m.resistance_ohm / MOTOR_SUPPLY_V
    return CascadeGains(
        position=PidGains(kp=15.0, ki=10.0, kd=0.0, integral_band=math.radians(2.0)),
        velocity=PidGains(
            kp=kpv, ki=4.0 * kpv, kd=0.0, integral_band=math.radians(VELOCITY_I_BAND_DPS)
        ),
        current=PidGains(kp=0.5 * r_over_v, ki=200.0 * r_over_v, integral_band=0.300),
        force=PidGains(kp=0.4, ki=0.05, kd=0.01, integral_band=1.0),
    )


def factory_cascade(joint: int, *, separation: bool = True) -> JointCascade:
    """A joint controller with the factory gains and limits (70 °/s, the joint's max current)."""
    m = DATASHEETS[joint]
    return JointCascade(
        factory_gains(joint),
        JointLimits(speed_limit_rad_s=math.radians(70.0), current_limit_a=m.max_current_a),
        dt=SAMPLE_PERIOD_S,
        emf_feedforward_v_per_rad_s=m.back_emf_v_s_per_rad * m.gear_ratio,
        resistance_feedforward_ohm=m.resistance_ohm,
        supply_v=MOTOR_SUPPLY_V,
        separation=separation,
    )
