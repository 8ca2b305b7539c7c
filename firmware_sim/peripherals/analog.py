"""Analog front ends between the plant's sensors and the board's ADC inputs.

* :class:`CurrentSenseAmplifier` — low-side shunt and difference amplifier with a mid-rail bias,
  so both directions of motor current read (spec §4 "2 motor currents"; values are assumptions:
  0.1 Ω shunt, gain 15, bias 1.65 V → 1.5 V/A, ±1.1 A span, 2.15 mA per ADC step).
* :class:`ThermistorDivider` — the motor's NTC against a fixed resistor from the 3.3 V rail.

Each returns volts for the ADC; the firmware converts back with :meth:`to_amps` /
:meth:`to_celsius` style inverses written in its own code (these classes hold the board's design
values, which the firmware also knows).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from firmware_sim.plant.noise import GaussianNoise
from firmware_sim.plant.thermal import NtcThermistor


@dataclass(frozen=True)
class CurrentSenseDesign:
    """Shunt amplifier design values (assumptions)."""

    shunt_ohm: float = 0.1
    gain: float = 15.0
    bias_v: float = 1.65
    noise_sigma_a: float = 0.0015

    @property
    def volts_per_amp(self) -> float:
        """Amplifier output per ampere of motor current."""
        return self.shunt_ohm * self.gain


class CurrentSenseAmplifier:
    """Motor current (A, from ``current_a``) → amplifier output volts."""

    def __init__(
        self, current_a: Callable[[], float], design: CurrentSenseDesign, seed: int, name: str
    ) -> None:
        self.design = design
        self._current = current_a
        self._noise = GaussianNoise(design.noise_sigma_a, seed, name)
        self._k = design.volts_per_amp
        self._bias = design.bias_v

    def __call__(self) -> float:
        """Output voltage now (ADC samples synchronised to the PWM centre see the mean current)."""
        return self._bias + (self._current() + self._noise.sample()) * self._k


@dataclass(frozen=True)
class ThermistorDividerDesign:
    """NTC at the bottom of a divider from ``supply_v`` through ``top_ohm`` (assumptions)."""

    supply_v: float = 3.3
    top_ohm: float = 10_000.0
    ntc: NtcThermistor = field(default_factory=NtcThermistor)


class ThermistorDivider:
    """Winding temperature (°C, from ``temperature_c``) → divider output volts."""

    def __init__(self, temperature_c: Callable[[], float], design: ThermistorDividerDesign) -> None:
        self.design = design
        self._temperature = temperature_c

    def __call__(self) -> float:
        """Divider output in V."""
        d = self.design
        r = d.ntc.resistance(self._temperature())
        return d.supply_v * r / (r + d.top_ohm)
