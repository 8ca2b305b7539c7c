"""Chip models with the interface real firmware sees (registers behind a bus, pins).

| model | what firmware sees |
| --- | --- |
| :class:`Mcp2515` | the CAN controller: registers behind its SPI instruction set, the INT pin |
| :class:`Adc` | a 10-bit multiplexed ADC (angles, shunt currents, film sensors, slot detection) |
| :class:`HBridge` | PWM duty and direction into a motor's terminals |
| :class:`GpioLine`, :class:`TriggerGenerator` | digital lines; the hardware trigger |
| :class:`EmulatedFlash`, :class:`FlashRecordStore` | NOR flash and power-loss-safe A/B records |
| :class:`CurrentSenseAmplifier`, :class:`ThermistorDivider` | the analogue front ends |
"""

from firmware_sim.peripherals.adc import Adc, PeripheralUnpowered
from firmware_sim.peripherals.analog import (
    CurrentSenseAmplifier,
    CurrentSenseDesign,
    ThermistorDivider,
    ThermistorDividerDesign,
)
from firmware_sim.peripherals.flash import (
    EmulatedFlash,
    FlashError,
    FlashPowerLoss,
    FlashRecordStore,
)
from firmware_sim.peripherals.gpio import GpioLine, TriggerGenerator
from firmware_sim.peripherals.hbridge import HBridge
from firmware_sim.peripherals.mcp2515 import Mcp2515

__all__ = [
    "Adc",
    "CurrentSenseAmplifier",
    "CurrentSenseDesign",
    "EmulatedFlash",
    "FlashError",
    "FlashPowerLoss",
    "FlashRecordStore",
    "GpioLine",
    "HBridge",
    "Mcp2515",
    "PeripheralUnpowered",
    "ThermistorDivider",
    "ThermistorDividerDesign",
    "TriggerGenerator",
]
