"""Hot swap: a finger pulled out while it moves, put back into its own slot and into another.

Seed 3.3.2 / hand-spec §4: each slot has its own detection voltage; the main board soft-starts a
plugged finger, then talks to it. The host sees FingerLeft / FingerJoined events, the state
stream's present mask follows, commands to the empty slot are refused, and the other fingers
hold their positions within ±0.1° (hand-spec §1) throughout.
"""

from __future__ import annotations

import time

import pytest

from hil_tests.helpers import POSITION_PRECISION_DEG, SLOTS, Recorder, settle
from host_sdk.errors import CommandRejected, FingerNotPresent
from host_sdk.events import EventKind

EVENT_TIMEOUT_S = 6.0
"""Detection debounce, soft-start and boot take well under a second of hand time (assumption of
the emulator: seed gives no figure); the margin is for a loaded machine."""

HOLD_DEG = {"L0": 20.0, "L1": 10.0, "R0": 20.0, "R1": 10.0}
"""Where the fingers that stay in are held during the swap of the middle finger."""


def _hold_others(hand) -> dict[str, float]:
    targets = {j: v for j, v in HOLD_DEG.items() if j in {s.alias for s in hand.layout.joints}}
    hand.move(targets, wait=True, timeout=8.0, tolerance_deg=0.3)
    settle(hand, targets, timeout=8.0)
    return targets


def _wait_event(hand, kind: EventKind, finger: str):
    return hand.expect_event(lambda e: e.kind is kind and e.finger == finger, EVENT_TIMEOUT_S)


@pytest.mark.parametrize("target_slot", ["same", "other"])
def test_unplug_during_motion_and_replug(hand, sim, target_slot, hil_metric) -> None:
    if hand.product_type != "3F":
        pytest.skip("the swap scenario uses the 3F hand's middle finger")
    held = _hold_others(hand)
    rec = Recorder(hand)
    time.sleep(0.15)  # the baseline of the fingers that stay
    hand.move({"M0": 60.0, "M1": 40.0}, speed_dps=70.0)  # the middle finger is moving …
    time.sleep(0.25)
    finger = sim.unplug(SLOTS["middle"])  # … when it is pulled out
    left = _wait_event(hand, EventKind.FINGER_LEFT, "middle")
    state = hand.wait_for(
        lambda s: "middle" not in s.fingers_present, EVENT_TIMEOUT_S, "slot 3 empty"
    )
    assert "M0" not in state.joints
    with pytest.raises((FingerNotPresent, CommandRejected)):
        hand.move({"M0": 0.0})
    if target_slot == "same":
        sim.plug(SLOTS["middle"], finger)
        joined = _wait_event(hand, EventKind.FINGER_JOINED, "middle")
        moved = {"M0": 10.0}
    else:  # into the left slot: its finger comes out first, the middle finger goes in
        sim.unplug(SLOTS["left"])
        _wait_event(hand, EventKind.FINGER_LEFT, "left")
        held = {j: v for j, v in held.items() if not j.startswith("L")}
        sim.plug(SLOTS["left"], finger)
        joined = _wait_event(hand, EventKind.FINGER_JOINED, "left")
        moved = {"L0": 10.0}
    hand.wait_for(
        lambda s: all(j in s.joints for j in moved), EVENT_TIMEOUT_S, "the finger's state"
    )
    hand.move(moved, wait=True, timeout=8.0, tolerance_deg=0.5)
    trace = rec.stop()
    assert joined.timestamp_s is not None and left.timestamp_s is not None
    hil_metric("unplug → FingerLeft → FingerJoined", joined.timestamp_s - left.timestamp_s, "s")
    joint, worst = trace.worst_disturbance(held)
    hil_metric("other fingers' worst disturbance", worst, "°", limit=f"±{POSITION_PRECISION_DEG}")
    assert worst <= POSITION_PRECISION_DEG, f"{joint} moved {worst:.3f}° during the swap"


def test_command_to_empty_slot_moves_nothing(hand, sim) -> None:
    if "right" not in hand.fingers_present:
        pytest.skip("no right finger")
    held = _hold_others(hand)
    held = {j: v for j, v in held.items() if j.startswith("L")}
    sim.unplug(SLOTS["right"])
    _wait_event(hand, EventKind.FINGER_LEFT, "right")
    rec = Recorder(hand)
    with pytest.raises((FingerNotPresent, CommandRejected)):
        hand.move({"R0": 45.0, "L0": 45.0})  # refused as a whole: L0 must not move either
    time.sleep(0.3)
    joint, worst = rec.stop().worst_disturbance(held)
    assert worst <= POSITION_PRECISION_DEG, f"{joint} moved {worst:.3f}° after a refused command"
