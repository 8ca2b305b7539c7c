"""What the finger firmware sees of its board: the peripherals and the board's design values.

The firmware reaches the world only through these (ARCHITECTURE: "a board's firmware reaches the
world only through its peripherals"); :mod:`firmware_sim.assembly.finger_board` wires them to the
finger's plant, its slot and the bus.

ADC map (10-bit, 3.3 V; spec §4: 2 currents and 4 tactile channels at 1 kHz; the channel order and
the slow channels are this board's own, an assumption):

=======  ===================================================================
ch 0, 1  motor current of joint 0, 1 (shunt amplifier, 1.5 V/A around 1.65 V)
ch 2…5   film sensors 0…3 (1 code = 10 mN; 0, 1 proximal module, 2, 3 distal)
ch 6, 7  winding thermistor of motor 0, 1 (NTC divider from 3.3 V)
ch 8     slot detection voltage (:mod:`firmware_sim.assembly.slots`)
ch 9     motor supply through a 1:5 divider (12 V reads 2.4 V)
ch 10    MCU temperature sensor (0.76 V at 25 °C, 2.5 mV/K, STM32-like; assumption)
=======  ===================================================================

The Hall angle sensors are digital encoders (0.01° counts, :mod:`firmware_sim.plant.hall`), each
read as a count; the MCP2515 is reached over SPI with its INT line on an EXTI interrupt input.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from firmware_sim.firmware.drivers.mcp2515 import SpiDevice
from firmware_sim.peripherals.adc import Adc
from firmware_sim.peripherals.analog import CurrentSenseDesign, ThermistorDividerDesign
from firmware_sim.peripherals.flash import EmulatedFlash
from firmware_sim.peripherals.gpio import GpioLine
from firmware_sim.peripherals.hbridge import HBridge

ADC_CURRENT = (0, 1)
ADC_FILM = (2, 3, 4, 5)
ADC_NTC = (6, 7)
ADC_SLOT = 8
ADC_SUPPLY = 9
ADC_MCU_TEMPERATURE = 10
FAST_SCAN = ADC_CURRENT + ADC_FILM
"""Converted on every trigger edge."""
SLOW_SCAN = (*ADC_NTC, ADC_SUPPLY, ADC_MCU_TEMPERATURE)
"""Converted every :data:`SLOW_DIVIDER` triggers (temperatures and supply change slowly)."""
SLOW_DIVIDER = 10

SUPPLY_DIVIDER = 5.0
MCU_SENSOR_V_AT_25C = 0.76
MCU_SENSOR_V_PER_K = 0.0025

EncoderRead = Callable[[], int]


@dataclass(frozen=True)
class FingerBoardDesign:
    """Design values of the board's analog front ends (the firmware uses them to convert back)."""

    current_sense: CurrentSenseDesign = field(default_factory=CurrentSenseDesign)
    thermistor: ThermistorDividerDesign = field(default_factory=ThermistorDividerDesign)
    adc_vref_v: float = 3.3
    nominal_supply_v: float = 12.0
    brownout_v: float = 9.0


@dataclass
class FingerHal:
    """The finger board's peripherals as its firmware sees them."""

    adc: Adc
    encoders: tuple[EncoderRead, EncoderRead]
    bridges: tuple[HBridge, HBridge]
    trigger: GpioLine
    can_spi: SpiDevice
    can_int: Callable[[], bool]
    can_int_subscribe: Callable[[Callable[[bool], None]], Callable[[], None]]
    """Attach an interrupt handler to the INT line's edges (EXTI); returns a detach function."""
    flash: EmulatedFlash
    design: FingerBoardDesign = field(default_factory=FingerBoardDesign)
