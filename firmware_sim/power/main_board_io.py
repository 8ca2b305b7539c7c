"""The main board's view of a slot: its detection ADC channel and the slot's switch pins.

:class:`DetectionAdc` is the main board MCU's ADC as the hot-swap firmware sees it (10-bit codes of
a 3.3 V reference, with input noise); :class:`SlotPins` wires one :class:`SlotConnector` and its
:class:`SlotPowerSwitch` to the firmware's :class:`~firmware_sim.firmware.main.hotswap.SlotHardware`
interface. The firmware never touches the analog models directly.
"""

from __future__ import annotations

import numpy as np

from firmware_sim.power.slot_connector import SlotConnector

ADC_BITS = 10
"""Resolution of the main board's ADC. Assumption: the seed gives 10 bit for the finger boards'
ADCs (seed 3.3.2); the main board's MCU is taken to be the same kind."""

ADC_VREF_V = 3.3
"""ADC reference voltage (and top of the detection divider). Assumption (a 3.3 V MCU)."""

_NOISE_BLOCK = 1024

ADC_NOISE_V = 0.003
"""RMS input noise of a detection reading, in V (about one LSB). Assumption."""


class DetectionAdc:
    """A 10-bit SAR ADC channel set: volts in, codes out (with seeded Gaussian noise).

    :param rng: noise source (``clock.child_rng("main-adc")``).
    """

    def __init__(
        self,
        rng: np.random.Generator,
        *,
        bits: int = ADC_BITS,
        vref_v: float = ADC_VREF_V,
        noise_v: float = ADC_NOISE_V,
    ) -> None:
        self._rng = rng
        self._normals: list[float] = []
        self._next = 0
        self.bits = bits
        self.vref_v = vref_v
        self.noise_v = noise_v
        self.full_scale = (1 << bits) - 1

    def convert(self, volts: float) -> int:
        """One conversion of ``volts`` → code 0…full scale (clipped; noise added)."""
        if self.noise_v > 0:
            # Standard normals are drawn from the generator in blocks (one numpy call per 1024
            # readings instead of one per reading, three readings a millisecond): the values are
            # exactly those of one ``normal(0, noise_v)`` call per reading.
            i = self._next
            if i >= len(self._normals):
                self._normals = self._rng.standard_normal(_NOISE_BLOCK).tolist()
                i = 0
            self._next = i + 1
            volts += self.noise_v * self._normals[i]
        code = round(volts / self.vref_v * self.full_scale)
        full = self.full_scale
        return full if code > full else (0 if code < 0 else code)

    def to_volts(self, code: int) -> float:
        """What the firmware's driver makes of a code, in V."""
        return code * self.vref_v / self.full_scale


class SlotPins:
    """One slot's detection input and switch pins, as :class:`SlotHardware` for the firmware."""

    def __init__(self, connector: SlotConnector, adc: DetectionAdc) -> None:
        self.connector = connector
        self.adc = adc
        self.last_code = 0

    def read_detection_v(self) -> float:
        """Convert the detection input and return the reading in V."""
        self.last_code = self.adc.convert(self.connector.detection_voltage)
        return self.adc.to_volts(self.last_code)

    def set_power_enable(self, on: bool) -> None:
        """The switch's EN pin."""
        if on:
            self.connector.switch.enable()
        else:
            self.connector.switch.disable()

    def power_good(self) -> bool:
        """The switch's PG pin."""
        return self.connector.switch.power_good

    def power_fault(self) -> bool:
        """The switch's FLT pin."""
        return self.connector.switch.fault

    def set_comm_enable(self, on: bool) -> None:
        """The slot's CAN bus switch."""
        self.connector.comm_enabled = on
