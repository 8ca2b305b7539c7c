"""End to end: plan the seed's example (seed 5.3) and execute the best reachable plan with a real
``Hand`` on the emulator: pre-grasp in position mode (every joint at its target), then close in
current mode (the three joint-0 motors)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from host_sdk import Hand
from host_sdk.services.planning import SEED_EXAMPLE_POLYGON_MM, plan_grasps
from host_sdk.services.planning.execute import JOINT0, execute, pregrasp_targets_deg
from protocol.host import JointMode
from tests.sdk.emulator import PacedHand

PREGRASP_OPEN_DEG = 15.0
"""execute()'s default pre-grasp opening of joint 0, °."""


@pytest.fixture(scope="module")
def emulator() -> Iterator[PacedHand]:
    with PacedHand("3f", seed=7, tcp="127.0.0.1:0", pty=False) as hand:
        yield hand


def test_execute_the_best_seed_plan(emulator: PacedHand) -> None:
    result = plan_grasps(SEED_EXAMPLE_POLYGON_MM, 0.55, 10, "exact")
    reachable = result.plans(top=200, reachable_only=True)
    assert reachable, "the seed example has a plan the hand can take"
    plan = reachable[0]
    targets = pregrasp_targets_deg(plan, PREGRASP_OPEN_DEG)
    reached: list[dict[str, float]] = []
    with Hand.connect(emulator.urls["tcp"], client_name="planner") as hand:

        def approach() -> None:  # the arm's move; here: look at the pre-grasp pose
            s = hand.state()
            reached.append({n: s.joints[n].position_deg for n in targets})

        execute(hand, plan, pregrasp_open_deg=PREGRASP_OPEN_DEG, approach=approach)
        hand.wait_for(
            lambda s: all(s.joints[n].mode is JointMode.CURRENT for n in JOINT0),
            timeout=2.0,
            what="the three joint-0 motors in current mode",
        )
        for name, target in targets.items():
            assert abs(reached[0][name] - target) <= 0.5, (name, reached[0][name], target)
        closed = hand.wait_for(  # a negative joint-0 current closes the finger (execute.py)
            lambda s: all(s.joints[n].position_deg < reached[0][n] - 2.0 for n in JOINT0),
            timeout=2.0,
            what="every joint 0 closing from its pre-grasp angle",
        )
        assert all(closed.joints[n].mode is JointMode.CURRENT for n in JOINT0)
        hand.stop()
