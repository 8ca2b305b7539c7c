"""A graspable object in the hand: a rigid cylinder the fingers' force plates press on.

The seed's payload test grasps a 62 mm cylinder (hand-spec §1, seed 4.1); :class:`Cylinder` is
that object, held still in the hand (by a fixture or the arm: it has no dynamics of its own, so
the fingers' forces need not balance). Its axis is perpendicular to every finger's closing plane
and lies :attr:`Cylinder.offset_m` from each finger's straight line, in the finger's closing
direction — half the 97 mm gap between the middle finger and the left/right pair (hand-spec §1),
i.e. centred between the fingers of the three-finger hand with its palm bases at 0°.

Geometry, in one finger's closing plane (metres; x along the straight finger from joint 0's axis,
u towards the object; vendor robot model, hand-spec §1): joint 0 at the origin, joint 1 at
``L0·(cos q0, sin q0)`` with L0 = 55 mm; each knuckle's force plate is a straight segment of the
module's plate extent (:class:`~firmware_sim.plant.tactile.KnuckleModuleGeometry`) offset by
:attr:`Cylinder.face_offset_m` from the link's axis towards the palm side. A plate presses the
object when the circle of the cylinder's cross-section reaches into it; the penetration ``δ``
(circle radius minus the distance from the axis to the nearest point of the plate) gives a normal
force ``k·δ + c·δ̇`` (never pulling), put on the plate at that nearest point as a
:class:`~firmware_sim.plant.contact.Contact`. The films then share it (eq. 3.3) and the joints
feel it through :meth:`FingerPlant.lever_arms`, exactly as for any other contact.

:class:`CylinderContact` is the per-finger :class:`~firmware_sim.plant.contact.ContactSource`;
:meth:`Cylinder.touch_angles` gives the geometric angles at which each knuckle first reaches the
surface (what the tests compare the stopped joints with). Assumptions (not given in the seed):
the stiffness, damping, face offset and placement height below; only the force plates touch the
object (the bare link sections, 0–13 mm and 39–55 mm along the proximal knuckle, pass through
it: with the default placement neither reaches it); no friction (the force is normal to the
plate); the palm rotation bases are taken to be at 0°.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from firmware_sim.plant.contact import Contact
from firmware_sim.plant.tactile import Face

if TYPE_CHECKING:
    from firmware_sim.plant.finger import FingerPlant

OPPOSED_GAP_M = 0.097
"""Middle finger base to the left/right pair, 2 × 48.5 mm (hand-spec §1, vendor robot model)."""

OBJECT_STIFFNESS_N_PER_M = 20_000.0
"""Contact stiffness of a rigid object on a knuckle's force plate and its thin cover, N/m
(assumption: 1 mm of compression at 20 N, the module's range)."""

OBJECT_DAMPING_N_S_PER_M = 50.0
"""Contact damping, N·s/m (assumption: light, as of a thin rubber cover). The drives' reflected
inertia (0.023 kg·m² at joint 0) makes a closing impact stiff whatever its value; it only acts
while the penetration grows or shrinks."""

FACE_OFFSET_M = 0.008
"""Distance from a knuckle's joint axis line to its force plate's surface, m (assumption: a
finger about 16 mm thick with the axes in its middle)."""

DEFAULT_HEIGHT_M = 0.010
"""Height of the object's axis above the joint-0 axes along the straight finger, m (assumption:
an encompassing grasp in which the proximal plates touch near their middle and the distal
knuckles wrap round; the object is then 39 mm clear of the palm, 60.25 mm below joint 0)."""


@dataclass(frozen=True)
class Cylinder:
    """A rigid cylinder held between the fingers (see the module docstring). SI units."""

    diameter_m: float = 0.062
    height_m: float = DEFAULT_HEIGHT_M
    offset_m: float = OPPOSED_GAP_M / 2
    stiffness_n_per_m: float = OBJECT_STIFFNESS_N_PER_M
    damping_n_s_per_m: float = OBJECT_DAMPING_N_S_PER_M
    face_offset_m: float = FACE_OFFSET_M

    def __post_init__(self) -> None:
        for name in ("diameter_m", "stiffness_n_per_m", "offset_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.damping_n_s_per_m) and self.damping_n_s_per_m >= 0.0):
            raise ValueError(f"damping must be finite and ≥ 0, got {self.damping_n_s_per_m!r}")
        if not math.isfinite(self.height_m):
            raise ValueError(f"height must be finite, got {self.height_m!r}")
        if self.radius_m + self.face_offset_m >= self.offset_m:
            widest = 2 * (self.offset_m - self.face_offset_m) * 1e3
            raise ValueError(
                f"a {self.diameter_m * 1e3:.0f} mm cylinder does not fit between the straight "
                f"fingers ({2 * self.offset_m * 1e3:.0f} mm apart): at most {widest:.0f} mm"
            )

    @property
    def radius_m(self) -> float:
        """Radius, m."""
        return self.diameter_m / 2

    # -- geometry --------------------------------------------------------------------------------
    def penetration(
        self, plant: FingerPlant, module: int, q0: float, q1: float
    ) -> tuple[float, float, float]:
        """How far the object reaches into ``module``'s plate at joint angles ``q0``, ``q1`` (rad).

        :returns: ``(depth_m, position_m, normal)``: penetration (≤ 0: apart), the nearest plate
            point (m from the module's origin, strut 0) and the cosine between the push and the
            plate's normal (1 on the plate's face, less over its end).
        """
        g = plant.modules[module].geometry
        if module == 0:
            px = pu = 0.0
            theta = q0
        else:
            length = plant.params.proximal_length_m
            px, pu = length * math.cos(q0), length * math.sin(q0)
            theta = q0 + q1
        cx, cu = self.height_m - px, self.offset_m - pu
        c, s = math.cos(theta), math.sin(theta)
        along = cx * c + cu * s
        across = -cx * s + cu * c
        if across <= 0.0:  # the axis is behind the knuckle: never reached from the front
            return -math.inf, 0.0, 0.0
        lo, hi = g.plate_extent_m
        nearest = min(max(along, g.joint_to_origin_m + lo), g.joint_to_origin_m + hi)
        dx = along - nearest
        dz = max(across - self.face_offset_m, 0.0)
        dist = math.hypot(dx, dz)
        normal = dz / dist if dist > 0.0 else 1.0
        return self.radius_m - dist, nearest - g.joint_to_origin_m, normal

    def touch_angles(
        self, plant: FingerPlant, q0: float | None = None, *, steps: int = 2000
    ) -> tuple[float, float]:
        """Geometric touch angles (rad): joint 0's angle at which the proximal plate reaches the
        surface (joint 1 straight), then joint 1's at which the distal plate does with joint 0
        there (or at ``q0``, rad, when given). NaN where a knuckle cannot reach it within ±90°."""

        def first(fn: Callable[[float], float]) -> float:
            prev_q, prev_d = -math.pi / 2, -math.inf
            for k in range(steps + 1):
                q = -math.pi / 2 + math.pi * k / steps
                d = fn(q)
                if d > 0.0:
                    if not math.isfinite(prev_d):
                        return q
                    return prev_q + (q - prev_q) * (-prev_d) / (d - prev_d)
                prev_q, prev_d = q, d
            return math.nan

        touch0 = first(lambda q: self.penetration(plant, 0, q, 0.0)[0])
        at = touch0 if q0 is None else q0
        if math.isnan(at):
            return touch0, math.nan
        return touch0, first(lambda q: self.penetration(plant, 1, at, q)[0])


class CylinderContact:
    """The contact source one finger's plant gets for a :class:`Cylinder` in the hand."""

    def __init__(self, cylinder: Cylinder) -> None:
        self.cylinder = cylinder

    def contacts(self, plant: FingerPlant) -> Iterable[Contact]:
        """One contact per knuckle plate that presses the object now."""
        cyl = self.cylinder
        j0, j1 = plant.joints
        out: list[Contact] = []
        for module in (0, 1):
            depth, position, normal = cyl.penetration(plant, module, j0.angle_rad, j1.angle_rad)
            if depth <= 0.0:
                continue
            l0, l1 = plant.lever_arms(module, position)
            rate = j0.velocity_rad_s * l0 + j1.velocity_rad_s * l1
            force = (cyl.stiffness_n_per_m * depth + cyl.damping_n_s_per_m * rate) * normal
            if force > 0.0 and math.isfinite(force):
                out.append(Contact(module, position, force, Face.FRONT))
        return out
