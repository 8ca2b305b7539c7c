"""Per joint: position accuracy (±0.1°), speed (about 70 °/s), current and force tracking.

Figures: hand-spec §1 (±0.1° precision, 70 °/s measured speed), §2 (current limits 700 / 400 mA),
§3 (knuckle module ±5 %). Position and speed run on any hand; current tracking drives each joint
against its hard stop (no object needed); force tracking needs an object to press on, so on the
emulator a compliant obstacle is placed in the finger's path (the plant's public contact API).
"""

from __future__ import annotations

import math
import statistics
import time

import pytest

from hil_tests.helpers import (
    CURRENT_TOLERANCE,
    FINGERS,
    FORCE_TOLERANCE,
    JOINT_SPEED_DPS,
    POSITION_PRECISION_DEG,
    SLOTS,
    SPEED_TOLERANCE,
    Recorder,
    fitted_speed,
    joints_of,
    mean_positions,
    next_states,
    settle,
)

TARGETS_DEG = (30.0, -30.0)
"""Each joint goes to +30° and then to −30° (both directions of approach)."""

SPEED_MOVE_DEG = (-30.0, 30.0)
"""The speed is measured on a 60° move, fitted between −20° and +20° (away from the ramps)."""

CURRENT_TARGET_MA = {0: 200.0, 1: 150.0}
"""Current targets by joint index, well inside the 700 / 400 mA limits (hand-spec §2)."""

STALL_TIMEOUT_S = 10.0

OBSTACLE_AT_DEG = 20.0
"""Where the object for the current and force tests touches the finger, ° of both joints."""

FORCE_SETTLE_S = 10.0
"""How long the force loop may take to come within its tolerance after contact, s."""


@pytest.mark.parametrize("finger", ["left", "right", "middle", "palm"])
def test_position_accuracy(hand, finger, hil_metric) -> None:
    """Every joint reaches its target within ±0.1° from either side, and stays there."""
    joints = joints_of(hand, FINGERS[finger])
    if not joints:
        pytest.skip(f"the {hand.product_type} hand has no {finger} joints")
    errors: dict[str, float] = {}
    for target in TARGETS_DEG:
        hand.move(dict.fromkeys(joints, target), speed_dps=JOINT_SPEED_DPS)
        settle(hand, joints, timeout=8.0)
        got = mean_positions(hand, joints)
        for j in joints:
            errors[j] = max(errors.get(j, 0.0), abs(got[j] - target))
    for j in joints:
        hil_metric(f"{j} position error", errors[j], "°", limit=f"±{POSITION_PRECISION_DEG}")
    bad = {j: round(e, 3) for j, e in errors.items() if e > POSITION_PRECISION_DEG}
    assert not bad, f"position error above ±{POSITION_PRECISION_DEG}°: {bad}"


@pytest.mark.parametrize("finger", ["left", "right", "middle", "palm"])
def test_joint_speed(hand, finger, hil_metric) -> None:
    """A 60° move at the default speed runs at about 70 °/s (±10 %)."""
    joints = joints_of(hand, FINGERS[finger])
    if not joints:
        pytest.skip(f"the {hand.product_type} hand has no {finger} joints")
    start, end = SPEED_MOVE_DEG
    hand.move(dict.fromkeys(joints, start), speed_dps=JOINT_SPEED_DPS)
    settle(hand, joints, span_deg=0.2, timeout=8.0)
    rec = Recorder(hand)
    hand.move(dict.fromkeys(joints, end), wait=True, tolerance_deg=1.0, timeout=8.0)
    trace = rec.stop()
    speeds = {j: fitted_speed(trace.positions(j), start + 10, end - 10) for j in joints}
    for j, v in speeds.items():
        hil_metric(f"{j} speed", v, "°/s", limit=f"{JOINT_SPEED_DPS:g} ± {SPEED_TOLERANCE:.0%}")
    lo, hi = JOINT_SPEED_DPS * (1 - SPEED_TOLERANCE), JOINT_SPEED_DPS * (1 + SPEED_TOLERANCE)
    bad = {j: round(v, 1) for j, v in speeds.items() if not lo <= v <= hi}
    assert not bad, f"speed outside {lo:.0f}…{hi:.0f} °/s: {bad}"


@pytest.mark.parametrize("joint", ["L0", "L1", "R0", "R1", "M0", "M1"])
def test_current_tracking(hand, sim, emulated_hand, joint, hil_metric) -> None:
    """In current mode against an object, the motor current settles at its target ±10 %.

    (Against a stall: in free motion the current a joint draws is set by its speed, not by the
    loop; the firmware's angle window keeps a joint off its hard stops, so an object is needed.
    The other joint of the finger holds 0° in position mode.)
    """
    from firmware_sim.plant.contact import SpringObstacle

    finger = {"L": "left", "R": "right", "M": "middle"}[joint[0]]
    if finger not in hand.fingers_present:
        pytest.skip(f"no {finger} finger")
    index = int(joint[1])
    other = f"{joint[0]}{1 - index}"
    target = CURRENT_TARGET_MA[index]
    hand.move({joint: 0.0, other: 0.0}, wait=True, timeout=8.0)
    touch = [0.0, 0.0]
    touch[index] = math.radians(OBSTACLE_AT_DEG)
    obstacle = SpringObstacle(index, 0.011, touch_angles_rad=(touch[0], touch[1]))
    plant = sim.finger(SLOTS[finger]).plant
    emulated_hand.call(lambda: plant.add_contact_source(obstacle))
    try:
        hand.set_current({joint: target})
        hand.wait_for(
            lambda s: (
                s.joints[joint].position_deg > OBSTACLE_AT_DEG - 1
                and abs(s.joints[joint].velocity_dps) < 5
            ),
            STALL_TIMEOUT_S,
            f"{joint} pressing on the object",
        )
        time.sleep(0.3)
        states = next_states(hand, 12)
        measured = statistics.fmean(s.joints[joint].current_ma for s in states)
    finally:
        hand.stop()
        emulated_hand.call(lambda: plant.remove_contact_source(obstacle))
    hil_metric(
        f"{joint} current at {target:g} mA", measured, "mA", limit=f"±{CURRENT_TOLERANCE:.0%}"
    )
    assert abs(measured - target) <= CURRENT_TOLERANCE * target, (
        f"{joint} current {measured:.0f} mA, target {target:g} mA ± 10 %"
    )


@pytest.mark.parametrize("finger", ["left", "right", "middle"])
def test_force_tracking(hand, sim, emulated_hand, finger, hil_metric) -> None:
    """In force mode against an object, the distal module's force settles at its target ±10 %."""
    from firmware_sim.plant.contact import SpringObstacle

    slot = SLOTS[finger]
    if finger not in hand.fingers_present:
        pytest.skip(f"no {finger} finger")
    j0, j1 = FINGERS[finger]
    module = f"{finger}_distal"
    target_mn = 3000.0
    hand.move({j0: 0.0, j1: 0.0}, wait=True, timeout=8.0)
    obstacle = SpringObstacle(1, 0.011, touch_angles_rad=(0.0, math.radians(OBSTACLE_AT_DEG)))
    plant = sim.finger(slot).plant
    emulated_hand.call(lambda: plant.add_contact_source(obstacle))
    try:
        hand.set_force({j1: target_mn})
        hand.wait_for(
            lambda s: s.tactile[module].force_mn > 0.5 * target_mn, 5.0, "contact with the object"
        )
        hand.wait_for(
            lambda s: abs(s.tactile[module].force_mn - target_mn) < FORCE_TOLERANCE * target_mn,
            FORCE_SETTLE_S,
            f"the force within {FORCE_TOLERANCE:.0%} of {target_mn:g} mN",
        )
        states = next_states(hand, 20)
        forces = [s.tactile[module].force_mn for s in states]
    finally:
        hand.stop()
        emulated_hand.call(lambda: plant.remove_contact_source(obstacle))
    mean = statistics.fmean(forces)
    hil_metric(f"{j1} force at {target_mn:g} mN", mean, "mN", limit=f"±{FORCE_TOLERANCE:.0%}")
    hil_metric(f"{j1} force ripple", max(forces) - min(forces), "mN")
    assert abs(mean - target_mn) <= FORCE_TOLERANCE * target_mn, (
        f"{module} force {mean:.0f} mN, target {target_mn:.0f} mN ± 10 % (samples {forces})"
    )
