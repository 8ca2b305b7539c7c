"""The hand's planar dimensions used by the joint solution (seed eq. 5.10–5.14).

Chapter 5 gives no numbers for d_fi and l_fi0; these defaults come from hand-spec.md §1 (the
vendor's robot model): the two finger bases sit ±40 mm either side of the palm centre, the thumb
(middle finger) base 97 mm across from them (0.0485 + 0.0485 m), and the first link is 60.25 mm.
Putting the palm centre midway between the two finger bases is an assumption (eq. 5.10–5.12 measure
all three bases from one centre and only fix their directions).
"""

from __future__ import annotations

from dataclasses import dataclass

from host_sdk.services.planning.errors import PlanningInputError


@dataclass(frozen=True)
class HandDimensions:
    """Finger-base offsets and first-link lengths (mm) and the joint limit (°) of seed 5.2.

    ``d_f1_mm``, ``d_f2_mm``: finger 1 (left) and finger 2 (right) base offset from the palm centre,
    across the approach direction θ0 (eq. 5.10, 5.11). ``d_f3_mm``: thumb base offset behind the
    palm centre along −θ0 (eq. 5.12). ``l_f10_mm`` … ``l_f30_mm``: first-link lengths.
    ``joint_limit_deg``: every finger and palm joint lies within ±this (seed 5.2: ±90°).
    """

    d_f1_mm: float = 40.0
    d_f2_mm: float = 40.0
    d_f3_mm: float = 97.0
    l_f10_mm: float = 60.25
    l_f20_mm: float = 60.25
    l_f30_mm: float = 60.25
    joint_limit_deg: float = 90.0

    def __post_init__(self) -> None:
        for name in ("d_f1_mm", "d_f2_mm", "d_f3_mm"):
            value = getattr(self, name)
            if not value >= 0.0:
                raise PlanningInputError(f"{name} must be a length ≥ 0 mm, got {value!r}")
        for name in ("l_f10_mm", "l_f20_mm", "l_f30_mm"):
            value = getattr(self, name)
            if not value > 0.0:
                raise PlanningInputError(f"{name} must be a length > 0 mm, got {value!r}")
        if not 0.0 < self.joint_limit_deg <= 180.0:
            raise PlanningInputError(
                f"joint_limit_deg must lie in (0, 180], got {self.joint_limit_deg!r}"
            )


DORAHAND_3F = HandDimensions()
"""The three-finger DoraHand (hand-spec.md §1)."""
