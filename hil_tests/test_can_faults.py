"""CAN faults: frames of one finger corrupted on the wire drive its controller through
error-passive (TEC ≥ 128) to bus-off (TEC > 255) — ISO 11898-1 fault confinement, MCP2515 EFLG;
the main board reports each change (CanErrorStateChanged, the CAN_ERROR fault flag); once the
wire is clean again the node recovers (128 × 11 recessive bits) and takes commands again.
"""

from __future__ import annotations

import pytest

from hil_tests.helpers import SLOTS, settle
from host_sdk.events import EventKind
from protocol.host import CanErrorState, FaultBits

CORRUPTED_FRAMES = 40
"""Each corrupted transmission adds 8 to the sender's TEC: 16 reach error-passive, 32 bus-off."""

EVENT_TIMEOUT_S = 6.0


def test_error_passive_bus_off_and_recovery(hand, sim, emulated_hand, hil_metric) -> None:
    if "right" not in hand.fingers_present:
        pytest.skip("no right finger")
    node = SLOTS["right"]
    seen: list[CanErrorState] = []
    remove = hand.on_event(
        lambda e: (
            seen.append(e.message.state)
            if e.kind is EventKind.CAN_ERROR_STATE and getattr(e.message, "node", None) == node
            else None
        )
    )
    handle = emulated_hand.call(
        lambda: sim.can.corrupt(sender=f"slot{node}", count=CORRUPTED_FRAMES)
    )
    try:
        hand.expect_event(
            lambda e: (
                e.kind is EventKind.CAN_ERROR_STATE
                and e.message.node == node
                and e.message.state is CanErrorState.BUS_OFF
            ),
            EVENT_TIMEOUT_S,
        )
        hand.wait_for(
            lambda s: bool(s.faults.get("right", FaultBits.NONE) & FaultBits.CAN_ERROR),
            EVENT_TIMEOUT_S,
            "CAN_ERROR on the right finger",
        )
    finally:
        emulated_hand.call(handle.cancel)
    recovered = hand.wait_for(
        lambda s: (
            "R0" in s.joints and not (s.faults.get("right", FaultBits.NONE) & FaultBits.CAN_ERROR)
        ),
        EVENT_TIMEOUT_S,
        "the right finger back on the bus without CAN_ERROR",
    )
    remove()
    hil_metric("CAN states reported", " → ".join(s.name for s in seen))
    assert CanErrorState.ERROR_PASSIVE in seen, f"no ERROR_PASSIVE before bus-off: {seen}"
    assert seen.index(CanErrorState.ERROR_PASSIVE) < seen.index(CanErrorState.BUS_OFF)
    assert recovered is not None
    hand.move({"R0": 15.0}, wait=True, timeout=8.0)
    settle(hand, ["R0"], timeout=3.0)
