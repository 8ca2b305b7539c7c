"""The pico board's factory tuning of the two palm rotation joints (SI units).

The palm bases are driven like a finger's joint 0 (:mod:`firmware_sim.assembly.palm_plant`): the
same 17 mm motor, a 480:1 planetary + spur train. The firmware knows them as their datasheets
give them (nominal resistance, back-EMF constant, ratio, efficiency), and runs the shared
:class:`~firmware_sim.firmware.control.JointCascade` with gains derived the way the finger board's
factory gains are (:mod:`firmware_sim.firmware.finger.tuning`): a velocity loop of about 40 rad/s
bandwidth, a position loop of 8 /s, a current loop that corrects the feed-forward. Two changes,
measured on the palm plant through the SPI link:

* the position loop's integral band is 0.3° (ki 2 /s²) instead of the finger's 2° (ki 4): with
  the wider band the integral winds up over the last 2° of the approach and the back-drivable
  spur drive overshoots by about 0.17° and then sticks there for 1.5 s; with 0.3° a 30° step
  settles inside ±0.1° in about 1.2 s and an 85° step in about 1.7 s;
* the velocity loop's integral band is 100 °/s instead of 30 °/s: with 30 °/s a held load of
  1 N·m leaves the joint 5.4° off its target for good (the position P loop asks for 44 °/s,
  outside the band, so the velocity loop runs as P only and balances the load with that error);
  with 100 °/s the integral acts over the whole speed range and the joint returns to within
  0.01° (peak deflection 2.5° at a sudden 1 N·m).

The palm takes
position commands only (spec §5), so its force loop is never used; it is given the finger's gains
to keep the cascade complete.

The current limit (700 mA, as the finger's joint 0 with the same motor) and the speed limit
(70 °/s, spec §1) are assumptions for the palm: the vendor gives neither.
"""

from __future__ import annotations

import math

from firmware_sim.firmware.control import CascadeGains, JointCascade, JointLimits, PidGains
from firmware_sim.firmware.finger.tuning import MOTOR_SUPPLY_V, SAMPLE_PERIOD_S, MotorDatasheet

PALM_MAX_CURRENT_A = 0.700
"""Palm motor current limit (assumption: the finger's joint 0 limit, same motor)."""
PALM_SPEED_LIMIT_RAD_S = math.radians(70.0)
"""Default speed limit (spec §1: 70 °/s measured on the finger joints)."""
PALM_ANGLE_LIMIT_RAD = math.radians(90.0)
"""Soft angle limits ±90° (spec §1: the palm's "limited range", taken as the robot model's)."""

PALM_DATASHEET = MotorDatasheet(
    resistance_ohm=6.0,
    back_emf_v_s_per_rad=0.0125,
    gear_ratio=480.0,
    output_torque_nm_per_a=0.0125 * 480.0 * 0.73 * 0.95,
    drive_inertia_kgm2=1.0e-7 * 480.0**2 + 1.0e-4,
    groove_pitch_rad=0.0,
    max_current_a=PALM_MAX_CURRENT_A,
)
"""Nominal data of a palm base drive (the values of :data:`firmware_sim.assembly.palm_plant.
PALM_AXIS`; no clutch, so no groove pitch; a test checks they agree)."""

VELOCITY_BANDWIDTH_RAD_S = 40.0


def palm_factory_gains() -> CascadeGains:
    """The factory gains of a palm base's loops (SI units, same derivation as the finger's)."""
    m = PALM_DATASHEET
    kpv = VELOCITY_BANDWIDTH_RAD_S * m.drive_inertia_kgm2 / m.output_torque_nm_per_a
    r_over_v = m.resistance_ohm / MOTOR_SUPPLY_V
    return CascadeGains(
        position=PidGains(kp=8.0, ki=2.0, kd=0.0, integral_band=math.radians(0.3)),
        velocity=PidGains(kp=kpv, ki=10.0 * kpv, kd=0.0, integral_band=math.radians(100.0)),
        current=PidGains(kp=0.2 * r_over_v, ki=200.0 * r_over_v, integral_band=0.100),
        force=PidGains(kp=0.08, ki=0.5, kd=0.0, integral_band=2.0),
    )


def palm_factory_cascade() -> JointCascade:
    """A palm base controller with the factory gains and limits."""
    m = PALM_DATASHEET
    return JointCascade(
        palm_factory_gains(),
        JointLimits(
            speed_limit_rad_s=PALM_SPEED_LIMIT_RAD_S,
            current_limit_a=m.max_current_a,
            soft_min_rad=-PALM_ANGLE_LIMIT_RAD,
            soft_max_rad=PALM_ANGLE_LIMIT_RAD,
        ),
        dt=SAMPLE_PERIOD_S,
        emf_feedforward_v_per_rad_s=m.back_emf_v_s_per_rad * m.gear_ratio,
        resistance_feedforward_ohm=m.resistance_ohm,
        supply_v=MOTOR_SUPPLY_V,
    )
