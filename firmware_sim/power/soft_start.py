"""The per-slot supply switch with soft start and over-current trip (seed 3.3.2).

The seed: when a finger is detected the main board "starts and gradually increases the finger
supply voltage, and then starts communication". The parts are not given. The model is a hot-swap
load switch (e-fuse) between the 12 V rail and the slot's pogo pins, with a controlled output slew:

* ``enable(now)`` starts a linear ramp from 0 V to the rail voltage over :data:`SOFT_START_RAMP_S`;
* ``power_good`` (the switch's PG pin) goes high once the output reaches
  :data:`POWER_GOOD_FRACTION` of the rail;
* ``disable()`` cuts the output at once (the output discharge is assumed to take much less than a
  1 ms main-board tick);
* a load current above :data:`OVERCURRENT_TRIP_A` for :data:`OVERCURRENT_TRIP_DELAY_S` (or above
  three times it, at once) latches the switch off and raises its fault pin (``fault``) until it
  is disabled and enabled again;
* a brown-out of the rail drops the output and restarts the ramp when the rail returns.

Time is read from the clock (``now`` in s), so the ramp is exact whatever the tick rate of whoever
samples it.
"""

from __future__ import annotations

from collections.abc import Callable

from firmware_sim.power.rails import Rail
from firmware_sim.runtime.clock import Clock

SOFT_START_RAMP_S = 0.010
"""0 → 12 V ramp time of the slot supply (1.2 V/ms). Assumption: the seed gives none; 10 ms is a
usual dV/dt setting of a 12 V hot-swap controller for a module with some 100 µF of input
capacitance (inrush C·dV/dt ≈ 0.12 A)."""

POWER_GOOD_FRACTION = 0.9
"""Share of the rail voltage at which the switch reports power good. Assumption (typical PG
threshold)."""

OVERCURRENT_TRIP_A = 1.5
"""Load current above which the switch latches off. Assumption: one finger draws at most about
1.1 A (0.7 A + 0.4 A motor limits, hand-spec §2, plus logic); 1.5 A leaves margin and keeps a
shorted finger within the 2 A input budget of hand-spec §1."""


OVERCURRENT_TRIP_DELAY_S = 0.005
"""An over-current must last this long to trip the switch (the e-fuse's circuit-breaker timer);
above :data:`SHORT_CIRCUIT_FACTOR` × the trip level it trips at once. Assumption: motor start and
stall transients of a few ms are normal and must not cut a finger."""

SHORT_CIRCUIT_FACTOR = 3.0
"""Load current, as a multiple of the trip level, that trips the switch without delay."""


class SlotPowerSwitch:
    """The soft-start supply switch of one finger slot.

    :param rail: the rail it switches (the palm's 12 V rail).
    :param clock: time source (``clock.now`` in s).
    :param ramp_s: 0 → rail ramp time in s (default :data:`SOFT_START_RAMP_S`); 0 switches hard.
    :param trip_a: over-current trip level in A (default :data:`OVERCURRENT_TRIP_A`).
    """

    def __init__(
        self,
        rail: Rail,
        clock: Clock,
        *,
        ramp_s: float = SOFT_START_RAMP_S,
        trip_a: float = OVERCURRENT_TRIP_A,
    ) -> None:
        if ramp_s < 0:
            raise ValueError(f"soft-start ramp time must be >= 0 s, got {ramp_s}")
        self.rail = rail
        self._clock = clock
        self.ramp_s = ramp_s
        self.trip_a = trip_a
        self._enabled = False
        self._ramp_start: float | None = None
        self._tripped = False
        self._over_since: float | None = None
        self._load: Callable[[], float] = lambda: 0.0
        self.enable_count = 0
        """How often the switch has been enabled (each one is a soft start)."""

    # ---- control pins (driven by the main board firmware) ----

    @property
    def enabled(self) -> bool:
        """The EN pin as last driven."""
        return self._enabled

    def enable(self) -> None:
        """Drive EN high: start the soft-start ramp (no effect if already enabled)."""
        if self._enabled:
            return
        self._enabled = True
        self._tripped = False
        self._ramp_start = self._clock.now
        self.enable_count += 1

    def disable(self) -> None:
        """Drive EN low: the output drops to 0 V and a latched fault clears."""
        self._enabled = False
        self._ramp_start = None
        self._tripped = False

    # ---- status pins ----

    @property
    def fault(self) -> bool:
        """The FLT pin: True after an over-current trip, until EN is cycled."""
        self._check_trip()
        return self._tripped

    @property
    def power_good(self) -> bool:
        """The PG pin: the output is within :data:`POWER_GOOD_FRACTION` of the rail."""
        v = self.output_voltage
        return v > 0 and v >= POWER_GOOD_FRACTION * self.rail.nominal_v

    # ---- the analog side ----

    def set_load(self, current_a: Callable[[], float]) -> None:
        """The load's current draw in A (called while the output is up)."""
        self._load = current_a

    @property
    def output_voltage(self) -> float:
        """The slot supply in V at ``clock.now``."""
        if not self._enabled or self._tripped:
            return 0.0
        if not self.rail.up:
            # The controller restarts its ramp once the rail is back.
            self._ramp_start = None
            return 0.0
        now = self._clock.now
        if self._ramp_start is None:
            self._ramp_start = now
        elapsed = now - self._ramp_start
        if elapsed >= self.ramp_s:
            return self.rail.voltage
        fraction = elapsed / self.ramp_s
        return self.rail.voltage * min(1.0, max(0.0, fraction))

    @property
    def output_current_a(self) -> float:
        """The current in A through the switch (0.0 while the output is off)."""
        if self.output_voltage <= 0:
            return 0.0
        return max(0.0, self._load())

    def _check_trip(self) -> None:
        if not self._enabled or self._tripped or self.output_voltage <= 0:
            self._over_since = None
            return
        load = self._load()
        if load <= self.trip_a:
            self._over_since = None
            return
        now = self._clock.now
        if self._over_since is None:
            self._over_since = now
        if load > SHORT_CIRCUIT_FACTOR * self.trip_a or (
            now - self._over_since >= OVERCURRENT_TRIP_DELAY_S - 1e-9
        ):
            self._tripped = True

    def __repr__(self) -> str:
        return (
            f"<SlotPowerSwitch {'on' if self._enabled else 'off'} {self.output_voltage:.2f} V"
            f"{' FAULT' if self._tripped else ''}>"
        )
