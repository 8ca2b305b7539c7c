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
* **Overload** (:class:`SlipDetector`): the plunger clutch slipping (seed 3.2.1). There is no
  second encoder on the drive side, so the board infers the drive's speed from its motor's voltage
  equation, ``ω_m = (V − R(T)·i)/k_e`` (the worm cannot be back-driven, so with the bridge off its
  drive is known to stand still), and compares it with the joint speed the Hall sensor gives. A
  joint running away from its drive by more than 40 °/s for 3 samples, or accelerating faster than
  the engaged drive train physically can (800 rad/s²: the drive's reflected inertia limits an
  engaged joint to a few hundred), has slipped. Once the joint has been still for 20 ms the plunger
  has re-seated; the joint's travel since the slip, rounded to whole grooves, is the new offset
  between joint and drive.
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
    slip_speed_rad_s: float = math.radians(40.0)
    slip_acceleration_rad_s2: float = 800.0
    slip_samples: int = 3
    reseat_speed_rad_s: float = math.radians(3.0)
    reseat_samples: int = 20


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
    """Overload (clutch slip) detection and re-seat tracking for one joint."""

    __slots__ = (
        "_count",
        "_last_velocity",
        "_still",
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
        self.slip_angle_rad = 0.0
        self._count = 0
        self._still = 0
        self._last_velocity = 0.0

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
        if not self.slipping:
            away = (
                drive_speed_rad_s is not None
                and abs(velocity_rad_s - drive_speed_rad_s) > lim.slip_speed_rad_s
            )
            if away or abs(accel) > lim.slip_acceleration_rad_s2:
                self._count += 1
                if self._count >= lim.slip_samples:
                    self.slipping = True
                    self._count = 0
                    self._still = 0
                    # The slip began a few samples ago, at about this angle minus its travel.
                    self.slip_angle_rad = angle_rad - velocity_rad_s * dt * lim.slip_samples
                    return 1
            else:
                self._count = 0
            return 0
        if abs(velocity_rad_s) < lim.reseat_speed_rad_s:
            self._still += 1
            if self._still >= lim.reseat_samples:
                self.slipping = False
                travel = angle_rad - self.slip_angle_rad
                self.offset_grooves += round(travel / self.pitch_rad)
                return -1
        else:
            self._still = 0
        return 0
