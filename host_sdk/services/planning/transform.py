"""The chosen plan in the arm's frame (seed 5.2, last step: "transformed using the transformation
matrix"). The plan lives in the object's top-view frame (mm, the table plane z = 0); the object's
pose in the arm frame is a 3-D rigid transform."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from host_sdk.services.planning.errors import PlanningInputError
from host_sdk.services.planning.planner import GraspPlan

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class ArmFramePlan:
    """``palm_pose_mm``: 4×4 pose of the palm centre (x along θ0, z up) in the arm frame, mm.
    ``contacts_mm``: (3, 3) contact points in the arm frame, in the plan's finger order."""

    palm_pose_mm: F64
    contacts_mm: F64


def _check_pose(pose: F64) -> F64:
    t = np.asarray(pose, dtype=np.float64)
    if t.shape != (4, 4) or not np.isfinite(t).all():
        raise PlanningInputError("the object pose must be a finite 4×4 homogeneous matrix (mm)")
    r = t[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        raise PlanningInputError(
            "the object pose's 3×3 block is not a rotation (orthonormal, det +1)"
        )
    if not np.allclose(t[3], [0.0, 0.0, 0.0, 1.0]):
        raise PlanningInputError("the object pose's last row must be [0, 0, 0, 1]")
    return t


def to_arm_frame(
    plan: GraspPlan, object_pose_mm: F64, grasp_height_mm: float = 0.0
) -> ArmFramePlan:
    """Express a reachable plan in the arm frame, given the object frame's pose there (4×4, mm).

    ``grasp_height_mm``: height of the grasp plane above the object frame's z = 0 (the outline's
    plane); the chapter plans in 2-D and leaves it to the caller.
    """
    if plan.joints is None:
        raise PlanningInputError(
            "this plan has no joint values within the limits: nothing to place"
        )
    t = _check_pose(object_pose_mm)
    j = plan.joints
    yaw = np.deg2rad(j.theta0_deg)
    palm = np.eye(4)
    palm[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0, 0, 1]]
    palm[:3, 3] = [j.x0_mm, j.y0_mm, grasp_height_mm]
    contacts = np.array([[x, y, grasp_height_mm, 1.0] for x, y in plan.contacts_mm])
    return ArmFramePlan(t @ palm, (t @ contacts.T).T[:, :3])
