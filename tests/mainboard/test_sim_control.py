"""The emulator's control channel (firmware_sim.sim_control) and its proxies (sim_remote), served
here by a virtual-time hand: every fault a HIL test uses goes over JSON lines on loopback, bad
requests get a clear refusal, and the channel never listens beyond loopback."""

from __future__ import annotations

import json
import socket
from collections.abc import Iterator

import pytest

from firmware_sim.assembly.hand import VirtualHand
from firmware_sim.faults import FaultError
from firmware_sim.plant.contact import SpringObstacle
from firmware_sim.sim_control import ControlClient, ControlServer, RemoteError
from firmware_sim.sim_remote import RemoteFaults


@pytest.fixture
def served() -> Iterator[tuple[VirtualHand, ControlClient]]:
    with VirtualHand.start({"variant": "3f", "plugged": [1, 2]}, seed=2, tcp=None, pty=False) as h:
        h.advance(0.4)
        server = ControlServer(h, "127.0.0.1:0")
        server.start()
        client = ControlClient(server.address)
        try:
            yield h, client
        finally:
            client.close()
            server.close()


def test_hello_names_the_hand(served: tuple[VirtualHand, ControlClient]) -> None:
    _hand, client = served
    info = client.call("hello")
    assert info["variant"] == "3f" and info["finger_slots"] == [1, 2, 3]
    assert info["plugged"] == [1, 2]
    assert client.call("operational_slots") == [1, 2]


def test_hot_swap_through_the_proxy_moves_the_same_finger(
    served: tuple[VirtualHand, ControlClient],
) -> None:
    hand, client = served
    faults = RemoteFaults(client)
    finger = faults.unplug(2)
    assert hand.faults.finger(2) is None
    assert faults.plug(3, finger) == finger
    moved = hand.faults.finger(3)
    assert moved is not None and moved.name == finger.name
    hand.advance(0.4)
    assert hand.operational_slots() == [1, 3]
    with pytest.raises(FaultError, match="slot 3 already holds a finger"):
        faults.plug(3)
    with pytest.raises(FaultError, match="no finger slot 9"):
        faults.unplug(9)


def test_plant_faults_reach_the_plant(served: tuple[VirtualHand, ControlClient]) -> None:
    hand, client = served
    faults = RemoteFaults(client)
    board = hand.faults.finger(1)
    assert board is not None
    plant = board.plant
    remote = faults.finger(1)
    assert remote is not None
    obstacle = SpringObstacle(0, 0.011, touch_angles_rad=(0.3, 0.0))
    remote.plant.add_contact_source(obstacle)
    assert len(plant._sources) == 1
    remote.plant.remove_contact_source(obstacle)
    assert not plant._sources
    remote.plant.joints[0].thermal.ambient_c = 55.0
    assert plant.joints[0].thermal.ambient_c == 55.0
    assert remote.plant.joints[0].thermal.ambient_c == 55.0
    faults.motor_temperature(1, 1, 80.0)
    assert plant.joints[1].thermal.temperature_c == 80.0
    faults.external_torque(1, 0, 0.4)
    hand.advance(0.05)
    assert remote.plant.joints[0].angle_rad == plant.joints[0].angle_rad != 0.0


def test_a_can_fault_handle_counts_and_cancels(served: tuple[VirtualHand, ControlClient]) -> None:
    hand, client = served
    handle = RemoteFaults(client).can.corrupt(sender="slot1", count=None)
    hand.advance(0.05)
    assert handle.active and handle.hits > 0
    handle.cancel()
    assert not handle.active


def test_bad_requests_are_refused_and_the_channel_goes_on(
    served: tuple[VirtualHand, ControlClient],
) -> None:
    hand, client = served
    with pytest.raises(RemoteError, match="unknown operation 'explode'"):
        client.call("explode")
    with pytest.raises(RemoteError, match="TypeError"):
        client.call("unplug", slot=1, force=True)
    with pytest.raises(RemoteError, match="match: a CAN id"):
        client.call("can", method="corrupt", match="0x123")
    with pytest.raises(RemoteError, match="virtual time"):
        client.call("timing")
    host, port = client.address.split(":")
    with socket.create_connection((host, int(port)), timeout=5) as raw:
        raw.sendall(b"this is not json\n[1, 2]\n")
        f = raw.makefile("rb")
        first, second = json.loads(f.readline()), json.loads(f.readline())
    assert first["ok"] is False and "not a JSON request" in first["message"]
    assert second["ok"] is False and "JSON object" in second["message"]
    assert client.call("operational_slots") == [1, 2]
    assert hand.faults.finger(1) is not None  # nothing happened to the hand


def test_the_channel_listens_on_loopback_only() -> None:
    with (
        VirtualHand({"plugged": []}, tcp=None, pty=False) as hand,
        pytest.raises(ValueError, match="loopback only"),
    ):
        ControlServer(hand, "0.0.0.0:0")
