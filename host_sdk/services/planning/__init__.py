"""The analytic three-finger grasp planner of seed chapter 5, vectorised in numpy.

>>> from host_sdk.services.planning import plan_grasps
>>> result = plan_grasps([(6, 17), (33, 6), (56, 8), (62, 31), (45, 54), (18, 37)], mu=0.55,
...                      points_per_edge=10, mode="reproduction")
>>> result.force_closure, round(result.max_r_n_mm, 2)
(11589, 9.13)

See docs/planning.md for the two modes, the joint mapping and the comparison with the seed's table.
"""

from host_sdk.services.planning.errors import (
    DegeneratePolygon,
    PlanningInputError,
    PolygonError,
    SelfIntersectingPolygon,
    TooFewVertices,
    TooManyCandidates,
)
from host_sdk.services.planning.execute import HandLike, execute, grasp_targets_deg
from host_sdk.services.planning.hand import DORAHAND_3F, HandDimensions
from host_sdk.services.planning.planner import (
    MODES,
    CandidateEvaluation,
    GraspPlan,
    Joints,
    Mode,
    PlanningResult,
    evaluate_candidates,
    plan_grasps,
)
from host_sdk.services.planning.polygon import parse_polygon, validate_polygon
from host_sdk.services.planning.transform import ArmFramePlan, to_arm_frame

SEED_EXAMPLE_POLYGON_MM = (
    (6.0, 17.0),
    (33.0, 6.0),
    (56.0, 8.0),
    (62.0, 31.0),
    (45.0, 54.0),
    (18.0, 37.0),
)
"""The worked example of seed 5.3 (μ = 0.55, 10 points per edge)."""

__all__ = [
    "DORAHAND_3F",
    "MODES",
    "SEED_EXAMPLE_POLYGON_MM",
    "ArmFramePlan",
    "CandidateEvaluation",
    "DegeneratePolygon",
    "GraspPlan",
    "HandDimensions",
    "HandLike",
    "Joints",
    "Mode",
    "PlanningInputError",
    "PlanningResult",
    "PolygonError",
    "SelfIntersectingPolygon",
    "TooFewVertices",
    "TooManyCandidates",
    "evaluate_candidates",
    "execute",
    "grasp_targets_deg",
    "parse_polygon",
    "plan_grasps",
    "to_arm_frame",
    "validate_polygon",
]
