"""Motor winding temperature and the thermistor that senses it.

A first-order thermal network per motor: ``C·dT/dt = i²·R(T) − (T − T_amb)/R_th``, integrated
exactly over each step for the step's heating power (seed 3.1.2.1: "a temperature sensor is used to
protect the motor from potential over-temperature risks inside the joint"; the seed gives no thermal
data, so R_th and C are assumptions for a 16–17 mm coreless motor in a closed aluminium knuckle:
R_th = 20 K/W, C = 1 J/K, τ = 20 s; at the 700 mA limit without derating the winding would settle
above 100 °C).

The sensor is an NTC thermistor bonded to the winding (10 kΩ at 25 °C, β = 3950 K, assumption),
read by the board through a divider into its ADC (:mod:`firmware_sim.peripherals.analog`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

ZERO_CELSIUS_K = 273.15


@dataclass(frozen=True)
class MotorThermalParams:
    """Thermal network of one motor (assumptions)."""

    thermal_resistance_k_per_w: float = 20.0
    thermal_capacitance_j_per_k: float = 1.0
    ambient_c: float = 25.0

    @property
    def time_constant_s(self) -> float:
        """R_th·C in s."""
        return self.thermal_resistance_k_per_w * self.thermal_capacitance_j_per_k


JOINT0_THERMAL = MotorThermalParams(
    thermal_resistance_k_per_w=20.0, thermal_capacitance_j_per_k=1.0
)
JOINT1_THERMAL = MotorThermalParams(
    thermal_resistance_k_per_w=24.0, thermal_capacitance_j_per_k=0.8
)


class MotorThermal:
    """Winding temperature state, in °C."""

    __slots__ = ("_alpha", "_dt", "ambient_c", "extra_heat_w", "params", "temperature_c")

    def __init__(self, params: MotorThermalParams) -> None:
        self.params = params
        self.ambient_c = params.ambient_c
        self.temperature_c = params.ambient_c
        self.extra_heat_w = 0.0
        self._dt = -1.0
        self._alpha = 0.0

    def step(self, dt: float, power_w: float) -> float:
        """Advance by ``dt`` with ``power_w`` of copper loss (plus any injected heat); returns
        °C."""
        if dt != self._dt:
            self._alpha = 1.0 - math.exp(-dt / self.params.time_constant_s)
            self._dt = dt
        t_ss = (
            self.ambient_c + (power_w + self.extra_heat_w) * self.params.thermal_resistance_k_per_w
        )
        self.temperature_c += (t_ss - self.temperature_c) * self._alpha
        return self.temperature_c


@dataclass(frozen=True)
class NtcThermistor:
    """NTC thermistor, β model: ``R(T) = R25·exp(β·(1/T − 1/T25))`` (T in K). Values are
    assumptions."""

    r25_ohm: float = 10_000.0
    beta_k: float = 3950.0

    def resistance(self, temperature_c: float) -> float:
        """Resistance in Ω at ``temperature_c``."""
        t = temperature_c + ZERO_CELSIUS_K
        return self.r25_ohm * math.exp(self.beta_k * (1.0 / t - 1.0 / (25.0 + ZERO_CELSIUS_K)))

    def temperature(self, resistance_ohm: float) -> float:
        """Inverse of :meth:`resistance`: °C from Ω (what the firmware computes)."""
        inv_t = (
            1.0 / (25.0 + ZERO_CELSIUS_K) + math.log(resistance_ohm / self.r25_ohm) / self.beta_k
        )
        return 1.0 / inv_t - ZERO_CELSIUS_K
