"""Finger slots and their detection voltages: the one table both the main board and the fingers use.

Seed 3.3.2: "Different detection voltages are enabled for each finger position and used for finger
position recognition"; spec §4: values not given. **Assumption**: slot *n* reads ``0.5 V · n`` on
a 3.3 V, 10-bit ADC (0.5, 1.0, … 3.0 V for slots 1–6), each accepted within ± :data:`TOLERANCE_V`
(±0.15 V, i.e. ±46 ADC counts: room for 1 % divider resistors, reference error and noise, while
neighbouring windows stay 0.2 V apart). Below :data:`OPEN_BELOW_V` the circuit is open: no finger.

Slot numbers are the CAN catalogue's (1 left, 2 right, 3 middle, 4–6 spare); a finger takes the
slot number as its CAN node id.
"""

from __future__ import annotations

SLOT_DETECTION_V: dict[int, float] = {n: 0.5 * n for n in range(1, 7)}
"""Nominal detection voltage of each slot, V (assumption, see the module docstring)."""

TOLERANCE_V = 0.15
"""Half-width of each slot's acceptance window, V."""

OPEN_BELOW_V = 0.25
"""Below this the detection circuit is open (no finger / no slot), V."""


def slot_for_voltage(voltage_v: float) -> int | None:
    """The slot whose window holds ``voltage_v``, or None (open circuit or between windows)."""
    if voltage_v < OPEN_BELOW_V:
        return None
    for slot, nominal in SLOT_DETECTION_V.items():
        if abs(voltage_v - nominal) <= TOLERANCE_V:
            return slot
    return None
