"""CAN error states of a finger node as the host sees them, and why a motion command is refused.

Virtual time throughout. Frames of the right finger (slot 2) are corrupted on the modelled wire:
each failed transmission adds 8 to its TEC (ISO 11898-1 fault confinement), so 12 corrupted
frames reach error-warning (TEC ≥ 96), 16 error-passive (≥ 128) and 32 bus-off (> 255); the
MCP2515 recovers by itself after 128 × 11 recessive bits (1.4 ms at 1 Mbit/s).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from firmware_sim.assembly.hand import VirtualHand
from protocol.host import CanErrorState, FaultBits, JointMode, RejectCode, messages
from tests.mainboard.rawhost import RawHost

NODE = 2
UP_S = 0.3
"""All three fingers operational (debounce, soft start, boot) with time to spare."""


@pytest.fixture
def hand() -> Iterator[VirtualHand]:
    with VirtualHand.start("3f", seed=3, pty=False) as h:
        yield h


@pytest.fixture
def host(hand: VirtualHand) -> Iterator[RawHost]:
    h = RawHost(hand)
    h.hello()
    h.pump(UP_S)
    assert NODE in hand.operational_slots()
    yield h
    h.close()


def _can_events(host: RawHost) -> list[messages.CanErrorStateChanged]:
    return [m for m in host.of(messages.CanErrorStateChanged) if m.node == NODE]


def _fault_events(host: RawHost) -> list[FaultBits]:
    return [m.bits for m in host.of(messages.Fault) if m.slot == NODE]


def _can_error_in_stream(host: RawHost) -> list[bool]:
    """CAN_ERROR of slot 2 in each state sample, with consecutive repeats folded."""
    out: list[bool] = []
    for state in host.of(messages.HandState):
        finger = state.finger(NODE)
        if finger is None:
            continue
        flag = bool(finger.faults & FaultBits.CAN_ERROR)
        if not out or out[-1] != flag:
            out.append(flag)
    return out


def _move(slot: int, mode: JointMode, value: float) -> messages.JointControl:
    return messages.JointControl(targets=(messages.JointTarget(slot, 0, mode, value),))


def test_bus_off_and_recovery_are_each_reported_once_in_order(
    hand: VirtualHand, host: RawHost
) -> None:
    hand.faults.can.corrupt(sender=f"slot{NODE}", count=40)
    host.pump(0.3)
    events = _can_events(host)
    assert [e.state for e in events] == [
        CanErrorState.ERROR_WARNING,
        CanErrorState.ERROR_PASSIVE,
        CanErrorState.BUS_OFF,
        CanErrorState.ERROR_ACTIVE,
    ]
    warning, passive, bus_off, active = events
    assert 96 <= warning.tec < 128
    assert 128 <= passive.tec < 256
    assert bus_off.tec == 255  # the MCP2515 holds 255 while bus-off
    assert active.tec < 96 and active.rec < 96  # counters restarted, then ≤ 8 more errors
    assert _fault_events(host) == [FaultBits.CAN_ERROR, FaultBits.NONE]
    # the flag is in the state stream at least once, and clears after the recovery
    assert _can_error_in_stream(host) == [False, True, False]
    # the node takes commands again
    reply = host.request(_move(NODE, JointMode.POSITION, 10.0))
    assert isinstance(reply, messages.Ack), reply


def test_a_passive_node_reports_while_passive_and_steps_back_down(
    hand: VirtualHand, host: RawHost
) -> None:
    finger = hand.faults.finger(NODE)
    assert finger is not None
    hand.faults.can.corrupt(sender=f"slot{NODE}", count=17)  # TEC 136: passive, not bus-off
    passive_heard_at_tec: list[int] = []

    def passive_seen() -> bool:
        events = _can_events(host)
        if events and events[-1].state is CanErrorState.ERROR_PASSIVE:
            driver = finger.firmware.driver if finger.firmware is not None else None
            assert driver is not None
            passive_heard_at_tec.append(driver.status().tec)  # the chip's TEC right now
            return True
        return False

    end = hand.now + 0.1
    while hand.now < end and not passive_seen():
        host.pump(0.001, 0.001)
    assert passive_heard_at_tec and passive_heard_at_tec[0] >= 128  # still passive when heard
    host.pump(0.3)  # each frame sent decrements TEC by 1: back under 128, then under 96
    assert [e.state for e in _can_events(host)] == [
        CanErrorState.ERROR_WARNING,
        CanErrorState.ERROR_PASSIVE,
        CanErrorState.ERROR_WARNING,
        CanErrorState.ERROR_ACTIVE,
    ]
    assert _fault_events(host) == [FaultBits.CAN_ERROR, FaultBits.NONE]
    assert _can_error_in_stream(host)[-1] is False


def test_a_refused_command_is_out_of_range_with_the_fingers_reason(host: RawHost) -> None:
    # 29 N is inside the protocol's force range, beyond the finger's configured 10 N cap
    reply = host.request(_move(NODE, JointMode.FORCE, 29_000.0))
    assert isinstance(reply, messages.Reject), reply
    assert reply.code is RejectCode.OUT_OF_RANGE
    assert f"slot {NODE} refused it" in reply.reason
    assert "limits" in reply.reason


def test_a_finger_that_says_nothing_gets_timeout_not_out_of_range(
    hand: VirtualHand, host: RawHost
) -> None:
    hand.faults.can.disconnect(f"slot{NODE}")  # a pulled CAN connector: the slot still powered
    reply = host.request(_move(NODE, JointMode.POSITION, 10.0))
    assert isinstance(reply, messages.Reject), reply
    assert reply.code is RejectCode.TIMEOUT
    assert f"slot {NODE} did not answer" in reply.reason
    hand.faults.can.reconnect(f"slot{NODE}")


def test_a_finger_unplugged_before_confirming_is_finger_absent(
    hand: VirtualHand, host: RawHost
) -> None:
    seq = host.send(_move(NODE, JointMode.POSITION, 10.0))
    hand.faults.unplug(NODE)  # at once, before the command reached the finger
    reply = host.reply_to(seq)
    assert isinstance(reply, messages.Reject), reply
    assert reply.code is RejectCode.FINGER_ABSENT
    assert "left" in reply.reason
