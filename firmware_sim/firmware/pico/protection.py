"""Motor protection of the pico board: over-current and over-temperature trips per palm joint.

Checked once per 1 kHz sample on the firmware's own measurements (the shunt current and the
winding thermistor through the ADC). A trip switches that joint's bridge off (the base coasts,
as a back-drivable spur train does) and latches a fault bit until the main board clears it
(and, for heat, until the winding has cooled below the reset level). The other joint keeps
working.

Thresholds are assumptions (the seed only says a temperature sensor "protects the motor from
potential over-temperature risks inside the joint", seed 3.1.2.1):

* over-current: the filtered current above 1.5 × the joint's current limit for 20 consecutive
  samples (20 ms: longer than a commutation or PWM transient, shorter than the motor's thermal
  time constant); the current loop normally holds the current at the limit, so this catches a
  driver or loop failure, or a short;
* over-temperature: winding above 85 °C trips; a clear is accepted below 70 °C.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class JointFault(enum.IntFlag):
    """Latched protection faults of one palm joint."""

    NONE = 0
    OVER_CURRENT = 1 << 0
    OVER_TEMPERATURE = 1 << 1


_OVER_CURRENT = int(JointFault.OVER_CURRENT)
_OVER_TEMPERATURE = int(JointFault.OVER_TEMPERATURE)


@dataclass(frozen=True)
class ProtectionLimits:
    """Trip thresholds of one joint (assumptions, see the module docstring)."""

    over_current_factor: float = 1.5
    over_current_samples: int = 20
    over_temperature_c: float = 85.0
    temperature_reset_c: float = 70.0


class JointProtection:
    """The trip logic of one joint."""

    __slots__ = ("_count", "faults", "limits", "trips")

    def __init__(self, limits: ProtectionLimits | None = None) -> None:
        self.limits = limits or ProtectionLimits()
        self.faults = JointFault.NONE
        self.trips = 0
        self._count = 0

    def check(self, current_a: float, current_limit_a: float, temperature_c: float) -> JointFault:
        """One sample: returns the faults that are newly latched (NONE if nothing tripped)."""
        # Runs every millisecond: the flags are combined as plain ints (an IntFlag operation costs
        # about a microsecond) and wrapped in a JointFault only when something trips.
        lim = self.limits
        new = 0
        faults = int(self.faults)
        if abs(current_a) > lim.over_current_factor * current_limit_a:
            self._count += 1
            if self._count >= lim.over_current_samples and not faults & _OVER_CURRENT:
                new = _OVER_CURRENT
        else:
            self._count = 0
        if temperature_c > lim.over_temperature_c and not faults & _OVER_TEMPERATURE:
            new |= _OVER_TEMPERATURE
        if new:
            self.faults = JointFault(faults | new)
            self.trips += 1
            return JointFault(new)
        return JointFault.NONE

    def clear(self, temperature_c: float) -> JointFault:
        """Clear what may be cleared now; returns the faults that stay latched."""
        keep = JointFault.NONE
        if (
            self.faults & JointFault.OVER_TEMPERATURE
            and temperature_c >= self.limits.temperature_reset_c
        ):
            keep |= JointFault.OVER_TEMPERATURE
        self.faults = keep
        self._count = 0
        return keep
