"""Power of the hand: the palm's power module, the slots' soft-start switches and detection.

* :class:`PowerModule` — 24 V in, 12 V and 5 V rails out, with under-voltage lockout (seed 3.3.2).
* :class:`SlotPowerSwitch` — one slot's soft-start e-fuse between the 12 V rail and the finger.
* :class:`SlotConnector` — one finger position: the pogo pins, the detection divider that a finger
  closes (a voltage per slot), the finger's supply and its CAN bus switch.
"""

from firmware_sim.power.main_board_io import DetectionAdc, SlotPins
from firmware_sim.power.rails import PowerModule, Rail
from firmware_sim.power.slot_connector import SlotConnector, SlotOccupied
from firmware_sim.power.soft_start import (
    OVERCURRENT_TRIP_A,
    POWER_GOOD_FRACTION,
    SOFT_START_RAMP_S,
    SlotPowerSwitch,
)

__all__ = [
    "OVERCURRENT_TRIP_A",
    "POWER_GOOD_FRACTION",
    "SOFT_START_RAMP_S",
    "DetectionAdc",
    "PowerModule",
    "Rail",
    "SlotConnector",
    "SlotOccupied",
    "SlotPins",
    "SlotPowerSwitch",
]
