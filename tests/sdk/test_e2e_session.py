"""End to end: the SDK's ``Hand`` against the real emulator, over TCP and over the pty (serial://).

The same session semantics on both transports: hello and versions, the state snapshot, a position
move that gets there, current mode, a refusal by the hand (with its code), a bad argument that
sends nothing, and hot-swap events from the emulator's fault API. One emulated hand serves the
whole module (see :mod:`tests.sdk.emulator` for why it is paced virtual time).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from host_sdk import Hand
from host_sdk.errors import FingerNotPresent, LeaseRejected
from host_sdk.events import EventKind
from host_sdk.joints import THREE_FINGER, ControlMode
from protocol.host import PROTOCOL_VERSION, JointMode, RejectCode
from protocol.host import messages as m
from tests.sdk.emulator import PacedHand

TOLERANCE_DEG = 0.5
"""The SDK's default ``move(wait=True)`` tolerance, °."""

TACTILE_3F = {
    "palm",
    "left_proximal",
    "left_distal",
    "right_proximal",
    "right_distal",
    "middle_proximal",
    "middle_distal",
}


@pytest.fixture(scope="module")
def emulator() -> Iterator[PacedHand]:
    with PacedHand("3f", seed=3, tcp="127.0.0.1:0", pty=True) as hand:
        yield hand


@pytest.fixture(scope="module", params=["tcp", "serial"])
def url(request: pytest.FixtureRequest, emulator: PacedHand) -> str:
    address = emulator.urls[request.param]
    assert address.startswith(f"{request.param}://")
    return address


@pytest.fixture
def hand(url: str) -> Iterator[Hand]:
    with Hand.connect(url, client_name="e2e") as h:
        yield h
        if h.connected and h.lease.held:
            h.stop()


def test_hello_versions_and_lease(hand: Hand) -> None:
    assert hand.connected and hand.lease.held
    assert hand.product_type == "3F"
    assert hand.fingers_present == ("palm", "left", "right", "middle")
    v = hand.versions()
    assert v.protocol == PROTOCOL_VERSION
    assert v.product == "3F" and v.main == "1.0.0"
    assert set(v.boards) == {"palm", "left", "right", "middle"}
    assert all(b.firmware and b.config_version >= 1 for b in v.boards.values())
    assert hand.read_product_type() == "3F"
    assert 1 <= hand.report_rate() <= 60


def test_state_snapshot_has_the_whole_3f_hand(hand: Hand) -> None:
    s = hand.state()
    assert set(s.joints) == {j.name for j in THREE_FINGER.joints}
    assert len(s.joints) == 8
    assert s.joints["L0"] is s.joints["finger_left_middle_joint"]
    assert set(s.tactile) == TACTILE_3F
    assert len(s.tactile["palm"].channels_mn) == 4
    assert all(len(mod.channels_mn) == 2 for n, mod in s.tactile.items() if n != "palm")
    assert s.fingers_present == ("palm", "left", "right", "middle")
    assert s.fingers_reporting == s.fingers_present
    assert not s.faults
    later = hand.wait_for(lambda x: x.seq > s.seq + 2, timeout=2.0)
    assert later.timestamp_s > s.timestamp_s
    doc = later.as_json()
    assert set(doc) >= {"joints", "tactile", "fingers_present", "faults", "timestamp", "seq"}


def test_position_move_reaches_its_targets_and_others_stay(hand: Hand) -> None:
    start = hand.move({"L0": 0, "R1": 0, "M0": 0}, speed_dps=120, wait=True)
    assert start is not None
    still = {n: start.joints[n].position_deg for n in ("M0", "L1", "LP")}
    reached = hand.move({"L0": 20, "R1": -15}, speed_dps=120, wait=True)
    assert reached is not None
    assert abs(reached.joints["L0"].position_deg - 20) <= TOLERANCE_DEG
    assert abs(reached.joints["R1"].position_deg + 15) <= TOLERANCE_DEG
    assert reached.joints["L0"].mode is JointMode.POSITION
    for name, before in still.items():
        assert abs(reached.joints[name].position_deg - before) < 1.0, name
    hand.move({"L0": 0, "R1": 0}, speed_dps=120, wait=True)


def test_current_mode_drives_the_joint(hand: Hand) -> None:
    start_state = hand.move({"M1": 0}, speed_dps=120, wait=True, tolerance_deg=0.1)
    assert start_state is not None
    start = start_state.joints["M1"].position_deg
    hand.set_current({"M1": 100})
    s = hand.wait_for(
        lambda x: (
            x.joints["M1"].mode is JointMode.CURRENT and x.joints["M1"].position_deg > start + 3.0
        ),
        timeout=2.0,
        what="M1 in current mode, turning",
    )
    assert s.joints["M0"].mode is start_state.joints["M0"].mode  # not named: unchanged
    hand.stop("M1")
    held = hand.wait_for(lambda x: x.joints["M1"].mode is JointMode.POSITION, timeout=1.0)
    assert held.joints["M1"].mode is JointMode.POSITION
    hand.move({"M1": 0}, speed_dps=120, wait=True, tolerance_deg=0.1)


def test_the_hand_refuses_with_a_code(emulator: PacedHand, hand: Hand) -> None:
    # A serial port has one user at a time; the watcher comes over TCP (the lease is the hand's,
    # across transports).
    with Hand.connect(emulator.urls["tcp"], control="watch", client_name="watcher") as watcher:
        assert not watcher.lease.held
        with pytest.raises(LeaseRejected) as info:
            watcher.lease.acquire()
        assert info.value.code == RejectCode.LEASE_HELD
        assert "lease" in str(info.value)
        watcher.stop()  # an emergency stop is accepted from anyone
    hand.move({"L0": 5}, wait=True)  # the holder still commands


def test_a_bad_argument_raises_valueerror_and_sends_nothing(hand: Hand) -> None:
    sent: list[m.Message] = []
    remove = hand.add_command_listener(sent.append)
    before = hand.state().joints["L0"].position_deg
    try:
        with pytest.raises(ValueError, match=r"120 ° is out of range \[-90, 90\]"):
            hand.move({"L0": 120})
        with pytest.raises(ValueError, match="position"):
            hand.command(ControlMode.CURRENT, {"LP": 10})  # palm joints: position only
        with pytest.raises(ValueError):
            hand.set_current({"L1": 401})
        with pytest.raises(ValueError):
            hand.set_report_rate(61)
    finally:
        remove()
    assert sent == []
    seq = hand.state().seq
    after = hand.wait_for(lambda x: x.seq > seq, timeout=1.0)
    assert abs(after.joints["L0"].position_deg - before) < 1.0


def test_unplug_and_plug_give_events(emulator: PacedHand, hand: Hand) -> None:
    finger = emulator.call(lambda: emulator.hand.faults.unplug(2))
    left = hand.expect_event(EventKind.FINGER_LEFT, timeout=3.0)
    assert left.finger == "right"
    hand.wait_for(lambda s: "right" not in s.fingers_present, timeout=2.0)
    assert "right" not in hand.fingers_present
    with pytest.raises(FingerNotPresent):
        hand.move({"R0": 10})
    emulator.call(lambda: emulator.hand.faults.plug(2, finger))
    joined = hand.expect_event(EventKind.FINGER_JOINED, timeout=3.0)
    assert joined.finger == "right"
    ready = hand.wait_until_ready(timeout=3.0)
    assert "right" in ready.fingers_reporting
    hand.move({"R0": 10}, wait=True)
    hand.move({"R0": 0}, wait=True)
