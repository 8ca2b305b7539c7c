"""Motor and joint protection of the finger board (spec §4 "Protection").

All checks run once per 1 kHz sample on the firmware's own measurements.

* **Over-current** (:class:`OverCurrentTrip`): the filtered current above 1.5 × the joint's
  ``max_current`` for 20 consecutive samples (20 ms: longer than a PWM or impact transient, far
  shorter than the winding's thermal time constant). The current loop holds the current at its
  limit, so this catches a loop or driver failure, or a short. Trip: the joint's bridge off, fault
  latched (node state FAULT) until the main board clears it. Thresholds are assumptions.
* **Over-temperature** (:class:`ThermalGuard`): derate first, then stop. From 70 °C the current
  limit falls linearly to 30 % at 90 °C; at 90 °C the motor stops and the fault latches until the
  winding is below 60 °C (assumptions; the seed only says a temperature sensor protects the motor,
  3.1.2.1).
* **Overload** (:class:`SlipDetector`): the plunger clutch slipping (seed 3.2.1), detected from
  the clutch's own state: the angle between the joint and its drive. While the clutch is engaged
  that angle is a whole number of grooves; when the plunger leaves its groove it changes, fast.
  There is no second encoder on the drive side, so the board tracks the drive's angle from its
  motor's voltage equation, ``ω_m = (V − R(T)·i)/k_e`` integrated over the samples (a worm with
  its bridge off stands still: it cannot be back-driven), and re-anchors it slowly to the joint
  while engaged (``anchor_time_s``: the estimate's drift is far below a slip's speed). The joint
  more than ``slip_angle_rad`` away from its groove for ``slip_samples`` samples has slipped: the
  board reports it once, and brakes the motor (bridge on, 0 V) so that the drive comes to rest and
  stays observable. The plunger has re-seated when the joint sits within ``seat_tolerance_rad`` of
  a groove, moving with the drive, for ``reseat_samples`` samples, off its end stops (resting on a
  stop, the joint can sit at a groove's angle with the plunger still on the land). The new offset
  (whole grooves) is kept. A back-drivable joint 0 with its bridge off (coasting) gives no drive
  speed; there a slip is an acceleration the engaged train cannot have (the drive's reflected
  inertia caps it at a few hundred rad/s² below T_max, a free link reaches about 20,000), away
  from the end stops, where an impact decelerates any joint that fast.
  One slip gives one slip event and one re-seat event, however long the overload lasts: the event
  semantics the main board's Overload events (and the soak's overload injections) rely on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ProtectionLimits:
    """Trip thresholds (assumptions, see the module docstring)."""

    over_current_factor: float = 1.5
    over_current_samples: int = 20
    derate_start_c: float = 70.0
    stop_c: float = 90.0
    derate_floor: float = 0.3
    temperature_reset_c: float = 60.0
    slip_angle_rad: float = math.radians(2.0)
    """About an eighth of the 15° groove pitch: far above the drive estimate's error and the Hall
    sensor's (≤ 0.1° each), and what a slipping link covers in about a millisecond."""
    slip_samples: int = 2
    slip_acceleration_rad_s2: float = 2000.0
    """Where the drive's speed is not known (joint 0 coasting, a current off the ADC's scale):
    an engaged train below T_max stays under ~270 rad/s²; a free link accelerates at about
    T_max/J_link ≈ 20,000 rad/s²."""
    anchor_time_s: float = 0.5
    """Time constant of the drive estimate's re-anchoring to the joint while engaged."""
    seat_tolerance_rad: float = math.radians(1.0)
    reseat_speed_rad_s: float = math.radians(3.0)
    reseat_samples: int = 20
    reseat_timeout_samples: int = 300
    """Joint and drive at rest together, off the stops, for this many samples: re-seated in the
    nearest groove even if the drive estimate disagrees (it cannot stay wrong for good)."""
    sensor_jump_rad: float = math.radians(5.0)
    sensor_jump_from_rad: float = math.radians(0.5)
    """An engaged joint that moved less than ``sensor_jump_from_rad`` in the sample before and then
    jumps by more than ``sensor_jump_rad`` in one sample has not slipped (a slip accelerates: its
    first millisecond covers about 1°, the next ones 3°, 5°, …, and it is detected at 2°): the
    sensor or a test fixture placed the joint (``FingerPlant.set_joint_angle``), and the drive
    estimate re-anchors."""
    end_stop_zone_rad: float = math.radians(92.5)
    """Beyond this the joint rests on (or is at) its mechanical end stop (±93°, plant)."""


class OverCurrentTrip:
    """Counts samples above the trip level; True once it trips."""

    __slots__ = ("_count", "limits", "tripped")

    def __init__(self, limits: ProtectionLimits) -> None:
        self.limits = limits
        self._count = 0
        self.tripped = False

    @property
    def pending(self) -> bool:
        """True while samples above the trip level are being counted."""
        return self._count > 0

    def check(self, current_a: float, max_current_a: float) -> bool:
        """One sample; returns True on the sample that trips."""
        if abs(current_a) > self.limits.over_current_factor * max_current_a:
            self._count += 1
            if self._count >= self.limits.over_current_samples and not self.tripped:
                self.tripped = True
                return True
        else:
            self._count = 0
        return False

    def clear(self) -> None:
        """The main board cleared the fault."""
        self._count = 0
        self.tripped = False


class ThermalGuard:
    """Derating factor and stop latch from the winding temperature."""

    __slots__ = ("derating", "limits", "stopped")

    def __init__(self, limits: ProtectionLimits) -> None:
        self.limits = limits
        self.stopped = False
        self.derating = 1.0

    def check(self, temperature_c: float) -> bool:
        """Update from a reading; returns True when the stop trips."""
        lim = self.limits
        if temperature_c <= lim.derate_start_c:
            self.derating = 1.0
        elif temperature_c >= lim.stop_c:
            self.derating = lim.derate_floor
        else:
            frac = (temperature_c - lim.derate_start_c) / (lim.stop_c - lim.derate_start_c)
            self.derating = 1.0 - frac * (1.0 - lim.derate_floor)
        if temperature_c >= lim.stop_c and not self.stopped:
            self.stopped = True
            return True
        return False

    def can_clear(self, temperature_c: float) -> bool:
        """True when the winding is cool enough to clear a stop."""
        return temperature_c < self.limits.temperature_reset_c

    def clear(self) -> None:
        """Clear the stop latch."""
        self.stopped = False


class SlipDetector:
    """Overload (clutch slip) detection and re-seat tracking for one joint (see the module
    docstring): a model of the clutch's state from the joint angle and the drive's estimate."""

    __slots__ = (
        "_count",
        "_last_angle",
        "_last_jump",
        "_last_velocity",
        "_rest",
        "_still",
        "drive_rad",
        "limits",
        "offset_grooves",
        "pitch_rad",
        "slip_angle_rad",
        "slipping",
    )

    def __init__(self, limits: ProtectionLimits, groove_pitch_rad: float) -> None:
        self.limits = limits
        self.pitch_rad = groove_pitch_rad
        self.slipping = False
        self.offset_grooves = 0
        """Grooves between joint and drive since power-up (the joint ahead in +q: positive)."""
        self.slip_angle_rad = 0.0
        """Joint angle where the last slip began, rad."""
        self.drive_rad: float | None = None
        """The drive's angle (joint side, rad; same origin as the joint at power-up)."""
        self._count = 0
        self._still = 0
        self._rest = 0
        self._last_velocity = 0.0
        self._last_angle = 0.0
        self._last_jump = 0.0

    def update(
        self, dt: float, angle_rad: float, velocity_rad_s: float, drive_speed_rad_s: float | None
    ) -> int:
        """One sample. Returns +1 on the sample a slip is detected, −1 when it re-seats, else 0.

        ``drive_speed_rad_s``: the drive's speed inferred from the motor (joint side), None when
        it cannot be known (a back-drivable drive with its bridge off).
        """
        lim = self.limits
        accel = (velocity_rad_s - self._last_velocity) / dt
        self._last_velocity = velocity_rad_s
        offset = self.offset_grooves * self.pitch_rad
        at_stop = angle_rad > lim.end_stop_zone_rad or angle_rad < -lim.end_stop_zone_rad
        drive = self.drive_rad
        jump = angle_rad - self._last_angle
        still_before = -lim.sensor_jump_from_rad < self._last_jump < lim.sensor_jump_from_rad
        self._last_angle = angle_rad
        self._last_jump = jump
        if drive is None or (
            not self.slipping
            and still_before
            and (jump > lim.sensor_jump_rad or jump < -lim.sensor_jump_rad)
        ):
            drive = angle_rad - offset  # a jump no slip can make: re-anchor, do not count it
        if not self.slipping:
            if drive_speed_rad_s is None:
                # Not observable (a coasting back-drivable drive, a current off the ADC's
                # scale): the drive goes with the joint unless the joint accelerates as no
                # engaged train can (an impact on an end stop aside).
                a_max = lim.slip_acceleration_rad_s2
                if at_stop or -a_max <= accel <= a_max:
                    drive = angle_rad - offset
            else:
                drive += drive_speed_rad_s * dt
            err = angle_rad - offset - drive
            off = err > lim.slip_angle_rad or err < -lim.slip_angle_rad
            if not off:
                drive += err * (dt / lim.anchor_time_s)
            self.drive_rad = drive
            if off:
                self._count += 1
                if self._count >= lim.slip_samples:
                    self.slipping = True
                    self._count = 0
                    self._still = 0
                    self._rest = 0
                    self.slip_angle_rad = angle_rad
                    return 1
            else:
                self._count = 0
            return 0
        if drive_speed_rad_s is None:
            # Not observable (the bridge switched off while it slips, a braking current off the
            # ADC's scale): the braked or coasting drive comes to rest within tens of ms; a
            # speed carried on from before kept the estimate running for good.
            drive_speed_rad_s = 0.0
        drive += drive_speed_rad_s * dt
        self.drive_rad = drive
        rel = angle_rad - drive
        k = round(rel / self.pitch_rad)
        dev = rel - k * self.pitch_rad
        moving = velocity_rad_s - drive_speed_rad_s
        together = -lim.reseat_speed_rad_s < moving < lim.reseat_speed_rad_s and not at_stop
        # Joint and drive at rest together off the stops for long: the plunger is in a groove
        # whatever the estimate says (it drifted, or a fixture placed the joint mid-slip).
        self._rest = self._rest + 1 if together else 0
        if self._rest >= lim.reseat_timeout_samples:
            dev = 0.0
            self._still = lim.reseat_samples
        if -lim.seat_tolerance_rad < dev < lim.seat_tolerance_rad and together:
            self._still += 1
            if self._still >= lim.reseat_samples:
                self._rest = 0
                self.slipping = False
                self._still = 0
                self.offset_grooves = k
                self.drive_rad = angle_rad - k * self.pitch_rad
                return -1
        else:
            self._still = 0
        return 0
