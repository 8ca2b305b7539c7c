"""The Bus page's monitor fed by the in-process emulator's CAN medium (tools.studio --in-process):
frames decoded with the project's DBC, load per message kind, error states per node."""

from __future__ import annotations

import can
import pytest

from firmware_sim.assembly.hand import VirtualHand
from host_sdk.studio.bus import BusMonitor
from protocol.can.busload import frame_bits
from tools.studio import _bus_of


def test_the_emulators_bus_decoded_with_the_dbc_and_its_nodes_error_states() -> None:
    with VirtualHand.start({"variant": "3f"}, seed=1) as sim:
        monitor = _bus_of(sim)
        sim.advance(0.3)
        snap = monitor.snapshot()
        names = {m["name"] for m in snap["messages"]}
        assert {"SYNC", "TELEMETRY_POS_1", "TELEMETRY_POS_2", "TELEMETRY_POS_3"} <= names
        pos = next(m for m in snap["messages"] if m["name"] == "TELEMETRY_POS_1")
        assert {"angle_j0", "angle_j1"} <= set(pos["signals"])
        assert snap["error_frames"] == 0
        sim.advance(1.2)  # a window of bus time for the rates
        snap = monitor.snapshot()
        sync = next(m for m in snap["messages"] if m["name"] == "SYNC")
        assert sync["rate_hz"] == pytest.approx(100.0, rel=0.05)  # comm.telemetry_rate_hz
        assert snap["load_pct"] > 0
        states = {n["name"]: n["state"] for n in snap["nodes"]}
        assert states == dict.fromkeys(("main", "slot1", "slot2", "slot3"), "error-active")
        sim.faults.can.corrupt(sender="slot1", count=20)
        sim.advance(0.1)
        snap = monitor.snapshot()
        assert snap["error_frames"] == 20
        slot1 = next(n for n in snap["nodes"] if n["name"] == "slot1")
        assert slot1["tec"] > 100  # +8 per error as transmitter, -1 per success (CAN 2.0)


def test_load_counts_unstuffed_frame_bits_and_unknown_ids_are_named() -> None:
    monitor = BusMonitor(1_000_000)
    for _ in range(10):
        monitor.on_message(can.Message(arbitration_id=0x7FF, data=bytes(8), is_extended_id=False))
    monitor.on_message(can.Message(is_error_frame=True))
    snap = monitor.snapshot()
    (msg,) = snap["messages"]
    assert msg["name"] == "0x7FF" and msg["signals"] == "not in the DBC"
    assert msg["count"] == 10 and snap["error_frames"] == 1
    assert frame_bits(8, worst_case=False) == 111
    with pytest.raises(ValueError, match="bit rate"):
        BusMonitor(0)


def test_the_api_serves_the_bus_where_the_target_exposes_it() -> None:
    from fastapi.testclient import TestClient

    from host_sdk.hand import Hand
    from host_sdk.studio.app import create_app
    from host_sdk.studio.studio import Studio
    from protocol.can.codec import encode
    from tests.sdk.fake_hand_peer import FakeHandPeer

    monitor = BusMonitor(1_000_000, source="a test bus")
    arbitration_id, data = encode("SYNC", {"sequence": 7, "time_us": 1000})
    monitor.on_message(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))
    with FakeHandPeer() as peer, Hand.connect(peer.url, control="watch") as hand:
        studio = Studio(hand, bus=monitor)
        try:
            with TestClient(create_app(studio)) as c:
                bus = c.get("/api/bus").json()
        finally:
            studio.close()
    assert bus["available"] is True and bus["source"] == "a test bus"
    (sync,) = bus["messages"]
    assert sync["name"] == "SYNC" and sync["signals"]["sequence"] == 7.0
