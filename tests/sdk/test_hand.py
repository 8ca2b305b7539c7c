"""The Hand client against FakeHandPeer: real protocol.host frames over real TCP and ptys."""

from __future__ import annotations

import socket
import threading
import time
from pathlib import Path

import pytest

from host_sdk.errors import (
    CommandRejected,
    CommandTimeout,
    ConnectionFailed,
    ConnectionLost,
    FingerNotPresent,
    LeaseError,
    VersionMismatch,
    WaitTimeout,
)
from host_sdk.events import Event, EventKind
from host_sdk.hand import FingerConfig, Hand
from host_sdk.state import HandState
from protocol.host import FaultBits, JointMode, LeaseRole, RejectCode
from protocol.host import messages as m
from tests.sdk.fake_hand_peer import FakeHandPeer


def test_connect_exchanges_hello_and_takes_the_lease(peer: FakeHandPeer, hand: Hand) -> None:
    assert hand.product_type == "3F"
    assert hand.fingers_present == ("palm", "left", "right", "middle")
    assert hand.lease.held
    hello = peer.received_of(m.Hello)[0]
    assert hello.client_name == "test"
    assert peer.watchdog_ms == 500  # armed while holding the lease


def test_connect_over_the_pty(peer: FakeHandPeer) -> None:
    path = peer.open_pty()
    with Hand.connect(path, timeout=2.0) as hand:
        assert hand.versions().main == "main-1.2.3"
        assert hand.state().joints["L0"].mode in tuple(JointMode)


def test_versions_of_every_present_board(hand: Hand) -> None:
    v = hand.versions()
    assert v.main == "main-1.2.3" and v.product == "3F"
    assert list(v.boards) == ["palm", "left", "right", "middle"]
    assert v.boards["left"].firmware == "finger-0.1"
    assert v.as_json()["boards"]["middle"]["config_state"] == "normal"


def test_state_has_joints_by_vendor_name_and_alias_tactile_and_json(hand: Hand) -> None:
    s = hand.state(timeout=2.0)
    assert isinstance(s, HandState)
    assert set(s.joints) == {
        "finger_left_back_joint", "finger_right_back_joint",
        "finger_left_middle_joint", "finger_left_front_joint",
        "finger_right_middle_joint", "finger_right_front_joint",
        "finger_middle_middle_joint", "finger_middle_front_joint",
    }  # fmt: skip
    assert s.joints["L0"] is s.joints["finger_left_middle_joint"]
    assert s.tactile["right_proximal"].channels_mn == (20.0, 40.0)
    assert s.tactile["right_distal"].force_mn == 140.0
    assert s.tactile["palm"].contact_mm == (1.5, -2.5)
    assert s.tactile_mn()[4:8] == (20.0, 40.0, 60.0, 80.0)
    doc = s.as_json()
    assert set(doc) >= {"joints", "tactile", "fingers_present", "faults", "timestamp", "seq"}
    j = doc["joints"]["finger_left_middle_joint"]
    assert set(j) >= {"position_deg", "velocity_dps", "current_ma", "mode"}


def test_move_waits_until_the_joints_arrive(peer: FakeHandPeer, hand: Hand) -> None:
    s = hand.move({"L0": 30, "finger_middle_front_joint": -20}, speed_dps=120, wait=True)
    assert s is not None
    assert abs(s.joints["L0"].position_deg - 30) <= 0.5
    ctl = peer.received_of(m.JointControl)[-1]
    assert {(t.slot, t.joint, t.mode, t.value) for t in ctl.targets} == {
        (1, 0, JointMode.POSITION, 30.0),
        (3, 1, JointMode.POSITION, -20.0),
    }
    speeds = peer.received_of(m.SetSpeed)[-1]
    assert {(x.slot, x.joint, x.speed_dps) for x in speeds.speeds} == {(1, 0, 120.0), (3, 1, 120.0)}


@pytest.mark.parametrize(
    ("call", "hint"),
    [
        (lambda h: h.move({"L0": 95}), r"out of range \[-90, 90\]"),
        (lambda h: h.move({"thumb": 10}), "unknown joint 'thumb'"),
        (lambda h: h.set_current({"L1": 401}), r"\[-400, 400\] mA"),
        (lambda h: h.set_current({"LP": 100}), "does not take current"),
        (lambda h: h.set_force({"M0": -1}), "out of range"),
        (lambda h: h.set_max_current({"R0": 701}), r"\[0, 700\] mA"),
        (lambda h: h.set_speed(0), r"\[0.1, 1000\]"),
        (lambda h: h.set_report_rate(61), r"\[1, 60\] Hz"),
        (lambda h: h.grasp(distance_mm=250), r"\[0, 200\] mm"),
        (lambda h: h.grasp(currents_ma=(100, 500)), r"\[0, 400\] mA"),
        (lambda h: h.grasp("four", distance_mm=10), "unknown posture"),
        (lambda h: h.grasp(), "exactly one"),
        (lambda h: h.config_write("left", {"no.such": 1}), "unknown parameter"),
        (lambda h: h.set_network("10.0.0.1", "255.0.255.0"), "netmask"),
        (lambda h: h.rtkp_get("thumb"), "unknown finger"),
    ],
)
def test_bad_arguments_raise_value_error_and_send_nothing(
    peer: FakeHandPeer, hand: Hand, call, hint: str
) -> None:
    before = len(peer.received) - len(peer.received_of(m.Heartbeat))
    with pytest.raises(ValueError, match=hint):
        call(hand)
    time.sleep(0.05)
    after = len(peer.received) - len(peer.received_of(m.Heartbeat))
    assert after == before


def test_a_rejection_raises_command_rejected_with_code_and_reason(
    peer: FakeHandPeer, hand: Hand
) -> None:
    peer.rejects[m.Reset] = (RejectCode.BUSY, "still homing")
    with pytest.raises(CommandRejected) as exc:
        hand.reset()
    assert exc.value.code == RejectCode.BUSY
    assert exc.value.reason == "still homing"
    assert "reset rejected by the hand: still homing" in str(exc.value)


def test_no_answer_raises_a_timeout_naming_the_command(peer: FakeHandPeer) -> None:
    with Hand.connect(peer.url, command_timeout=0.2) as hand:
        peer.silent = True
        with pytest.raises(CommandTimeout, match=r"no answer to set report rate within 0\.2 s"):
            hand.set_report_rate(30)
        peer.silent = False


def test_nothing_answering_the_hello_is_a_clear_connection_failure() -> None:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    try:
        with pytest.raises(ConnectionFailed, match=r"did not answer the hello within 0.3 s"):
            Hand.connect(f"tcp://127.0.0.1:{port}", timeout=0.3)
    finally:
        server.close()


def test_a_version_mismatch_names_both_versions() -> None:
    with FakeHandPeer(protocol_version=2) as other:
        with pytest.raises(VersionMismatch) as exc:
            Hand.connect(other.url, timeout=1.0)
        assert "this SDK speaks 1, the hand speaks 2" in str(exc.value)


def test_lease_one_controls_others_watch_take_over_is_explicit(
    peer: FakeHandPeer, hand: Hand
) -> None:
    with pytest.raises(LeaseError, match="control='watch'"):
        Hand.connect(peer.url, client_name="second")
    with Hand.connect(peer.url, control="watch", client_name="watcher") as watcher:
        assert watcher.lease.role is LeaseRole.OTHER
        assert watcher.state().seq > 0  # watching works
        n = len(peer.received_of(m.JointControl))
        with pytest.raises(LeaseError, match=r"hand\.lease\.take_over"):
            watcher.move({"L0": 10})
        with pytest.raises(LeaseError):
            watcher.config_write("left", {"j0.current.max_current": 600})
        assert len(peer.received_of(m.JointControl)) == n  # nothing sent
        assert not peer.received_of(m.ConfigWrite)
        watcher.stop()  # an emergency stop goes out from a watcher too
        assert peer.received_of(m.Stop)
        watcher.lease.take_over()
        assert watcher.lease.held
        watcher.move({"L0": 5})
        ev = hand.expect_event(EventKind.LEASE_CHANGED, timeout=2.0)
        assert "watcher" in ev.detail
        assert hand.lease.role is LeaseRole.OTHER
        with pytest.raises(LeaseError):
            hand.reset()


def test_heartbeats_flow_while_holding_the_lease(peer: FakeHandPeer, hand: Hand) -> None:
    time.sleep(0.35)
    assert len(peer.received_of(m.Heartbeat)) >= 2


def test_wait_until_ready_takes_no_state_from_before_a_finger_joined(
    peer: FakeHandPeer, hand: Hand
) -> None:
    peer.unplug(2)
    hand.expect_event(EventKind.FINGER_LEFT, timeout=2.0)
    hand.wait_for(lambda s: "right" not in s.fingers_present, timeout=2.0)
    peer.streaming = False  # the FingerJoined event comes before the next state does
    time.sleep(0.05)
    peer.plug(2)
    joined = hand.expect_event(EventKind.FINGER_JOINED, timeout=2.0)
    # the newest state still predates the join: it cannot vouch that the right finger is up
    assert "right" not in hand.state().fingers_present
    with pytest.raises(WaitTimeout):
        hand.wait_until_ready(timeout=0.2)
    peer.streaming = True
    ready = hand.wait_until_ready(timeout=2.0)
    assert joined.timestamp_s is not None and ready.timestamp_s > joined.timestamp_s
    assert "right" in ready.fingers_present and "right" in ready.fingers_reporting


def test_finger_events_and_absent_fingers(peer: FakeHandPeer, hand: Hand) -> None:
    seen: list[Event] = []
    hand.on_event(seen.append)
    peer.unplug(2)
    ev = hand.expect_event(EventKind.FINGER_LEFT, timeout=2.0)
    assert ev.finger == "right"
    assert "right" not in hand.fingers_present
    with pytest.raises(FingerNotPresent, match="the right finger is not plugged in"):
        hand.move({"R0": 10})
    peer.plug(2)
    hand.expect_event(EventKind.FINGER_JOINED, timeout=2.0)
    hand.move({"R0": 10})
    deadline = time.monotonic() + 2
    while len(seen) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [e.kind for e in seen[:2]] == [EventKind.FINGER_LEFT, EventKind.FINGER_JOINED]


def test_fault_event_and_faults_in_the_state(peer: FakeHandPeer, hand: Hand) -> None:
    peer.faults[1] = FaultBits.OVERLOAD_J0
    peer.emit(m.Fault(1, 1, FaultBits.OVERLOAD_J0))
    ev = hand.expect_event(EventKind.FAULT, timeout=2.0)
    assert ev.faults == FaultBits.OVERLOAD_J0 and "OVERLOAD_J0" in ev.detail
    s = hand.wait_for(lambda s: "left" in s.faults, timeout=2.0)
    assert s.as_json()["faults"] == {"left": ["OVERLOAD_J0"]}


def test_states_iterator_and_callbacks_that_call_the_hand(hand: Hand) -> None:
    seqs = []
    for s in hand.states(timeout=2.0):
        seqs.append(s.seq)
        if len(seqs) == 5:
            break
    assert seqs == sorted(seqs) and len(set(seqs)) == 5
    got = threading.Event()

    def cb(state: HandState) -> None:
        hand.report_rate()  # a callback may call the hand (runs on the dispatcher thread)
        got.set()

    remove = hand.on_state(cb)
    assert got.wait(2.0)
    remove()


def test_wait_for_times_out_with_recent_states(hand: Hand) -> None:
    with pytest.raises(WaitTimeout, match=r"L0 beyond 80° did not happen within 0\.1 s") as exc:
        hand.wait_for(lambda s: s.joints["L0"].position_deg > 80, 0.1, "L0 beyond 80°")
    assert exc.value.recent


def test_a_dropped_connection_fails_commands_and_iterators(peer: FakeHandPeer, hand: Hand) -> None:
    hand.state()
    peer.drop_connections()
    with pytest.raises(ConnectionLost):
        for _ in hand.states(timeout=2.0):
            pass
    with pytest.raises(ConnectionLost):
        hand.reset()


def test_reconnect_brings_the_connection_and_lease_back(peer: FakeHandPeer) -> None:
    with Hand.connect(peer.url, reconnect=True) as hand:
        hand.state()
        peer.drop_connections()
        hand.expect_event(EventKind.CONNECTION_LOST, timeout=2.0)
        hand.expect_event(EventKind.RECONNECTED, timeout=5.0)
        assert hand.lease.held
        hand.reset()


def test_config_read_diff_save_load_write(peer: FakeHandPeer, hand: Hand, tmp_path: Path) -> None:
    cfg = hand.config_read("left")
    assert cfg.finger == "left" and len(cfg.values) > 128  # more than one page
    assert cfg.diff() == []
    name = "j0.current.max_current"
    hand.config_write("left", {name: 650})
    changed = hand.config_read("left")
    (diff,) = changed.diff()
    assert diff.name == name and diff.value == 650
    path = changed.save(tmp_path / "left.json")
    loaded = FingerConfig.load(path)
    assert loaded.values == changed.values
    assert peer.received_of(m.ConfigWrite)[-1].commit


def test_rtkp_and_queries(hand: Hand) -> None:
    rtkp = hand.rtkp_get("left")
    assert all(k.startswith("rtkp.") for k in rtkp)
    assert hand.report_rate() == 60
    assert hand.network().ip == "192.168.1.20"
    hand.set_network("10.1.2.3", "255.255.0.0", "10.1.0.1")
    assert hand.network().gateway == "10.1.0.1"


def test_grasp_stop_release_and_posture_send_the_right_messages(
    peer: FakeHandPeer, hand: Hand
) -> None:
    hand.grasp("two", currents_ma=(150, 100))
    hand.grasp(distance_mm=40)
    hand.set_posture("two_opposite")
    hand.stop("R1")
    hand.stop(finger="middle")
    hand.stop()
    hand.release()
    gc = peer.received_of(m.GraspCurrent)[-1]
    assert (int(gc.posture), gc.current0_ma, gc.current1_ma) == (1, 150.0, 100.0)
    assert peer.received_of(m.GraspDistance)[-1].distance_mm == 40.0
    stops = [(s.slot, s.joint) for s in peer.received_of(m.Stop)]
    assert stops == [(2, 1), (3, 255), (255, 255)]
    assert peer.received_of(m.Release)


def test_close_gives_the_lease_back(peer: FakeHandPeer) -> None:
    h = Hand.connect(peer.url)
    h.close()
    assert peer.received_of(m.LeaseRelease)
    assert peer.watchdog_ms == 0
    with Hand.connect(peer.url) as again:
        assert again.lease.held


def test_a_peer_that_hangs_up_during_the_hello_is_a_connection_failure() -> None:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]

    def hang_up() -> None:
        conn, _ = server.accept()
        conn.recv(64)
        conn.close()

    th = threading.Thread(target=hang_up)
    th.start()
    try:
        with pytest.raises(ConnectionFailed, match="closed the connection during the hello"):
            Hand.connect(f"tcp://127.0.0.1:{port}", timeout=2.0)
    finally:
        th.join(2)
        server.close()


def test_the_two_finger_variant() -> None:
    from protocol.host import ProductType

    with (
        FakeHandPeer(product=ProductType.HAND_2F, present_mask=0b111) as two,
        Hand.connect(two.url) as hand,
    ):
        assert hand.product_type == "2F"
        s = hand.state()
        assert len(s.joints) == 6 and "M0" not in s.joints
        assert s.tactile["palm"].channels_mn == (100.0, 200.0)
        assert len(s.tactile_mn()) == 10
        with pytest.raises(ValueError, match="unknown joint 'M0' on the 2F hand"):
            hand.move({"M0": 10})
