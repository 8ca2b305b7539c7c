"""``dorahand-sim`` as a user runs it: a separate process, the ready line, both transports in real
time, a clean shutdown on SIGTERM (a short real-time test)."""

from __future__ import annotations

import os
import select
import signal
import socket
import subprocess
import sys
import termios
import time
import tty
from collections.abc import Callable
from pathlib import Path

import pytest

from firmware_sim.sim_cli import build_parser, config_from_args
from protocol.host import FrameDecoder, decode_message, encode_message, messages


def _session(
    read: Callable[[int], bytes], write: Callable[[bytes], object], fd: int
) -> list[messages.Message]:
    decoder = FrameDecoder()
    write(encode_message(messages.Hello(protocol_version=1, client_name="cli-test"), 1))
    got: list[messages.Message] = []
    end = time.monotonic() + 1.5
    while time.monotonic() < end and sum(isinstance(m, messages.HandState) for m in got) < 10:
        ready, _, _ = select.select([fd], [], [], 0.1)
        if ready:
            got += [decode_message(f) for f in decoder.feed(read(65536))]
    return got


def test_sim_cli_serves_tcp_and_pty_and_stops_cleanly(tmp_path: Path) -> None:
    link = tmp_path / "DoraHand_ttyUSB"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "firmware_sim.sim_cli",
            "--tcp",
            "127.0.0.1:0",
            "--pty-link",
            str(link),
            "--variant",
            "2f",
            "--watchdog-ms",
            "0",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.startswith("dorahand-sim ready: 2F hand, tcp://127.0.0.1:")
        assert f"serial://{link}" in line
        url = next(w for w in line.split() if w.startswith("tcp://"))
        host, port = url.removeprefix("tcp://").rsplit(":", 1)
        sock = socket.create_connection((host, int(port)))
        tcp_msgs = _session(sock.recv, sock.sendall, sock.fileno())
        sock.close()
        fd = os.open(link, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(fd)
        termios.tcflush(fd, termios.TCIFLUSH)
        pty_msgs = _session(lambda n: os.read(fd, n), lambda d: os.write(fd, d), fd)
        os.close(fd)
        for got in (tcp_msgs, pty_msgs):
            welcome = next(m for m in got if isinstance(m, messages.Welcome))
            assert welcome.product.name == "HAND_2F"
            assert sum(isinstance(m, messages.HandState) for m in got) >= 10
    finally:
        proc.send_signal(signal.SIGTERM)
        code = proc.wait(10)
    assert code == 0
    assert not link.exists()  # the stable link is removed on shutdown


def test_cli_options_make_the_config() -> None:
    args = build_parser().parse_args(
        ["--variant", "2f", "--report-rate", "30", "--watchdog-ms", "0", "--unplug", "2"]
    )
    cfg = config_from_args(args)
    assert cfg.variant == "2f" and cfg.report_rate_hz == 30
    assert cfg.watchdog_timeout_s is None and cfg.plugged_slots == (1,)
    with pytest.raises(ValueError, match="no slot"):
        config_from_args(build_parser().parse_args(["--variant", "2f", "--unplug", "3"]))
