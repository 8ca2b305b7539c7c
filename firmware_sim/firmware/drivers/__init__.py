"""Device drivers that run "on the board": they reach chips only through their bus interfaces."""

from firmware_sim.firmware.drivers.mcp2515 import (
    AcceptanceFilter,
    AcceptanceMask,
    BitTimingConfig,
    BitTimingError,
    ChipNotResponding,
    ControllerStatus,
    DriverStatistics,
    ErrorState,
    Mcp2515Driver,
    Mcp2515DriverError,
    OperatingMode,
    SpiDevice,
    compute_bit_timing,
)

__all__ = [
    "AcceptanceFilter",
    "AcceptanceMask",
    "BitTimingConfig",
    "BitTimingError",
    "ChipNotResponding",
    "ControllerStatus",
    "DriverStatistics",
    "ErrorState",
    "Mcp2515Driver",
    "Mcp2515DriverError",
    "OperatingMode",
    "SpiDevice",
    "compute_bit_timing",
]
