"""Contacts on the finger: what tests (and, later, an object model) press on the tactile modules.

A :class:`Contact` is a force normal to a knuckle's face at a point of its module's plate. Its
effect
is twofold: the module's struts share it (the film sensors see it), and it loads the joints through
its lever arms (the joints feel it). Sources of contacts implement :class:`ContactSource` and are
asked for their contacts every plant step; :class:`SpringObstacle` is the simplest such object: a
compliant surface that the finger presses into.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from firmware_sim.plant.tactile import Face

if TYPE_CHECKING:
    from firmware_sim.plant.finger import FingerPlant


@dataclass(frozen=True)
class Contact:
    """``force_n`` (N, ≥ 0) pressing on ``face`` of module ``module`` at ``position_m`` (m from
    strut 0)."""

    module: int
    position_m: float
    force_n: float
    face: Face = Face.FRONT


class ContactSource(Protocol):
    """Anything that produces contacts from the finger's state (an obstacle, a grasped object)."""

    def contacts(self, plant: FingerPlant) -> Iterable[Contact]:
        """The contacts acting now."""
        ...


class SpringObstacle:
    """A fixed compliant surface touching one module at one point.

    It touches when the joints reach ``touch_angles_rad`` and pushes back with
    ``stiffness_n_per_m × penetration`` (+ damping on the penetration rate), where the penetration
    is
    the contact point's travel into the surface: Σ_j (q_j − q_j,touch)·lever_j for a front-face
    contact (flexion moves into it), the opposite for a back-face one. Stiffness 5 kN/m (a rubber
    pad
    on a rigid object) is a default assumption.
    """

    def __init__(
        self,
        module: int,
        position_m: float,
        *,
        touch_angles_rad: tuple[float, float],
        stiffness_n_per_m: float = 5000.0,
        damping_n_s_per_m: float = 5.0,
        face: Face = Face.FRONT,
    ) -> None:
        self.module = module
        self.position_m = position_m
        self.touch_angles_rad = touch_angles_rad
        self.stiffness_n_per_m = stiffness_n_per_m
        self.damping_n_s_per_m = damping_n_s_per_m
        self.face = face

    def contacts(self, plant: FingerPlant) -> Iterable[Contact]:
        """One contact while the surface is pressed, none otherwise."""
        l0, l1 = plant.lever_arms(self.module, self.position_m)
        j0, j1 = plant.joints
        sign = 1.0 if self.face is Face.FRONT else -1.0
        depth = sign * (
            (j0.angle_rad - self.touch_angles_rad[0]) * l0
            + (j1.angle_rad - self.touch_angles_rad[1]) * l1
        )
        if depth <= 0.0:
            return ()
        rate = sign * (j0.velocity_rad_s * l0 + j1.velocity_rad_s * l1)
        force = self.stiffness_n_per_m * depth + self.damping_n_s_per_m * rate
        if force <= 0.0 or math.isnan(force):
            return ()
        return (Contact(self.module, self.position_m, force, self.face),)
