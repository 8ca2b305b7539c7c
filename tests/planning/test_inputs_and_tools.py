"""Input validation, the arm-frame transform, execute() against a recording fake, and the CLI."""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np
import pytest

from host_sdk.cli import main
from host_sdk.services.planning import (
    DegeneratePolygon,
    PlanningInputError,
    PlanningResult,
    SelfIntersectingPolygon,
    TooFewVertices,
    TooManyCandidates,
    execute,
    parse_polygon,
    plan_grasps,
    to_arm_frame,
    validate_polygon,
)

SQUARE = [(0, 0), (40, 0), (40, 40), (0, 40)]


@pytest.mark.parametrize(
    ("poly", "error"),
    [
        ([(0, 0), (1, 1)], TooFewVertices),
        ([(0, 0), (10, 0), (10, 0), (0, 10)], DegeneratePolygon),
        ([(0, 0), (10, 0), (float("nan"), 5)], DegeneratePolygon),
        ([(0, 0), (10, 10), (0, 10), (10, 0)], SelfIntersectingPolygon),
        ([(0, 0), (10, 0), (20, 0)], SelfIntersectingPolygon),
    ],
)
def test_bad_outlines_are_rejected_with_a_named_error(poly, error):
    with pytest.raises(error) as info:
        plan_grasps(poly)
    assert isinstance(info.value, ValueError) and str(info.value)


def test_clockwise_and_closed_rings_are_accepted():
    v = validate_polygon([*SQUARE[::-1], SQUARE[-1]])
    assert len(v) == 4
    assert plan_grasps(SQUARE[::-1], 0.5, 4).summary() == plan_grasps(SQUARE, 0.5, 4).summary()


@pytest.mark.parametrize(
    "kwargs", [{"mu": 0.0}, {"mu": float("nan")}, {"points_per_edge": 0}, {"mode": "fast"}]
)
def test_bad_parameters_are_rejected(kwargs):
    with pytest.raises(PlanningInputError):
        plan_grasps(SQUARE, **kwargs)


def test_huge_searches_are_refused_before_allocating():
    with pytest.raises(TooManyCandidates, match="simplify"):
        plan_grasps([(np.cos(t), np.sin(t)) for t in np.linspace(0, 6, 60)], points_per_edge=20)


def test_parse_polygon():
    assert parse_polygon("6,17 33,6;56,8") == [(6, 17), (33, 6), (56, 8)]
    with pytest.raises(ValueError, match="x,y"):
        parse_polygon("6,17 33")


def test_concave_outline_is_planned_edge_by_edge():
    notch = [(0, 0), (60, 0), (60, 40), (30, 15), (0, 40)]
    r = plan_grasps(notch, 0.5, 5, "exact")
    assert r.force_closure > 0


def test_arm_frame_transform(seed_exact: PlanningResult):
    plan = seed_exact.best
    assert plan is not None and plan.joints is not None
    pose = np.eye(4)
    pose[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # object turned 90° about z
    pose[:3, 3] = [100.0, 200.0, 50.0]
    out = to_arm_frame(plan, pose, grasp_height_mm=10.0)
    x0, y0 = plan.joints.x0_mm, plan.joints.y0_mm
    assert np.allclose(out.palm_pose_mm[:3, 3], [100 - y0, 200 + x0, 60.0])
    c = plan.contacts_mm[0]
    assert np.allclose(out.contacts_mm[0], [100 - c[1], 200 + c[0], 60.0])
    yaw = np.radians(plan.joints.theta0_deg + 90)
    assert np.allclose(out.palm_pose_mm[:2, 0], [np.cos(yaw), np.sin(yaw)])
    with pytest.raises(PlanningInputError, match="rotation"):
        to_arm_frame(plan, np.diag([2.0, 1, 1, 1]))


class RecordingHand:
    """Records calls; a unit-test double for the mapping, not a hand."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, dict[str, float], dict[str, object]]] = []

    def move(
        self,
        targets_deg: Mapping[str, float],
        speed_dps: float | None = None,
        wait: bool = True,
        timeout: float | None = None,
    ) -> None:
        self.calls.append(("move", dict(targets_deg), {"speed": speed_dps, "wait": wait}))

    def set_current(self, targets_ma: Mapping[str, float]) -> None:
        self.calls.append(("current", dict(targets_ma), {}))


def test_execute_pre_grasps_in_position_then_closes_in_current(seed_exact: PlanningResult):
    plan = seed_exact.best
    assert plan is not None and plan.joints is not None
    j = plan.joints
    hand = RecordingHand()
    approached: list[bool] = []
    execute(
        hand,
        plan,
        pregrasp_open_deg=10.0,
        grip_current_ma=250.0,
        approach=lambda: approached.append(len(hand.calls) == 1),
    )
    assert [c[0] for c in hand.calls] == ["move", "current"] and approached == [True]
    move = hand.calls[0][1]
    assert move["finger_left_back_joint"] == pytest.approx(j.theta00_deg)
    assert move["finger_right_back_joint"] == pytest.approx(j.theta01_deg)
    for name, value in (
        ("left", j.theta10_deg),
        ("right", j.theta20_deg),
        ("middle", j.theta30_deg),
    ):
        opened = min(90.0, value + 10.0)
        assert move[f"finger_{name}_middle_joint"] == pytest.approx(opened)
        assert move[f"finger_{name}_front_joint"] == pytest.approx(-opened)
    assert len(move) == 8 and hand.calls[0][2]["wait"] is True
    assert hand.calls[1][1] == {
        "finger_left_middle_joint": -250.0,
        "finger_right_middle_joint": -250.0,
        "finger_middle_middle_joint": -250.0,
    }
    with pytest.raises(PlanningInputError):
        execute(hand, plan, grip_current_ma=900.0)
    assert len(hand.calls) == 2  # a refused command sends nothing


def test_cli_json_and_png(tmp_path, capsys):
    png = tmp_path / "plan.png"
    rc = main(
        [
            "plan",
            "--polygon",
            "6,17 33,6 56,8 62,31 45,54 18,37",
            "--mu",
            "0.55",
            "--points-per-edge",
            "10",
            "--mode",
            "reproduction",
            "--top",
            "3",
            "--json",
            "--png",
            str(png),
        ]
    )
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mode"] == "reproduction" and out["candidates"] == 20_000
    assert out["force_closure"] == 11_589
    assert out["r_n_above_mm"] == {"1": 9_483, "2": 6_602, "5": 1_488}
    assert round(out["max_r_n_mm"], 2) == 9.13
    assert len(out["plans"]) == 3 and set(out["plans"][0]["joints"]) >= {"theta00_deg", "x0_mm"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_bad_polygon_is_one_line(capsys):
    assert main(["plan", "--polygon", "0,0 1,1"]) == 1
    err = capsys.readouterr().err
    assert "at least 3 vertices" in err and "Traceback" not in err
