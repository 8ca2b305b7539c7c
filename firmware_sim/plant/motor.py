"""Brushed DC motors of the finger joints.

The electrical equation ``V = R·i + L·di/dt + k_e·ω`` is integrated *exactly* over a step with the
speed held (the electrical time constant L/R of these motors is about 40 µs, far below the 1 ms
step, so an explicit Euler update would need 10 µs steps). Torque ``τ = k_t·i``; SI units throughout
(V, A, Ω, H, N·m/A, kg·m², rad/s).

The seed gives no motor data (ch. 3.2.1 only says the joint 0 motor gives more than twice joint 1's
output torque). The two motors below are assumptions: 12 V coreless motors of the 16–17 mm class,
sized so that the finger meets the spec's figures (≈70 °/s, ≈25 N at the fingertip, joint 0 above
twice joint 1's torque, at the vendor's current limits of 700 mA and 400 mA); see docs/finger.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

COPPER_TEMPERATURE_COEFFICIENT = 0.00393
"""1/K, resistance rise of copper windings (textbook value)."""


@dataclass(frozen=True)
class DcMotorParams:
    """Parameters of one brushed DC motor (all assumptions unless stated).

    ``resistance_ohm`` is the terminal resistance at ``reference_temperature_c``; it rises with the
    winding temperature at :data:`COPPER_TEMPERATURE_COEFFICIENT`. ``torque_constant_nm_per_a`` is
    also the back-EMF constant in V·s/rad (SI). ``coulomb_friction_nm`` and
    ``viscous_friction_nm_s`` are referred to the motor shaft and lump brush, bearing and gear
    no-load losses.
    """

    name: str
    resistance_ohm: float
    inductance_h: float
    torque_constant_nm_per_a: float
    rotor_inertia_kgm2: float
    coulomb_friction_nm: float
    viscous_friction_nm_s: float
    rated_voltage_v: float = 12.0
    reference_temperature_c: float = 20.0

    @property
    def electrical_time_constant_s(self) -> float:
        """L/R in s."""
        return self.inductance_h / self.resistance_ohm

    @property
    def mechanical_time_constant_s(self) -> float:
        """J·R/k² in s (unloaded rotor)."""
        k = self.torque_constant_nm_per_a
        return self.rotor_inertia_kgm2 * self.resistance_ohm / (k * k)

    @property
    def no_load_speed_rad_s(self) -> float:
        """Speed at rated voltage with friction, in rad/s (approximately)."""
        k = self.torque_constant_nm_per_a
        i0 = self.coulomb_friction_nm / k
        return (self.rated_voltage_v - i0 * self.resistance_ohm) / k

    def resistance_at(self, temperature_c: float) -> float:
        """Winding resistance in Ω at ``temperature_c``."""
        return self.resistance_ohm * (
            1.0 + COPPER_TEMPERATURE_COEFFICIENT * (temperature_c - self.reference_temperature_c)
        )


JOINT0_MOTOR = DcMotorParams(
    name="joint 0 motor (assumed 17 mm coreless, 12 V)",
    resistance_ohm=6.0,
    inductance_h=250e-6,
    torque_constant_nm_per_a=0.0125,
    rotor_inertia_kgm2=1.0e-7,
    coulomb_friction_nm=0.3e-3,
    viscous_friction_nm_s=1.0e-7,
)
"""Joint 0 motor: with the 480:1 planetary+bevel train it gives 2.8 N·m at 700 mA (assumption)."""

JOINT1_MOTOR = DcMotorParams(
    name="joint 1 motor (assumed 16 mm coreless, 12 V)",
    resistance_ohm=7.5,
    inductance_h=300e-6,
    torque_constant_nm_per_a=0.011,
    rotor_inertia_kgm2=6.0e-8,
    coulomb_friction_nm=0.25e-3,
    viscous_friction_nm_s=1.0e-7,
)
"""Joint 1 motor: with the 750:1 worm train it gives 1.26 N·m at 400 mA (assumption)."""


class DcMotor:
    """The electrical state of one motor: winding current in A.

    :meth:`step_current` advances the current exactly over ``dt`` for a held terminal voltage and
    speed; :meth:`average_current_coefficients` gives the step-averaged current as an affine
    function of the *new* speed, which lets the joint integrate the back-EMF damping implicitly.
    """

    __slots__ = ("_dt", "_f_avg", "_f_end", "current_a", "params")

    def __init__(self, params: DcMotorParams) -> None:
        self.params = params
        self.current_a = 0.0
        self._dt = -1.0
        self._f_end = 0.0
        self._f_avg = 0.0

    def _factors(self, dt: float) -> None:
        tau = self.params.electrical_time_constant_s
        self._f_end = math.exp(-dt / tau)
        self._f_avg = tau / dt * (1.0 - self._f_end)
        self._dt = dt

    def average_current_coefficients(
        self, dt: float, voltage_v: float, resistance_ohm: float, driven: bool
    ) -> tuple[float, float]:
        """``(a, b)`` such that the current averaged over the step is ``a − b·ω_new`` (A, A·s/rad).

        ``driven`` False means the bridge is off (coast): no current can flow below the supply.
        """
        if not driven:
            return 0.0, 0.0
        if dt != self._dt:
            self._factors(dt)
        f = self._f_avg
        g = (1.0 - f) / resistance_ohm
        return g * voltage_v + f * self.current_a, g * self.params.torque_constant_nm_per_a

    def step_current(
        self, dt: float, voltage_v: float, resistance_ohm: float, speed_rad_s: float, driven: bool
    ) -> float:
        """Advance the current to the end of the step; returns the new current in A."""
        if not driven:
            self.current_a = 0.0
            return 0.0
        if dt != self._dt:
            self._factors(dt)
        i_ss = (voltage_v - self.params.torque_constant_nm_per_a * speed_rad_s) / resistance_ohm
        self.current_a = i_ss + (self.current_a - i_ss) * self._f_end
        return self.current_a
