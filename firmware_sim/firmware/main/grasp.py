"""Parallel grasps on the main board: which fingers take part, palm angles, joint targets.

The vendor's parallel grasp (``hand_paralle_grasp_distance`` / ``_current``, postures 0 three
fingers, 1 two fingers, 2 two fingers opposite; hand-spec §5) is a main-board macro: it turns the
palm bases to the posture and closes the fingers that take part. The vendor does not publish its
geometry; this module's model, from the robot model's figures (hand-spec §1), is:

* finger bases: left and right at y = −48.5 mm, z = ±40 mm, middle at y = +48.5 mm, so the
  middle faces the left/right pair across :data:`OPPOSED_GAP_MM` = 97 mm, and left faces right
  across :data:`SIDE_GAP_MM` = 80 mm when both palm bases turn them towards each other;
* a parallel grasp keeps the distal knuckle parallel to the grasp plane (q1 = −q0), so each
  closing finger's pad moves in by L0·sin q0 with L0 = 55 mm (joint 0 to joint 1), and two facing
  fingers close a gap G to ``d = G − 2·L0·sin q0``. G − 2·L0 … G + 2·L0 is the reachable range
  (with 97 mm: −13 … 207 mm, which matches the vendor's 200 mm limit).

Postures (palm joint 0 turns the left finger, joint 1 the right; angles: assumptions, the vendor
gives none):

====================  ===============  ==========================================
posture               palm (j0, j1)    fingers that close
====================  ===============  ==========================================
THREE_FINGERS (0)     (0°, 0°)         left, right against middle (3F only)
TWO_FINGERS (1)       (+90°, −90°)     left against right
TWO_OPPOSITE (2)      (0°, −90°)       left against middle; right turned away (3F only)
====================  ===============  ==========================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol.host import Posture

LEFT, RIGHT, MIDDLE = 1, 2, 3
L0_MM = 55.0
"""Joint 0 to joint 1 (hand-spec §1, vendor robot model)."""
OPPOSED_GAP_MM = 97.0
"""Middle finger base to the left/right pair (2 × 48.5 mm, hand-spec §1)."""
SIDE_GAP_MM = 80.0
"""Left to right finger base (2 × 40 mm, hand-spec §1)."""


class GraspNotPossible(ValueError):
    """The posture or distance cannot be reached by this hand (message says why)."""


@dataclass(frozen=True)
class PostureDef:
    """A posture: palm angles, the closing fingers and the gap they close."""

    palm_deg: tuple[float, float]
    fingers: tuple[int, ...]
    gap_mm: float


POSTURES: dict[Posture, PostureDef] = {
    Posture.THREE_FINGERS: PostureDef((0.0, 0.0), (LEFT, RIGHT, MIDDLE), OPPOSED_GAP_MM),
    Posture.TWO_FINGERS: PostureDef((90.0, -90.0), (LEFT, RIGHT), SIDE_GAP_MM),
    Posture.TWO_OPPOSITE: PostureDef((0.0, -90.0), (LEFT, MIDDLE), OPPOSED_GAP_MM),
}


def posture_for(posture: Posture, fitted: tuple[int, ...]) -> PostureDef:
    """The posture's definition, if the hand has every finger it needs.

    :raises GraspNotPossible: a finger of the posture has no slot on this variant.
    """
    p = POSTURES[posture]
    missing = [s for s in p.fingers if s not in fitted]
    if missing:
        raise GraspNotPossible(
            f"posture {posture.name.lower()} needs finger slot(s) {missing}, "
            f"which this hand variant does not have"
        )
    return p


def closing_angle_deg(gap_mm: float, distance_mm: float) -> float:
    """Joint 0 angle (°) that closes ``gap_mm`` to ``distance_mm`` (q1 = −q0).

    :raises GraspNotPossible: when the distance is out of reach.
    """
    s = (gap_mm - distance_mm) / (2 * L0_MM)
    if not -1.0 <= s <= 1.0:
        lo, hi = gap_mm - 2 * L0_MM, gap_mm + 2 * L0_MM
        raise GraspNotPossible(
            f"distance {distance_mm:g} mm is out of reach for this posture "
            f"({max(lo, 0.0):g}…{hi:g} mm)"
        )
    return math.degrees(math.asin(s))
