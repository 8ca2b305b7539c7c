"""Real SocketCAN: the boards on Linux ``vcan0``.

These run where the kernel has SocketCAN and ``vcan0`` exists (here: inside
``../shared/tools/vcan-run``, which ``make vcan-test`` and ``.ci/run`` use) and are skipped, with
the reason, everywhere else. Python runs 15–20× slower inside that VM: the tests stay small.
"""

from __future__ import annotations

import os
import selectors
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import can
import pytest

from firmware_sim.bus import (
    CanFrame,
    CanMedium,
    PythonCanBridge,
    PythonCanLink,
    socketcan_available,
)
from firmware_sim.firmware.drivers import Mcp2515Driver
from firmware_sim.runtime import VirtualClock
from tests.platform.conftest import make_board

AVAILABLE, WHY = socketcan_available("vcan0")
pytestmark = [
    pytest.mark.vcan,
    pytest.mark.skipif(
        not AVAILABLE, reason=f"needs SocketCAN vcan0 ({WHY}); run `make vcan-test`"
    ),
]
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def outside() -> Iterator[can.BusABC]:
    with can.Bus(interface="socketcan", channel="vcan0") as bus:
        yield bus


def _receive(
    clock: VirtualClock, driver: Mcp2515Driver, n: int, wall_s: float = 10.0
) -> list[CanFrame]:
    """Advance virtual time until ``driver`` has ``n`` frames (the kernel delivers in wall time)."""
    got: list[CanFrame] = []
    deadline = time.monotonic() + wall_s
    while len(got) < n and time.monotonic() < deadline:
        clock.advance(0.001)
        got.extend(iter(driver.receive, None))
        time.sleep(0.001)
    return got


def test_a_controller_on_vcan0_sends_and_receives(outside: can.BusABC) -> None:
    clock = VirtualClock()
    board = make_board(clock, "finger")
    with PythonCanLink.open(clock, board.chip, "socketcan", "vcan0"):
        board.driver.send(CanFrame(0x181, b"\x11\x22"))
        clock.advance(0.001)
        msg = outside.recv(timeout=5.0)
        assert msg is not None and (msg.arbitration_id, bytes(msg.data)) == (0x181, b"\x11\x22")
        outside.send(can.Message(arbitration_id=0x1F334455, data=b"\x01", is_extended_id=True))
        got = _receive(clock, board.driver, 1)
        assert got == [CanFrame(0x1F334455, b"\x01", is_extended=True)]


def test_medium_mirrored_to_vcan0_is_seen_by_candump(outside: can.BusABC) -> None:
    candump = _start_candump()
    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=500_000)
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    with PythonCanBridge(medium, interface="socketcan", channel="vcan0"):
        for k in range(3):
            a.driver.send(CanFrame(0x300 + k, bytes([k])))
            clock.advance(0.002)
        outside.send(can.Message(arbitration_id=0x77, data=b"\xee", is_extended_id=False))
        got = _receive(clock, b.driver, 4)
    lines = _stop_candump(candump)
    assert [CanFrame(0x300 + k, bytes([k])) for k in range(3)] + [CanFrame(0x77, b"\xee")] == got
    assert [_frame_part(line) for line in lines] == ["300#00", "301#01", "302#02", "077#EE"]


def test_two_board_processes_exchange_frames_while_candump_records() -> None:
    candump = _start_candump()
    node = [sys.executable, "-m", "firmware_sim.bus.echo_node", "-i", "socketcan", "-c", "vcan0"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    echo = subprocess.Popen(
        [*node, "--role", "echo", "--count", "3", "--timeout", "120"],
        stdout=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env=env,
    )
    try:
        assert _wait_for_line(echo, "ready", 120.0), "the echo board never came up"
        ping = subprocess.run(
            [*node, "--role", "ping", "--count", "3", "--period", "0.05", "--timeout", "120"],
            capture_output=True,
            text=True,
            timeout=180,
            check=False,
            cwd=REPO,
            env=env,
        )
        assert ping.returncode == 0, ping.stderr
        assert echo.wait(timeout=60) == 0
    finally:
        if echo.poll() is None:
            echo.kill()
    lines = _stop_candump(candump)
    frames = [_frame_part(line) for line in lines]
    # each request from the ping board is followed by the echo board's reply, on the real bus
    assert frames == [
        "100#00A5FF",
        "180#00A5FF",
        "100#01A5FE",
        "180#01A5FE",
        "100#02A5FD",
        "180#02A5FD",
    ]


# ---- candump ------------------------------------------------------------------------------------


def _start_candump() -> subprocess.Popen[str]:
    exe = shutil.which("candump")
    if exe is None:
        pytest.skip("candump (can-utils) is not installed")
    proc = subprocess.Popen([exe, "-L", "vcan0"], stdout=subprocess.PIPE, text=True)
    time.sleep(0.3)  # let it bind before the first frame
    return proc


def _stop_candump(proc: subprocess.Popen[str]) -> list[str]:
    time.sleep(0.3)
    proc.terminate()
    out, _ = proc.communicate(timeout=10)
    return [line for line in out.splitlines() if line.strip()]


def _frame_part(line: str) -> str:
    """``(1700000000.123456) vcan0 123#DEAD`` → ``123#DEAD``."""
    return line.rsplit(maxsplit=1)[-1]


def _wait_for_line(proc: subprocess.Popen[str], text: str, timeout_s: float) -> bool:
    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if sel.select(timeout=max(0.0, deadline - time.monotonic())):
            line = proc.stdout.readline()
            if not line:
                return False
            if line.strip() == text:
                return True
    return False
