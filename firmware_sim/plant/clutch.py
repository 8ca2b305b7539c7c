"""The spring-plunger overload clutch between each joint and its drive (seed 3.2.1, eq. 3.2).

A spring plunger on the drive side sits in one of ``groove_count`` V-grooves of a coupling ring on
the joint side. It transmits torque up to ``T_max = F_T·r_c = F_p·r_c / sin θ`` (eq. 3.2), with F_p
the plunger's spring force, r_c the coupling radius and θ half the groove angle. Above T_max the
plunger is pushed out of its groove and the joint runs free of the drive; while it rides over the
ring it drags with ``μ·F_p·r_c``. When the torque falls below T_max it drops into the nearest
groove,
which may be one or more grooves from where it started: the joint then sits ``k·pitch`` away from
the drive. Breaking away takes the excess torque for a short while (the plunger climbs the groove's
flank): see :attr:`PlungerClutchParams.breakaway_impulse_s`.

The seed gives the formula but no F_p, r_c, θ or groove count: the values are assumptions, chosen
from what a grasp at the current limits puts on each coupling (the clutch must not slip in normal
use) and, for the back-drivable joint 0, what its drive holds before it is back-driven (an outside
torque must slip the clutch, not turn the gear back):

* joint 1 (self-locking worm): a current-mode close at 400 mA onto the 62 mm cylinder leaves
  1.6–1.7 N·m on the coupling (the 1.26 N·m stall torque plus the impact, which the worm then
  holds); T_max = 2.1 N·m (1.25 × that, 1.67 × the stall torque);
* joint 0 (planetary + bevel): the same close at 700/400 mA leaves 6.0–6.2 N·m on joint 0: its
  own push (up to its 2.72 N·m stall torque) plus the distal knuckle's reaction about joint 0
  (2.3 × joint 1's torque with this object), which the gear's static band holds; the drive is
  back-driven at N·(k_t·i + τ_c)/η_b = 8.5 N·m at 700 mA. T_max = 7.4 N·m lies between (1.2 × the
  grasp, 0.87 × the back-drive torque).

(Before issue 20 they were 3.86 and 1.75 N·m, 1.4 × the stall torques: a grasp at the current
limits slipped joint 0's clutch about 65 times a second.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PlungerClutchParams:
    """Spring plunger clutch geometry (assumptions; formula from seed eq. 3.2)."""

    plunger_force_n: float
    coupling_radius_m: float
    groove_half_angle_rad: float
    groove_count: int = 24
    land_friction_coefficient: float = 0.15
    breakaway_impulse_s: float = 0.002
    """The plunger has to climb its groove's flank before the joint is free: the torque in excess
    of T_max, integrated over time, must reach ``breakaway_impulse_s × T_max`` (2 ms at twice T_max;
    assumption). A millisecond spike, such as a motor hitting a hard stop, does not slip the clutch;
    a sustained overload does, within a few ms."""

    @property
    def max_torque_nm(self) -> float:
        """T_max = F_p·r_c / sin θ (seed eq. 3.2), in N·m."""
        return self.plunger_force_n * self.coupling_radius_m / math.sin(self.groove_half_angle_rad)

    @property
    def groove_pitch_rad(self) -> float:
        """Angle between neighbouring grooves, in rad."""
        return 2.0 * math.pi / self.groove_count

    @property
    def slip_drag_nm(self) -> float:
        """Drag while the plunger rides over the ring: μ·F_p·r_c, in N·m."""
        return self.land_friction_coefficient * self.plunger_force_n * self.coupling_radius_m


JOINT0_CLUTCH = PlungerClutchParams(
    plunger_force_n=230.0, coupling_radius_m=0.011, groove_half_angle_rad=math.radians(20.0)
)
"""T_max ≈ 7.40 N·m (assumed 230 N heavy spring plunger at r_c = 11 mm, θ = 20°)."""

JOINT1_CLUTCH = PlungerClutchParams(
    plunger_force_n=90.0, coupling_radius_m=0.008, groove_half_angle_rad=math.radians(20.0)
)
"""T_max ≈ 2.11 N·m (assumed 90 N spring plunger at r_c = 8 mm, θ = 20°)."""


class PlungerClutch:
    """State of one clutch: engaged or slipping, and the groove offset between drive and joint.

    ``offset_grooves`` counts grooves (positive: the joint sits ahead of the drive in +q); the joint
    angle is ``drive_angle + offset_grooves·pitch`` whenever the clutch is engaged.
    """

    __slots__ = ("engaged", "offset_grooves", "params", "slip_count")

    def __init__(self, params: PlungerClutchParams) -> None:
        self.params = params
        self.engaged = True
        self.offset_grooves = 0
        self.slip_count = 0

    @property
    def offset_rad(self) -> float:
        """Angle between joint and drive, in rad (a multiple of the groove pitch)."""
        return self.offset_grooves * self.params.groove_pitch_rad

    def release(self) -> None:
        """The plunger leaves its groove."""
        if self.engaged:
            self.engaged = False
            self.slip_count += 1

    def seat(self, relative_angle_rad: float) -> float:
        """Drop into the groove nearest to ``joint − drive`` and return that groove's exact
        angle."""
        pitch = self.params.groove_pitch_rad
        self.offset_grooves = round(relative_angle_rad / pitch)
        self.engaged = True
        return self.offset_grooves * pitch
