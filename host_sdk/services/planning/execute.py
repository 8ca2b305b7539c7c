"""Turn a plan into hand commands: pre-grasp in position mode, then close in current mode.

Joint mapping (seed 5.2 → vendor joint names, hand-spec.md §1):

=====================  ==============================  ======================================
plan value             vendor joint                    note
=====================  ==============================  ======================================
θ00                    ``finger_left_back_joint``      palm rotation of finger 1 (left)
θ01                    ``finger_right_back_joint``     palm rotation of finger 2 (right)
θ10                    ``finger_left_middle_joint``    joint 0 of finger 1
θ20                    ``finger_right_middle_joint``   joint 0 of finger 2
θ30                    ``finger_middle_middle_joint``  joint 0 of the thumb (base fixed)
−θ10, −θ20, −θ30       ``finger_*_front_joint``        joint 1 keeps the tip vertical (seed 5.2)
=====================  ==============================  ======================================

Assumptions (not given by the seed): finger 1 is the left finger; the vendor's palm-rotation and
joint-0 signs equal the chapter's; a larger joint-0 angle opens the finger (eq. 5.10–5.12 move the
tip away from its contact as θ_i0 grows), so the pre-grasp opens each joint 0 by
``pregrasp_open_deg`` and closing drives joint 0 with a negative current.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Protocol

from host_sdk.services.planning.errors import PlanningInputError
from host_sdk.services.planning.planner import GraspPlan

PALM_JOINTS = ("finger_left_back_joint", "finger_right_back_joint")
JOINT0 = ("finger_left_middle_joint", "finger_right_middle_joint", "finger_middle_middle_joint")
JOINT1 = ("finger_left_front_joint", "finger_right_front_joint", "finger_middle_front_joint")

JOINT0_CURRENT_LIMIT_MA = 700.0
"""Joint-0 current limit (vendor SDK, hand-spec.md §2)."""


class HandLike(Protocol):
    """What :func:`execute` needs of the SDK's ``Hand`` client."""

    def move(
        self,
        targets_deg: Mapping[str, float],
        *,
        speed_dps: float | None = None,
        wait: bool = True,
        timeout: float | None = None,
    ) -> object:
        """Move the named joints to positions (°) in position mode."""
        ...

    def set_current(self, targets_ma: Mapping[str, float]) -> object:
        """Drive the named joints with currents (mA) in current mode."""
        ...


def grasp_targets_deg(plan: GraspPlan) -> dict[str, float]:
    """The plan's joint values as vendor joint targets (°), by the mapping above."""
    if plan.joints is None:
        raise PlanningInputError("this plan has no joint values within the limits: cannot execute")
    j = plan.joints
    out = {PALM_JOINTS[0]: j.theta00_deg, PALM_JOINTS[1]: j.theta01_deg}
    for name0, name1, value in zip(
        JOINT0, JOINT1, (j.theta10_deg, j.theta20_deg, j.theta30_deg), strict=True
    ):
        out[name0] = value
        out[name1] = -value
    return out


def pregrasp_targets_deg(
    plan: GraspPlan, open_deg: float, limit_deg: float = 90.0
) -> dict[str, float]:
    """The grasp pose with every joint 0 opened by ``open_deg`` (clipped to ±limit_deg)."""
    out = grasp_targets_deg(plan)
    for name0, name1 in zip(JOINT0, JOINT1, strict=True):
        opened = max(-limit_deg, min(limit_deg, out[name0] + open_deg))
        out[name0] = opened
        out[name1] = -opened
    return out


def execute(
    hand: HandLike,
    plan: GraspPlan,
    *,
    pregrasp_open_deg: float = 15.0,
    grip_current_ma: float = 300.0,
    speed_dps: float | None = 60.0,
    timeout: float | None = 5.0,
    approach: Callable[[], None] | None = None,
) -> None:
    """Pre-grasp (position mode, wait), ``approach()`` (e.g. move the arm to the palm pose), close.

    ``pregrasp_open_deg`` (assumption: 15°) opens joint 0 beyond the contact pose;
    ``grip_current_ma`` (assumption: 300 mA, ≤ 700 mA) is applied to the three joint-0 motors in the
    closing direction; joint 1 (self-locking worm gear) and the palm rotations hold their positions.
    """
    if not 0.0 < grip_current_ma <= JOINT0_CURRENT_LIMIT_MA:
        raise PlanningInputError(
            f"grip current must lie in (0, {JOINT0_CURRENT_LIMIT_MA:g}] mA, got {grip_current_ma!r}"
        )
    if not 0.0 <= pregrasp_open_deg <= 90.0:
        raise PlanningInputError(
            f"pre-grasp opening must lie in [0, 90]°, got {pregrasp_open_deg!r}"
        )
    limit = 90.0
    hand.move(
        pregrasp_targets_deg(plan, pregrasp_open_deg, limit),
        speed_dps=speed_dps,
        wait=True,
        timeout=timeout,
    )
    if approach is not None:
        approach()
    hand.set_current({name: -grip_current_ma for name in JOINT0})
