"""What the pico firmware sees of its board: the peripherals and the board's design values.

The firmware reaches the world only through these (architecture: "a board's firmware reaches the
world only through its peripherals"); the assembly (:mod:`firmware_sim.assembly.pico_board`)
wires them to the palm's plant.

ADC map (10-bit, spec §4; the channel order is this board's own, an assumption):

======  ==========================================
ch 0,1  motor current of palm joint 0, 1 (shunt amplifier, 1.5 V/A around 1.65 V)
ch 2…5  palm film sensors s0…s3 (1 code = 10 mN, seed 3.2.2 resolution)
ch 6,7  winding thermistor of palm joint 0, 1 (NTC divider from 3.3 V)
======  ==========================================

The Hall angle sensors are digital encoders (0.01° counts, see :mod:`firmware_sim.plant.hall`),
read as a count per joint.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from firmware_sim.peripherals.adc import Adc
from firmware_sim.peripherals.analog import CurrentSenseDesign, ThermistorDividerDesign
from firmware_sim.peripherals.gpio import GpioLine
from firmware_sim.peripherals.hbridge import HBridge

ADC_CURRENT_CHANNELS = (0, 1)
ADC_FILM_CHANNELS = (2, 3, 4, 5)
ADC_NTC_CHANNELS = (6, 7)
ADC_SCAN = ADC_CURRENT_CHANNELS + ADC_FILM_CHANNELS + ADC_NTC_CHANNELS
"""The regular sequence the firmware converts on every trigger."""

FILM_NEWTON_PER_CODE = 0.010
"""Film amplifier gain: one ADC step is 10 mN (:mod:`firmware_sim.plant.tactile`)."""
HALL_ZERO_COUNT = 18_000
"""Encoder count at a joint's zero (the sensors' factory zero)."""

EncoderRead = Callable[[], int]


@dataclass(frozen=True)
class PicoBoardDesign:
    """Design values of the board's analog front ends (the firmware uses them to convert back)."""

    current_sense: CurrentSenseDesign = field(default_factory=CurrentSenseDesign)
    thermistor: ThermistorDividerDesign = field(default_factory=ThermistorDividerDesign)
    adc_vref_v: float = 3.3
    film_newton_per_code: float = FILM_NEWTON_PER_CODE
    hall_zero_count: int = HALL_ZERO_COUNT


@dataclass
class PicoHal:
    """The peripherals of one pico board."""

    adc: Adc
    bridges: tuple[HBridge, HBridge]
    encoders: tuple[EncoderRead, EncoderRead]
    trigger: GpioLine
    design: PicoBoardDesign = field(default_factory=PicoBoardDesign)
