"""The host link's session semantics on the main board, over TCP and the pty (virtual time).

These run with the palm board and empty finger slots; the finger behaviour is in
``test_hand_hotswap.py``.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from firmware_sim.assembly.hand import VirtualHand
from protocol.host import (
    ALL,
    MAX_PAYLOAD,
    JointMode,
    LeaseRole,
    ProductType,
    RejectCode,
    WatchdogBehaviour,
    encode_frame,
    messages,
)
from tests.mainboard.rawhost import RawHost


@pytest.fixture
def hand() -> Iterator[VirtualHand]:
    with VirtualHand.start({"variant": "3f", "plugged": []}, seed=3) as h:
        h.advance(0.05)
        yield h


@pytest.mark.parametrize("transport", ["tcp", "pty"])
def test_hello_welcome_and_the_state_stream_on_both_transports(
    hand: VirtualHand, transport: str
) -> None:
    host = RawHost(hand, transport)
    welcome = host.hello("t")
    assert welcome.product is ProductType.HAND_3F
    assert welcome.max_payload == MAX_PAYLOAD and welcome.report_rate_hz == 60
    assert welcome.present_mask & 1  # the palm board answers
    host.pump(1.0)
    states = host.of(messages.HandState)
    assert 59 <= len(states) <= 61
    assert states[-1].palm is not None and states[-1].fingers == ()
    seqs = [s.sample_seq for s in states]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
    host.close()


def test_no_stream_before_hello(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.pump(0.2)
    assert host.of(messages.HandState) == []
    host.close()


def test_report_rate_is_exact_and_capped(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    assert isinstance(host.request(messages.SetReportRate(rate_hz=25)), messages.Ack)
    host.take(messages.HandState)
    host.pump(4.0)
    stamps = [s.timestamp_us for s in host.of(messages.HandState)]
    rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) * 1e-6)
    assert rate == pytest.approx(25.0, rel=0.02)
    reply = host.request(messages.QueryReportRate())
    assert isinstance(reply, messages.ReportRate) and reply.rate_hz == 25
    # 61 Hz cannot even be encoded: the protocol refuses it on both ends.
    with pytest.raises(ValueError):
        messages.SetReportRate(rate_hz=61)
    host.close()


def test_queries_are_answered_with_their_replies(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    assert isinstance(host.request(messages.QueryMainVersion()), messages.MainVersion)
    product = host.request(messages.QueryProductType())
    assert isinstance(product, messages.ProductTypeReply)
    assert product.product is ProductType.HAND_3F
    net = host.request(messages.QueryNetwork())
    assert isinstance(net, messages.NetworkSettings)
    palm = host.request(messages.QueryFingerVersion(slot=0))
    assert isinstance(palm, messages.FingerVersion) and palm.version
    host.close()


def test_commands_to_absent_or_missing_slots_are_rejected_and_nothing_moves(
    hand: VirtualHand,
) -> None:
    host = RawHost(hand)
    host.hello()
    before = host.request(messages.QueryMainVersion())  # settle
    assert before
    target_palm = messages.JointTarget(0, 0, JointMode.POSITION, 30.0)
    target_absent = messages.JointTarget(2, 0, JointMode.POSITION, 10.0)
    reply = host.request(messages.JointControl(targets=(target_palm, target_absent)))
    assert isinstance(reply, messages.Reject) and reply.code is RejectCode.FINGER_ABSENT
    assert "slot 2" in reply.reason
    host.pump(0.5)
    palm = host.of(messages.HandState)[-1].palm
    assert palm is not None and abs(palm.joints[0].position_deg) < 1.0  # the palm did not move
    reply = host.request(
        messages.JointControl(targets=(messages.JointTarget(5, 0, JointMode.POSITION, 1.0),))
    )
    assert isinstance(reply, messages.Reject) and reply.code is RejectCode.UNKNOWN_JOINT
    host.close()


def test_malformed_input_is_rejected_with_the_protocol_code(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    host.send_raw(b"\x00garbage\xa5\x5a\x01")  # resynchronised past
    host.send_raw(encode_frame(0xEE, 100, b""))  # unknown type
    host.send_raw(encode_frame(messages.SetReportRate.TYPE, 101, b"\x00\x00"))  # bad payload
    host.send_raw(encode_frame(messages.SetReportRate.TYPE, 102, b"\x3d"))  # 61 Hz
    host.send_raw(encode_frame(messages.Welcome.TYPE, 103, b""))  # a hand→host type
    codes = {}
    for seq in (100, 101, 102, 103):
        reply = host.reply_to(seq)
        assert isinstance(reply, messages.Reject)
        codes[seq] = reply.code
    assert codes[100] is RejectCode.UNKNOWN_MESSAGE
    assert codes[101] is RejectCode.BAD_PAYLOAD
    assert codes[102] is RejectCode.OUT_OF_RANGE
    assert codes[103] in (RejectCode.NOT_SUPPORTED, RejectCode.BAD_PAYLOAD)
    assert isinstance(host.request(messages.QueryMainVersion()), messages.MainVersion)
    host.close()


def test_palm_position_control_and_position_only(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    reply = host.request(
        messages.JointControl(targets=(messages.JointTarget(0, 1, JointMode.POSITION, -20.0),))
    )
    assert isinstance(reply, messages.Ack)
    host.pump(1.5)
    palm = host.of(messages.HandState)[-1].palm
    assert palm is not None
    assert palm.joints[1].position_deg == pytest.approx(-20.0, abs=0.5)
    assert palm.joints[1].mode is JointMode.POSITION
    with pytest.raises(ValueError, match="position"):
        messages.JointTarget(0, 0, JointMode.CURRENT, 10.0)
    host.close()


def test_palm_contact_is_reported_with_eq_3_4(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    hand.faults.palm_contact(0.0, 0.0, 8.0)
    host.pump(0.5)
    palm = host.of(messages.HandState)[-1].palm
    assert palm is not None
    assert palm.force_mn == pytest.approx(8000, rel=0.1)
    assert abs(palm.contact_y_mm) < 2.0 and abs(palm.contact_z_mm) < 2.0
    hand.faults.palm_contact(0.0, 0.0, 0.0)
    host.close()


def test_lease_between_two_clients(hand: VirtualHand) -> None:
    a, b = RawHost(hand), RawHost(hand)
    a.hello("alice")
    b.hello("bob")
    move = messages.JointControl(targets=(messages.JointTarget(0, 0, JointMode.POSITION, 5.0),))
    assert isinstance(a.request(move), messages.Ack)  # implicit acquire
    changed = b.wait_for(lambda m: isinstance(m, messages.LeaseChanged), 0.2)
    assert isinstance(changed, messages.LeaseChanged) and changed.role is LeaseRole.OTHER
    assert changed.holder == "alice"
    refused = b.request(move)
    assert isinstance(refused, messages.Reject) and refused.code is RejectCode.NOT_LEASE_HOLDER
    held = b.request(messages.LeaseAcquire(client_name="bob"))
    assert isinstance(held, messages.Reject) and held.code is RejectCode.LEASE_HELD
    # Stop is never refused, and queries are open to watchers.
    assert isinstance(b.request(messages.Stop(slot=ALL, joint=ALL)), messages.Ack)
    assert isinstance(b.request(messages.QueryReportRate()), messages.ReportRate)
    assert isinstance(b.request(messages.LeaseTakeOver(client_name="bob")), messages.Ack)
    lost = a.wait_for(
        lambda m: isinstance(m, messages.LeaseChanged) and m.role is LeaseRole.OTHER, 0.2
    )
    assert lost
    # The holder vanishes: the lease is free again.
    b.close()
    hand.advance(0.01)
    assert hand.firmware.lease.holder is None
    assert isinstance(a.request(move), messages.Ack)
    a.close()


@pytest.mark.parametrize("behaviour", [WatchdogBehaviour.HOLD, WatchdogBehaviour.STOP])
def test_watchdog_fires_on_a_silent_host_and_reports_its_return(
    hand: VirtualHand, behaviour: WatchdogBehaviour
) -> None:
    host = RawHost(hand)
    host.hello()
    reply = host.request(messages.ConfigureWatchdog(timeout_ms=200, behaviour=behaviour))
    assert isinstance(reply, messages.Ack)
    move = messages.JointControl(targets=(messages.JointTarget(0, 0, JointMode.POSITION, 40.0),))
    assert isinstance(host.request(move), messages.Ack)
    t_last = hand.now
    fired = host.wait_for(lambda m: isinstance(m, messages.WatchdogFired), 1.0)
    assert isinstance(fired, messages.WatchdogFired) and fired.behaviour is behaviour
    assert 0.2 <= fired.timestamp_us * 1e-6 - t_last <= 0.21
    host.pump(0.3)
    palm = host.of(messages.HandState)[-1].palm
    assert palm is not None
    expect = JointMode.POSITION if behaviour is WatchdogBehaviour.HOLD else JointMode.IDLE
    assert palm.joints[0].mode is expect
    assert palm.joints[0].position_deg < 35.0  # the move was cut short
    host.send(messages.Heartbeat())
    back = host.wait_for(lambda m: isinstance(m, messages.HostReturned), 0.2)
    assert isinstance(back, messages.HostReturned) and back.silent_ms >= 400
    host.close()


def test_heartbeats_keep_the_watchdog_quiet(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    host.request(messages.ConfigureWatchdog(timeout_ms=100, behaviour=WatchdogBehaviour.HOLD))
    host.request(messages.LeaseAcquire(client_name="t"))
    for _ in range(20):
        host.send(messages.Heartbeat())
        host.pump(0.05)
    assert host.of(messages.WatchdogFired) == []
    host.close()


def _answers_every_command(hand: VirtualHand) -> dict[str, str]:
    from protocol.host.vectors import examples

    host = RawHost(hand)
    host.hello()
    outcome: dict[str, str] = {}
    for _, msg in examples():
        cls = type(msg)
        if msg.DIRECTION is not messages.Direction.TO_HAND or cls.__name__ in outcome:
            continue
        seq = host.send(msg)
        if cls is messages.Heartbeat:
            host.pump(0.05)
            assert not [m for _, m in host.inbox if getattr(m, "ref_seq", None) == seq]
            outcome[cls.__name__] = "no reply (by definition)"
            continue
        reply = host.reply_to(seq, timeout_s=1.0)
        expected = messages.reply_class(cls)
        if isinstance(reply, messages.Reject):
            assert reply.reason, cls.__name__
            assert reply.ref_type == cls.TYPE
            outcome[cls.__name__] = reply.code.name
        elif isinstance(reply, messages.Ack):
            assert expected in (None, messages.Ack), f"{cls.__name__} wants {expected}"
            assert reply.ref_type == cls.TYPE
            outcome[cls.__name__] = "ack"
        else:
            assert expected is not None and isinstance(reply, expected), (cls, reply)
            outcome[cls.__name__] = type(reply).__name__
        if cls is messages.Hello:
            host.hello()
    host.close()
    return outcome


def test_every_protocol_command_is_answered_with_no_fingers(hand: VirtualHand) -> None:
    outcome = _answers_every_command(hand)
    to_hand = messages.Direction.TO_HAND
    n_to_hand = sum(1 for c in messages.REGISTRY.values() if c.DIRECTION is to_hand)
    assert len(outcome) == n_to_hand
    # Finger maintenance on an empty slot is refused for the finger's absence, not ignored.
    assert outcome["RtkpGet"] in ("FINGER_ABSENT", "NOT_SUPPORTED")
    assert outcome["QueryMainVersion"] == "MainVersion"
