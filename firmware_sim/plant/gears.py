"""The joints' reducers: planetary + bevel (joint 0, back-drivable) and worm (joint 1,
self-locking).

Seed 3.2.1: "a worm gearbox is selected for joint 1, as it can be smaller and output greater
torque. A planetary gear reducer and a set of bevel gears are used in joint 0". Neither ratio nor
efficiency is given; the values below are assumptions chosen to meet the spec's speed and torque
figures (docs/finger.md).

Both gears expose the same two questions the joint integrator asks, in output-side units (N·m at
the joint):

* :meth:`drive_torque` — what a motor torque (already multiplied by the ratio) becomes at the
output,
  given whether the motor is driving the load (power flows out) or being driven (power flows in);
* :meth:`load_resistance` — how much output-equivalent motor torque a load torque costs to move
  against (for the worm: also to move *with*, because a self-locking worm must be driven even when
  the load overhauls it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PlanetaryBevelGear:
    """Planetary reducer followed by a bevel pair (joint 0). Back-drivable.

    ``forward_efficiency``: output power / input power when the motor drives (0.73 for a three-stage
    planetary × 0.92 for the bevel pair = 0.67, assumption). ``backward_efficiency``: motor power /
    output power when the load drives the motor: 0.51 = 2 − 1/η_f, the textbook value for a
    train whose tooth friction costs the same torque in either direction (it was 0.60 before
    issue 20). Between the forward stall torque ``N·η_f·τ_m`` and the back-drive torque
    ``N·τ_m/η_b`` (1/(η_f·η_b) = 2.9 × apart) the gear holds any load still.
    """

    planetary_ratio: float = 120.0
    bevel_ratio: float = 4.0
    forward_efficiency: float = 0.67
    backward_efficiency: float = 0.51

    self_locking = False

    @property
    def ratio(self) -> float:
        """Total reduction (motor turns per joint turn)."""
        return self.planetary_ratio * self.bevel_ratio

    def drive_torque(self, motor_torque_out_nm: float, motoring: bool) -> float:
        """Output torque from the ratio-multiplied motor torque ``N·τ_m`` (N·m).

        Motoring: ``η_f·N·τ_m``. Generating (load drives the motor): the load feels ``N·τ_m/η_b``.
        """
        if motoring:
            return motor_torque_out_nm * self.forward_efficiency
        return motor_torque_out_nm / self.backward_efficiency

    def load_resistance(self, load_along_motion_nm: float) -> float:
        """A back-drivable gear passes the load straight through: no extra resistance term."""
        return 0.0


@dataclass(frozen=True)
class WormGear:
    """Worm gear with a spur pre-stage (joint 1). Self-locking when the friction angle exceeds the
    lead.

    Efficiencies follow from the worm's lead angle λ and friction angle φ (μ = tan φ), textbook worm
    relations: driving ``η_f = tan λ / tan(λ + φ)``; an overhauling load (one that pushes in the
    direction of motion) still needs motor torque ``T·κ/N`` with ``κ = tan(φ − λ) / tan λ`` when
    φ > λ: the gear is self-locking and outside torque can never back-drive it, powered or not.
    λ = 5°, φ = 6° (μ ≈ 0.105, steel on bronze, lubricated) and a 0.9-efficient 15:1 spur stage in
    front of a single-start 50:1 worm are assumptions.
    """

    worm_ratio: float = 50.0
    pre_stage_ratio: float = 15.0
    pre_stage_efficiency: float = 0.90
    lead_angle_rad: float = math.radians(5.0)
    friction_angle_rad: float = math.radians(6.0)

    @property
    def ratio(self) -> float:
        """Total reduction (motor turns per joint turn)."""
        return self.worm_ratio * self.pre_stage_ratio

    @property
    def self_locking(self) -> bool:
        """True when φ > λ: no outside torque can turn the worm back."""
        return self.friction_angle_rad > self.lead_angle_rad

    @property
    def worm_efficiency(self) -> float:
        """η of the worm stage alone when driving: tan λ / tan(λ + φ)."""
        lam, phi = self.lead_angle_rad, self.friction_angle_rad
        return math.tan(lam) / math.tan(lam + phi)

    @property
    def forward_efficiency(self) -> float:
        """η of the whole train when the motor drives (pre-stage × worm)."""
        return self.pre_stage_efficiency * self.worm_efficiency

    @property
    def overhauling_factor(self) -> float:
        """κ = tan(φ − λ)/tan λ: motor torque (× N) needed per N·m of load that aids the motion."""
        lam, phi = self.lead_angle_rad, self.friction_angle_rad
        return math.tan(phi - lam) / math.tan(lam) / self.pre_stage_efficiency

    def drive_torque(self, motor_torque_out_nm: float, motoring: bool) -> float:
        """The worm's output torque from ``N·τ_m`` when driving (it is never back-driven)."""
        return motor_torque_out_nm * self.forward_efficiency

    def load_resistance(self, load_along_motion_nm: float) -> float:
        """Output-equivalent motor torque (≥ 0) that a load costs, given its component along the
        motion.

        Units are those of :meth:`drive_torque`'s result (motor torque after forward efficiency).
        Against the motion (negative): ``|T|``. With the motion (positive, overhauling):
        ``T·κ·η_f`` — the self-locking worm has to be pushed even then.
        """
        if load_along_motion_nm <= 0.0:
            return -load_along_motion_nm
        return load_along_motion_nm * self.overhauling_factor * self.forward_efficiency


JOINT0_GEAR = PlanetaryBevelGear()
JOINT1_GEAR = WormGear()
