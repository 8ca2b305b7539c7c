"""The fault-injection API of the virtual hand: plant, power, host link (virtual time)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_sim.assembly.hand import HandStateError, VirtualHand
from firmware_sim.faults import FaultError
from firmware_sim.firmware.main.hotswap import SlotState
from protocol.host import messages
from tests.mainboard.rawhost import RawHost


@pytest.fixture
def hand() -> Iterator[VirtualHand]:
    with VirtualHand.start({"variant": "3f", "plugged": [1]}, seed=4) as h:
        h.advance(0.2)
        yield h


def test_contact_force_and_temperature_reach_the_state_stream(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    hand.faults.contact_force(1, 0, 0.011, 4.0)  # 4 N in the middle of the proximal module
    hand.faults.motor_temperature(1, 1, 70.0)
    host.pump(0.5)
    f = host.of(messages.HandState)[-1].finger(1)
    assert f is not None
    assert f.modules[0].force_mn == pytest.approx(4000, rel=0.1)
    assert f.modules[0].position_mm == pytest.approx(11.0, abs=1.5)
    assert f.joints[1].temperature_c > 60.0
    host.close()


def test_external_torque_moves_a_free_joint(hand: VirtualHand) -> None:
    host = RawHost(hand)
    host.hello()
    host.pump(0.1)
    before = host.of(messages.HandState)[-1].finger(1)
    assert before is not None
    hand.faults.external_torque(1, 0, 0.3)
    host.pump(0.5)
    after = host.of(messages.HandState)[-1].finger(1)
    assert after is not None
    assert after.joints[0].position_deg != pytest.approx(before.joints[0].position_deg, abs=0.5)
    hand.faults.external_torque(1, 0, 0.0)
    host.close()


def test_bad_fault_requests_are_refused_clearly(hand: VirtualHand) -> None:
    with pytest.raises(FaultError, match="no finger slot 5"):
        hand.faults.unplug(5)
    with pytest.raises(FaultError, match="empty"):
        hand.faults.unplug(2)
    with pytest.raises(FaultError, match="already holds"):
        hand.faults.plug(1)
    with pytest.raises(FaultError, match="transport"):
        hand.faults.disconnect_host("usb")


def test_host_link_corruption_is_survived_and_disconnects_are_sessions_ending(
    hand: VirtualHand,
) -> None:
    host = RawHost(hand)
    host.hello()
    corruptor = hand.faults.corrupt_host_link(bit_error_rate=2e-3, duration_s=0.3)
    host.pump(0.3)
    assert corruptor.bits_flipped > 0
    host.pump(0.2)
    counters = host.decoder.counters
    assert counters.crc_errors + counters.garbage_bytes > 0  # the host saw damaged frames …
    assert isinstance(host.request(messages.QueryMainVersion()), messages.MainVersion)  # … and on
    assert hand.faults.disconnect_host("tcp") == 1
    hand.advance(0.01)
    assert [s for s in hand.firmware.sessions if s.conn.transport == "tcp"] == []
    host.close()
    # The emulated USB device re-enumerates: a new pty, the same session semantics.
    old = hand.pty_server
    old_sessions = [s for s in hand.firmware.sessions if s.conn.transport == "pty"]
    assert hand.faults.disconnect_host("pty") == 1
    hand.advance(0.01)
    assert hand.pty_server is not None and hand.pty_server is not old
    assert all(s.closed for s in old_sessions)
    pty = RawHost(hand, "pty")
    assert pty.hello().product.name == "HAND_3F"
    pty.close()


def test_brownout_drops_the_fingers_and_recovery_brings_them_back(hand: VirtualHand) -> None:
    hand.faults.supply_voltage(15.0)  # below the 18 V lockout: the 12 V rail collapses
    hand.advance(0.2)
    assert hand.main.connectors[1].supply_voltage == 0.0
    assert hand.slot_state(1) is SlotState.SILENT  # detected but not answering: reported
    hand.faults.supply_voltage(24.0)
    hand.advance(0.3)
    assert hand.operational_slots() == [1]  # the ramp restarted and the finger came back


def test_virtual_time_api() -> None:
    with VirtualHand.start({"plugged": []}, seed=1, tcp=None, pty=False) as hand:
        with pytest.raises(HandStateError):
            _ = hand.url
        assert hand.run_until(lambda: hand.now >= 0.05, timeout_s=1.0)
        assert not hand.run_until(lambda: False, timeout_s=0.01)


def test_boards_on_a_python_can_channel_and_a_can_log(tmp_path: Path) -> None:
    import can

    log = tmp_path / "run.asc"
    with VirtualHand.start(
        {"variant": "2f"},
        seed=2,
        tcp=None,
        pty=False,
        can_interface="virtual",
        can_channel=f"dorahand-test-{os.getpid()}",
    ) as hand:
        hand.advance(0.3)
        assert hand.operational_slots() == [1, 2]
        with pytest.raises(HandStateError, match="modelled bus"):
            _ = hand.faults.can
    with VirtualHand.start({"plugged": [1]}, seed=2, tcp=None, pty=False, can_log=log) as hand:
        hand.advance(0.2)
    frames = [m for m in can.LogReader(str(log)) if not m.is_error_frame]
    assert len(frames) > 20
    assert {m.arbitration_id >> 4 for m in frames} >= {0x01, 0x08, 0x70}  # SYNC, telemetry, HB
