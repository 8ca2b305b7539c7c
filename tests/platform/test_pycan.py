"""python-can at the edges: a controller straight on a python-can bus, a medium bridged to one,
recording and replay in python-can's .asc and .blf formats, the plain SocketCAN error."""

import itertools
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from firmware_sim.bus import (
    BusRecorder,
    CanFrame,
    CanMedium,
    PythonCanBridge,
    PythonCanLink,
    SocketCanUnavailable,
    frame_bits,
    open_bus,
    replay,
    socketcan_available,
)
from firmware_sim.runtime import VirtualClock
from tests.platform.conftest import make_board

_channels = itertools.count()


@pytest.fixture
def channel() -> str:
    return f"platform-test-{next(_channels)}"


@pytest.fixture
def outside(channel: str) -> Iterator[can.BusABC]:
    """The "outside world": a plain python-can virtual bus on the test's channel."""
    with can.Bus(interface="virtual", channel=channel) as bus:
        yield bus


def test_a_controller_runs_directly_on_a_python_can_bus(
    clock: VirtualClock, channel: str, outside: can.BusABC
) -> None:
    board = make_board(clock, "finger1")
    with PythonCanLink.open(clock, board.chip, "virtual", channel) as link:
        frame = CanFrame(0x181, b"\x01\x02\x03")
        assert board.driver.send(frame)
        clock.advance(frame_bits(frame) * 2e-6 / 2)
        assert outside.recv(timeout=0) is None  # still on the wire at 500 kbit/s
        clock.advance(0.001)
        msg = outside.recv(timeout=0)
        assert msg is not None
        assert CanFrame.from_message(msg) == frame
        outside.send(can.Message(arbitration_id=0x201, data=b"\xaa", is_extended_id=False))
        clock.advance(0.001)
        assert board.driver.receive() == CanFrame(0x201, b"\xaa")
        # bad input from outside (an FD frame) is dropped with a warning, nothing breaks
        outside.send(can.Message(arbitration_id=0x202, data=bytes(12), is_fd=True))
        outside.send(can.Message(arbitration_id=0x203, data=b"\x01", is_extended_id=False))
        clock.advance(0.001)
        assert board.driver.receive() == CanFrame(0x203, b"\x01")
        assert link.sent == 1 and link.received == 2


def test_two_boards_share_a_virtual_python_can_channel(clock: VirtualClock, channel: str) -> None:
    a, b = make_board(clock, "a"), make_board(clock, "b")
    with (
        PythonCanLink.open(clock, a.chip, "virtual", channel),
        PythonCanLink.open(clock, b.chip, "virtual", channel),
    ):
        for k in range(5):
            assert a.driver.send(CanFrame(0x100, bytes([k])))
            clock.advance(0.001)
        clock.advance(0.01)
        assert [f.data[0] for f in iter(b.driver.receive, None)] == list(range(5))


def test_bridge_mirrors_the_medium_and_injects_outside_frames(
    clock: VirtualClock, channel: str, outside: can.BusABC
) -> None:
    medium = CanMedium(clock, bitrate=500_000)
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    with PythonCanBridge(medium, interface="virtual", channel=channel) as bridge:
        a.driver.send(CanFrame(0x10, b"\x01"))
        clock.advance(0.01)
        msg = outside.recv(timeout=0)
        assert msg is not None and (msg.arbitration_id, bytes(msg.data)) == (0x10, b"\x01")
        outside.send(can.Message(arbitration_id=0x20, data=b"\x02", is_extended_id=False))
        clock.advance(0.01)
        assert b.driver.receive() == CanFrame(0x10, b"\x01")
        assert b.driver.receive() == CanFrame(0x20, b"\x02")
        assert a.driver.receive() == CanFrame(0x20, b"\x02")
        assert outside.recv(timeout=0) is None  # an injected frame is not echoed back out
        assert (bridge.mirrored, bridge.injected) == (1, 1)
        assert medium.stats.per_node["python-can"].tx_frames == 1
    assert "python-can" not in medium.nodes


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_record_and_replay_with_python_can_log_formats(
    clock: VirtualClock, tmp_path: Path, suffix: str
) -> None:
    medium = CanMedium(clock, bitrate=500_000)
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    path = tmp_path / f"run{suffix}"
    sent = [
        CanFrame(0x100, b"\x01\x02"),
        CanFrame(0x1ABCDE, b"\xff" * 8, is_extended=True),
        CanFrame(0x7FF, is_remote=True, dlc=2),
    ]
    with BusRecorder(medium, path) as rec:
        for frame in sent:
            a.driver.send(frame)
            clock.advance(0.002)
        assert rec.frames == 3
    messages = list(can.LogReader(path))
    assert [CanFrame.from_message(m) for m in messages] == sent
    eof = [k * 0.002 + (frame_bits(f) - 3) * 2e-6 for k, f in enumerate(sent)]  # µs in the file
    relative = [m.timestamp - messages[0].timestamp for m in messages]
    assert relative == pytest.approx([t - eof[0] for t in eof], abs=2e-6)
    # replay into a fresh bus: same frames, same spacing
    clock2 = VirtualClock()
    medium2 = CanMedium(clock2, bitrate=500_000)
    listener = make_board(clock2, "listener")
    medium2.attach(listener.chip)
    seen: list[can.Message] = []
    medium2.add_listener(seen.append)
    player = replay(medium2, path)
    clock2.advance(0.01)
    assert player.done and player.sent == 3
    assert [CanFrame.from_message(m) for m in seen] == sent
    gaps = [y.timestamp - x.timestamp for x, y in itertools.pairwise(seen)]
    recorded = [y.timestamp - x.timestamp for x, y in itertools.pairwise(messages)]
    assert gaps == pytest.approx(recorded, abs=2e-6)
    assert [f for f in iter(listener.driver.receive, None)] == sent


def test_socketcan_failure_says_so_in_plain_words() -> None:
    available, why = socketcan_available("vcan0")
    if available:
        pytest.skip("this machine has SocketCAN; the error path cannot be seen here")
    with pytest.raises(SocketCanUnavailable, match=r"no SocketCAN|does not exist"):
        open_bus("socketcan", "vcan0")
    assert why


def test_open_bus_takes_python_can_configuration_from_the_environment(
    monkeypatch: pytest.MonkeyPatch, channel: str
) -> None:
    monkeypatch.setenv("CAN_INTERFACE", "virtual")
    monkeypatch.setenv("CAN_CHANNEL", channel)
    with open_bus() as bus:
        assert bus.channel_info.endswith(channel) or channel in str(bus.channel_info)
