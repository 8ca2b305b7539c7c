"""The pty and TCP byte-stream servers: delivery, several clients, vanishing peers, raw pty."""

from __future__ import annotations

import os
import socket
import termios
import threading
import time
from pathlib import Path

import pytest
import serial

from firmware_sim.hostlink import (
    Connection,
    PtyServer,
    TcpServer,
    is_loopback,
    parse_host_port,
)
from firmware_sim.hostlink.connection import Overflow
from firmware_sim.runtime import RealTimeClock, VirtualClock
from protocol.host import (
    PROTOCOL_VERSION,
    FrameDecoder,
    RejectCode,
    decode_message,
    encode_message,
    messages,
)

ALL_BYTES = bytes(range(256))


class Echo:
    """A session that echoes every byte back, and records what it saw."""

    instances: list[Echo]

    def __init__(self, conn: Connection, log: list[Echo]) -> None:
        self.conn = conn
        self.data = bytearray()
        self.closed = False
        log.append(self)

    def on_data(self, data: bytes) -> None:
        self.data += data
        if data == b"boom":
            raise RuntimeError("a firmware bug")
        self.conn.send(data)

    def on_close(self) -> None:
        self.closed = True


def recv_exactly(sock: socket.socket, n: int, timeout: float = 2.0) -> bytes:
    sock.settimeout(timeout)
    buf = b""
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            break
        buf += chunk
    return buf


def test_tcp_in_virtual_time_echoes_every_byte_value() -> None:
    clock = VirtualClock()
    sessions: list[Echo] = []
    with TcpServer(lambda c: Echo(c, sessions), clock, port=0) as server:
        assert server.url.startswith("tcp://127.0.0.1:")
        client = socket.create_connection(server.address)
        client.sendall(ALL_BYTES)
        clock.advance(0.005)
        assert recv_exactly(client, 256) == ALL_BYTES
        assert sessions[0].conn.transport == "tcp"
        client.close()
        clock.advance(0.005)
        assert sessions[0].closed
        assert server.connections == []


def test_tcp_serves_several_clients_each_its_own_session() -> None:
    clock = VirtualClock()
    sessions: list[Echo] = []
    with TcpServer(lambda c: Echo(c, sessions), clock, port=0) as server:
        clients = [socket.create_connection(server.address) for _ in range(3)]
        clock.advance(0.003)
        for i, c in enumerate(clients):
            c.sendall(bytes([i]) * 10)
        clock.advance(0.003)
        for i, c in enumerate(clients):
            assert recv_exactly(c, 10) == bytes([i]) * 10
        assert len(sessions) == 3
        # One vanishes abruptly (RST): the others carry on.
        clients[0].setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\0\0\0\0\0\0\0")
        clients[0].close()
        clock.advance(0.003)
        clients[1].sendall(b"still")
        clock.advance(0.003)
        assert recv_exactly(clients[1], 5) == b"still"
        assert sessions[0].closed and not sessions[1].closed
        for c in clients[1:]:
            c.close()


def test_a_session_that_raises_costs_only_its_connection() -> None:
    clock = VirtualClock()
    sessions: list[Echo] = []
    with TcpServer(lambda c: Echo(c, sessions), clock, port=0) as server:
        a = socket.create_connection(server.address)
        b = socket.create_connection(server.address)
        clock.advance(0.003)
        a.sendall(b"boom")
        clock.advance(0.003)
        a.settimeout(1.0)
        assert a.recv(10) == b""  # closed by the server
        b.sendall(b"ok")
        clock.advance(0.003)
        assert recv_exactly(b, 2) == b"ok"
        a.close()
        b.close()


def test_a_client_that_never_reads_is_disconnected_not_waited_for() -> None:
    clock = VirtualClock()
    sessions: list[Echo] = []
    with TcpServer(lambda c: Echo(c, sessions), clock, port=0) as server:
        client = socket.create_connection(server.address)
        client.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        clock.advance(0.003)
        conn = sessions[0].conn
        conn.backlog_bytes = 64 * 1024
        for _ in range(4000):  # 16 MB: more than the kernel's socket buffers hold
            conn.send(b"x" * 4096)  # never blocks
        clock.advance(0.003)
        assert conn.closed and sessions[0].closed
        client.close()


def read_until_eof(sock: socket.socket, clock: VirtualClock, wall_s: float = 3.0) -> bytes:
    """Everything ``sock`` receives until the server closes it, advancing the clock meanwhile."""
    sock.setblocking(False)
    got = b""
    end = time.monotonic() + wall_s
    while time.monotonic() < end:
        clock.advance(0.001)
        try:
            chunk = sock.recv(4096)
        except BlockingIOError:
            time.sleep(0.002)
            continue
        if not chunk:
            return got
        got += chunk
    raise AssertionError(f"the server did not close the connection; got {got!r}")


def test_a_client_beyond_max_clients_is_refused_with_a_reason() -> None:
    clock = VirtualClock()
    sessions: list[Echo] = []
    with TcpServer(lambda c: Echo(c, sessions), clock, port=0, max_clients=1) as server:
        a = socket.create_connection(server.address)
        clock.advance(0.003)
        b = socket.create_connection(server.address)
        b.sendall(encode_message(messages.Hello(PROTOCOL_VERSION, "late"), 77))
        frames = FrameDecoder().feed(read_until_eof(b, clock))
        assert len(frames) == 1
        reject = decode_message(frames[0])
        assert isinstance(reject, messages.Reject)
        assert reject.code is RejectCode.BUSY
        assert (reject.ref_seq, reject.ref_type) == (77, messages.Hello.TYPE)
        assert "at most 1 clients" in reject.reason
        assert server.refused == 1 and len(sessions) == 1
        # a client that says nothing is told too, unasked, then closed (not reset)
        c = socket.create_connection(server.address)
        (frame,) = FrameDecoder().feed(read_until_eof(c, clock))
        assert isinstance(decode_message(frame), messages.Reject)
        a.close()
        b.close()
        c.close()


def test_tcp_threaded_with_the_real_time_clock() -> None:
    clock = RealTimeClock(spin_s=0)
    sessions: list[Echo] = []
    server = TcpServer(lambda c: Echo(c, sessions), clock, port=0)
    server.start()
    runner = threading.Thread(target=clock.run_forever)
    runner.start()
    try:
        client = socket.create_connection(server.address)
        client.sendall(ALL_BYTES)
        assert recv_exactly(client, 256) == ALL_BYTES
        client.close()
        deadline = time.monotonic() + 2.0
        while not (sessions and sessions[0].closed) and time.monotonic() < deadline:
            time.sleep(0.005)
        assert sessions[0].closed
    finally:
        server.close()
        clock.stop()
        runner.join(2.0)


def test_pty_is_raw_from_the_start_and_carries_every_byte(tmp_path: Path) -> None:
    clock = VirtualClock()
    sessions: list[Echo] = []
    link = tmp_path / "DoraHand_ttyUSB"
    with PtyServer(lambda c: Echo(c, sessions), clock, link=link) as server:
        assert link.is_symlink() and os.readlink(link) == server.slave_path
        assert server.url == f"serial://{link}"
        clock.advance(0.002)
        # Raw before any client configures the port: no echo, no line discipline.
        plain = os.open(server.slave_path, os.O_RDWR | os.O_NOCTTY)
        lflag = termios.tcgetattr(plain)[3]
        assert not lflag & (termios.ECHO | termios.ICANON | termios.ISIG)
        sessions[0].conn.send(b"\r\n\x03early")
        assert os.read(plain, 8) == b"\r\n\x03early"
        os.close(plain)
        # pyserial discards stale input when it opens the port.
        sessions[0].conn.send(b"stale")
        port = serial.Serial(str(link), baudrate=2_000_000, timeout=1.0)
        port.write(ALL_BYTES)
        # The kernel hands the bytes to the master side asynchronously: poll (virtual 2 ms
        # steps) until they are there, for at most 2 s of wall time.
        deadline = time.monotonic() + 2.0
        while len(sessions[0].data) < len(ALL_BYTES) and time.monotonic() < deadline:
            clock.advance(0.002)
            time.sleep(0.001)
        assert bytes(sessions[0].data) == ALL_BYTES
        assert port.read(256) == ALL_BYTES
        port.close()
        # No client: reads on the master do not fail (we hold the slave), the session lives on.
        clock.advance(0.01)
        assert not sessions[0].closed
    assert not link.exists() and sessions[0].closed


def test_pty_link_refuses_to_replace_a_regular_file(tmp_path: Path) -> None:
    target = tmp_path / "not-a-link"
    target.write_text("keep me")
    server = PtyServer(lambda c: Echo(c, []), VirtualClock(), link=target)
    with pytest.raises(FileExistsError):
        server.start()
    server.close()
    assert target.read_text() == "keep me"


def test_pty_nobody_reads_drops_oldest_frames_and_never_blocks() -> None:
    clock = VirtualClock()
    sessions: list[Echo] = []
    with PtyServer(lambda c: Echo(c, sessions), clock):
        clock.advance(0.002)
        conn = sessions[0].conn
        assert conn.overflow is Overflow.DROP_OLDEST
        for _ in range(300):
            conn.send(b"y" * 1000)
            clock.advance(0.001)
        assert conn.dropped_bytes > 0 and not conn.closed
        assert conn.pending_bytes <= conn.backlog_bytes + 1000


def test_address_parsing() -> None:
    assert parse_host_port("127.0.0.1:2020") == ("127.0.0.1", 2020)
    assert parse_host_port(":0") == ("127.0.0.1", 0)
    assert parse_host_port("0.0.0.0") == ("0.0.0.0", 2020)
    assert parse_host_port("[::1]:3000") == ("::1", 3000)
    for bad in ("", "host:port", "1.2.3.4:70000"):
        with pytest.raises(ValueError):
            parse_host_port(bad)
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0")
