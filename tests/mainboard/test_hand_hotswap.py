"""The whole 3F/2F hand: fingers found, soft-started and commanded; hot swap in and out while
others move; a silent finger reported; maintenance over CAN (virtual time)."""

from __future__ import annotations

from collections.abc import Iterator

import can
import pytest

from firmware_sim.assembly.hand import VirtualHand
from firmware_sim.firmware.main.hotswap import SlotState
from firmware_sim.power import POWER_GOOD_FRACTION
from protocol.host import JointMode, Posture, ProductType, RejectCode, messages
from tests.mainboard.rawhost import RawHost

UP_S = 0.2
"""Detection debounce (50 ms) + soft start (10 ms) + finger boot: all fingers join within this."""


@pytest.fixture
def hand() -> Iterator[VirtualHand]:
    with VirtualHand.start("3f", seed=5, pty=False, tcp="127.0.0.1:0") as h:
        yield h


def joint_pos(state: messages.HandState, slot: int, joint: int) -> float:
    f = state.finger(slot)
    assert f is not None, f"no state for slot {slot}"
    return f.joints[joint].position_deg


def test_every_finger_joins_and_streams(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    host.pump(UP_S + 0.1)
    joined = sorted(m.slot for m in host.of(messages.FingerJoined))
    assert joined == [1, 2, 3]
    state = host.of(messages.HandState)[-1]
    assert state.present_mask == 0b1111
    assert [f.slot for f in state.fingers] == [1, 2, 3]
    assert all(f.faults == 0 for f in state.fingers)
    host.close()


def test_no_can_frame_from_a_finger_before_its_supply_is_up(hand: VirtualHand) -> None:
    first_frame: dict[int, float] = {}
    supply_at_first: dict[int, float] = {}

    def on_msg(msg: can.Message) -> None:
        node = msg.arbitration_id & 0x0F
        func = msg.arbitration_id >> 4
        if node in (1, 2, 3) and func not in (0x03, 0x04, 0x60) and node not in first_frame:
            first_frame[node] = hand.now
            supply_at_first[node] = hand.main.connectors[node].supply_voltage

    hand.medium.add_listener(on_msg)
    hand.advance(UP_S)
    boots = {e.slot: e.t for e in hand.hotswap.events if e.new is SlotState.BOOTING}
    powering = {e.slot: e.t for e in hand.hotswap.events if e.new is SlotState.POWERING}
    assert sorted(first_frame) == [1, 2, 3]
    for slot in (1, 2, 3):
        assert powering[slot] < boots[slot] <= first_frame[slot]
        assert boots[slot] - powering[slot] >= 0.009  # the 10 ms ramp to 90 %
        assert supply_at_first[slot] >= POWER_GOOD_FRACTION * 12.0


def _track(host: RawHost, slot: int, seconds: float) -> list[tuple[float, float]]:
    start = len(host.inbox)
    host.pump(seconds)
    return [
        (m.timestamp_us * 1e-6, joint_pos(m, slot, 0))
        for _, m in host.inbox[start:]
        if isinstance(m, messages.HandState) and m.finger(slot) is not None
    ]


def _run_motion(unplug: bool) -> tuple[list[tuple[float, float]], VirtualHand, RawHost]:
    hand = VirtualHand.start({"variant": "3f", "plugged": [1, 2]}, seed=9, pty=False)
    host = RawHost(hand)
    host.hello()
    host.pump(UP_S)
    host.request(messages.ConfigureWatchdog(timeout_ms=0))
    move = messages.JointControl(
        targets=(
            messages.JointTarget(1, 0, JointMode.POSITION, 40.0),
            messages.JointTarget(2, 0, JointMode.POSITION, 30.0),
        )
    )
    assert isinstance(host.request(move), messages.Ack)
    trace = _track(host, 1, 0.15)
    if unplug:
        finger = hand.faults.unplug(2)  # out while both move
        trace += _track(host, 1, 0.1)
        hand.faults.plug(3, finger)  # … and into the empty slot 3
        trace += _track(host, 1, 0.5)
    else:
        trace += _track(host, 1, 0.6)
    return trace, hand, host


def test_hot_swap_during_motion_leaves_the_other_finger_on_its_track() -> None:
    ref, ref_hand, _ = _run_motion(unplug=False)
    ref_hand.stop()
    trace, hand, host = _run_motion(unplug=True)
    try:
        # Slot 1 tracked its move to 40° exactly as it does with no hot swap beside it.
        assert len(trace) == len(ref)
        worst = max(abs(a[1] - b[1]) for a, b in zip(trace, ref, strict=True))
        assert worst < 0.2, f"slot 1 deviated {worst:.3f}° from its undisturbed run"
        assert trace[-1][1] == pytest.approx(40.0, abs=1.0)
        left = host.of(messages.FingerLeft)
        assert [m.slot for m in left] == [2]
        joined = [m.slot for m in host.of(messages.FingerJoined)]
        assert joined[-1] == 3  # the moved finger is recognised in its new slot
        assert hand.slot_state(2) is SlotState.ABSENT
        assert hand.slot_state(3) is SlotState.OPERATIONAL
        moved = hand.faults.finger(3)
        assert moved is not None and moved.node == 3
        assert hand.main.connectors[2].supply_voltage == 0.0
        state = host.of(messages.HandState)[-1]
        assert [f.slot for f in state.fingers] == [1, 3]
        # Commands to the emptied slot are refused; the new slot takes them.
        to2 = messages.JointControl(targets=(messages.JointTarget(2, 0, JointMode.POSITION, 5.0),))
        reply = host.request(to2)
        assert isinstance(reply, messages.Reject) and reply.code is RejectCode.FINGER_ABSENT
        to3 = messages.JointControl(targets=(messages.JointTarget(3, 0, JointMode.POSITION, 5.0),))
        assert isinstance(host.request(to3), messages.Ack)
    finally:
        hand.stop()


def test_a_silent_finger_is_reported_and_recovers(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    host.pump(UP_S)
    hand.faults.can.disconnect("slot2")  # its CAN lines broken, power still on
    fault = host.wait_for(
        lambda m: isinstance(m, messages.Fault) and m.slot == 2 and bool(m.bits & 0x200), 0.5
    )
    assert fault
    assert hand.slot_state(2) is SlotState.SILENT
    host.pump(0.05)
    state = host.of(messages.HandState)[-1]
    f2 = state.finger(2)
    assert f2 is not None and f2.faults & 0x200  # still listed, flagged COMM_TIMEOUT
    hand.faults.can.reconnect("slot2")
    host.pump(0.2)
    assert hand.slot_state(2) is SlotState.OPERATIONAL
    host.close()


def test_every_protocol_command_is_answered_with_fingers(hand: VirtualHand) -> None:
    from tests.mainboard.test_host_link import _answers_every_command

    hand.advance(UP_S)
    outcome = _answers_every_command(hand)
    assert outcome["QueryFingerVersion"] == "FingerVersion"
    # The golden vectors' force target (29.4 N) is inside the protocol's range but beyond the
    # finger's configured 10 N: the finger does not take it, and the host is told so.
    assert outcome["JointControl"] == "OUT_OF_RANGE"
    # Maintenance answers come back as their reply, or (a finger's lost frames) a TIMEOUT.
    assert outcome["RtkpGet"] in ("RtkpReport", "TIMEOUT")
    assert outcome["ConfigRead"] in ("ConfigPage", "TIMEOUT")


def test_runtime_key_parameters_and_config_over_can(hand: VirtualHand) -> None:
    from protocol import params

    host = RawHost(hand)
    host.hello()
    host.pump(UP_S)
    report = host.request(messages.RtkpGet(slot=1), timeout_s=1.0)
    assert isinstance(report, messages.RtkpReport), report
    assert len(report.params) == len(params.RUNTIME_KEY_PARAMETERS)
    page = host.request(messages.ConfigRead(slot=3, page=0), timeout_s=1.0)
    assert isinstance(page, messages.ConfigPage), page
    assert page.params and page.page_count >= 1
    write = host.request(
        messages.ConfigWrite(
            slot=3, params=(messages.ParamValue.named("comm.status_rate_hz", 25),)
        ),
        timeout_s=1.0,
    )
    assert isinstance(write, messages.Ack), write
    absent = host.request(messages.RtkpGet(slot=6))
    assert isinstance(absent, messages.Reject) and absent.code is RejectCode.UNKNOWN_JOINT
    host.close()


def test_grasp_macros_and_variant_limits() -> None:
    with VirtualHand.start("2f", seed=2, pty=False) as hand:
        host = RawHost(hand)
        welcome = host.hello()
        assert welcome.product is ProductType.HAND_2F
        host.pump(UP_S)
        ok = host.request(messages.GraspDistance(posture=Posture.TWO_FINGERS, distance_mm=60.0))
        assert isinstance(ok, messages.Ack)
        no = host.request(messages.GraspDistance(posture=Posture.THREE_FINGERS, distance_mm=60.0))
        assert isinstance(no, messages.Reject) and no.code is RejectCode.NOT_SUPPORTED
        far = host.request(messages.GraspDistance(posture=Posture.TWO_FINGERS, distance_mm=199.0))
        assert isinstance(far, messages.Reject) and far.code is RejectCode.OUT_OF_RANGE
        host.request(messages.ConfigureWatchdog(timeout_ms=0))
        host.pump(2.0)
        state = host.of(messages.HandState)[-1]
        assert state.palm is not None
        assert state.palm.joints[0].position_deg == pytest.approx(90.0, abs=2.0)
        q = joint_pos(state, 1, 0)
        assert q == pytest.approx(10.5, abs=1.5)  # asin((80 − 60) / 110)
        host.close()
