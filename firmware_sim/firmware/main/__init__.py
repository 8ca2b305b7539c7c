"""The main board's firmware: hot-swap manager, CAN master, host link, pico SPI master."""

from firmware_sim.firmware.main.host_watchdog import HostWatchdog, SafeBehaviour
from firmware_sim.firmware.main.hotswap import (
    FaultReason,
    HotSwapManager,
    IllegalTransition,
    SlotEvent,
    SlotHardware,
    SlotMachine,
    SlotState,
)

__all__ = [
    "FaultReason",
    "HostWatchdog",
    "HotSwapManager",
    "IllegalTransition",
    "SafeBehaviour",
    "SlotEvent",
    "SlotHardware",
    "SlotMachine",
    "SlotState",
]
