"""H-bridge motor driver fed by a timer PWM channel (one per joint motor).

The firmware writes a signed compare value in timer counts (``-period…+period``; the vendor's
``pwm_period`` default is 5000 counts, ``deadband`` 0) and enables or disables the bridge. The
model is averaged over the PWM period (tens of kHz, far above the plant's 1 kHz step): the motor
sees
``duty · V_supply``. Compare values inside the dead band give 0 V with the bridge still braking
(both low-side switches on). Disabled, or without supply, all switches are open and the motor
coasts. The supply is the finger's motor rail (12 V from the palm's power module, spec §1).
"""

from __future__ import annotations


class HBridge:
    """One full bridge. Implements the plant's ``MotorTerminals`` (``terminal_voltage_v``,
    ``driving``)."""

    def __init__(
        self, *, supply_v: float = 12.0, period_counts: int = 5000, deadband_counts: int = 0
    ) -> None:
        self.supply_v = supply_v
        self.powered = False
        self.enabled = False
        self._period = 1
        self._deadband = 0
        self._compare = 0
        self._voltage = 0.0
        self.configure(period_counts=period_counts, deadband_counts=deadband_counts)

    def configure(self, *, period_counts: int, deadband_counts: int) -> None:
        """Set the timer period and the dead band, both in counts."""
        if period_counts <= 0:
            raise ValueError(f"PWM period must be positive, got {period_counts}")
        if not 0 <= deadband_counts < period_counts:
            raise ValueError(
                f"dead band must be 0…{period_counts - 1} counts, got {deadband_counts}"
            )
        self._period = period_counts
        self._deadband = deadband_counts
        self.set_compare(self._compare)

    @property
    def period_counts(self) -> int:
        """Timer period in counts (full duty)."""
        return self._period

    @property
    def compare(self) -> int:
        """The signed compare value in use, counts."""
        return self._compare

    def set_compare(self, counts: int) -> None:
        """Set the signed duty in timer counts, clipped to ±period."""
        p = self._period
        c = -p if counts < -p else (p if counts > p else int(counts))
        self._compare = c
        self._voltage = 0.0 if -self._deadband <= c <= self._deadband else self.supply_v * c / p

    def set_duty(self, duty: float) -> None:
        """Set the duty as a fraction −1…+1 (rounded to whole counts)."""
        self.set_compare(round(duty * self._period))

    @property
    def duty(self) -> float:
        """Duty in use, −1…+1."""
        return self._compare / self._period

    @property
    def terminal_voltage_v(self) -> float:
        """Averaged motor voltage, V (0 when coasting)."""
        return self._voltage if (self.enabled and self.powered) else 0.0

    @property
    def driving(self) -> bool:
        """True while the bridge switches (enabled and supplied)."""
        return self.enabled and self.powered

    def power_off(self) -> None:
        """Supply gone: switches open, registers back to reset values."""
        self.powered = False
        self.enabled = False
        self._compare = 0
        self._voltage = 0.0
