"""Transports over real links: a pty pair (the emulator's USB CDC), a loopback TCP socket, memory.

One contract, run against every transport: bytes arrive intact and in order, a read times out
with b"", the peer closing gives ConnectionLost, close() from another thread wakes a reader.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import tty
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import pytest

from host_sdk.errors import ConnectionFailed, ConnectionLost, TransportError
from host_sdk.transports import LoopbackTransport, MemoryTransport, Transport, open_transport


@dataclass
class Link:
    """A transport under test and the far end as two plain functions."""

    transport: Transport
    peer_send: Callable[[bytes], None]
    peer_recv: Callable[[int], bytes]
    peer_close: Callable[[], None]


def _pty_link() -> Iterator[Link]:
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    t = open_transport(path)
    os.close(slave)  # the transport holds its own descriptor

    def recv(n: int) -> bytes:
        out = b""
        deadline = time.monotonic() + 2
        while len(out) < n and time.monotonic() < deadline:
            out += os.read(master, n - len(out))
        return out

    closed: list[int] = []

    def close() -> None:
        if not closed:
            closed.append(1)
            os.close(master)

    def send(data: bytes) -> None:
        os.write(master, data)

    yield Link(t, send, recv, close)
    t.close()
    close()


def _tcp_link() -> Iterator[Link]:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    t = open_transport(f"tcp://127.0.0.1:{port}")
    conn, _ = server.accept()
    server.close()

    def recv(n: int) -> bytes:
        out = b""
        conn.settimeout(2)
        while len(out) < n:
            chunk = conn.recv(n - len(out))
            if not chunk:
                break
            out += chunk
        return out

    yield Link(t, conn.sendall, recv, conn.close)
    t.close()
    conn.close()


def _memory_link() -> Iterator[Link]:
    a, b = MemoryTransport.pair()

    def recv(n: int) -> bytes:
        out = b""
        while len(out) < n:
            out += b.read(n - len(out), timeout=2)
        return out

    yield Link(a, b.write, recv, b.close)
    a.close()
    b.close()


@pytest.fixture(params=["pty", "tcp", "memory"])
def link(request: pytest.FixtureRequest) -> Iterator[Link]:
    factory = {"pty": _pty_link, "tcp": _tcp_link, "memory": _memory_link}[request.param]
    yield from factory()


def _read_exactly(t: Transport, n: int) -> bytes:
    out = b""
    deadline = time.monotonic() + 2
    while len(out) < n and time.monotonic() < deadline:
        out += t.read(n - len(out), timeout=0.5)
    return out


def test_every_byte_value_arrives_intact_both_ways(link: Link) -> None:
    data = bytes(range(256)) * 4
    link.peer_send(data)
    assert _read_exactly(link.transport, len(data)) == data
    link.transport.write(data)
    assert link.peer_recv(len(data)) == data
    assert link.transport.bytes_read == len(data) == link.transport.bytes_written


def test_read_times_out_with_empty_bytes(link: Link) -> None:
    t0 = time.monotonic()
    assert link.transport.read(16, timeout=0.05) == b""
    assert 0.04 <= time.monotonic() - t0 < 1.0


def test_read_respects_max_bytes(link: Link) -> None:
    link.peer_send(b"abcdefgh")
    first = _read_exactly(link.transport, 3)
    assert first == b"abc"
    assert _read_exactly(link.transport, 5) == b"defgh"


def test_peer_closing_is_connection_lost(link: Link) -> None:
    link.peer_close()
    with pytest.raises(ConnectionLost):
        for _ in range(20):
            link.transport.read(16, timeout=0.1)
    assert not link.transport.is_open
    with pytest.raises(ConnectionLost, match="closed"):
        link.transport.write(b"x")


def test_close_from_another_thread_wakes_a_blocked_reader(link: Link) -> None:
    errors: list[BaseException] = []

    def reader() -> None:
        try:
            link.transport.read(16, timeout=None)
        except ConnectionLost as exc:
            errors.append(exc)

    th = threading.Thread(target=reader)
    th.start()
    time.sleep(0.05)
    link.transport.close()
    th.join(2)
    assert not th.is_alive()
    assert len(errors) == 1 and isinstance(errors[0], ConnectionLost)


def test_transport_is_a_context_manager_and_close_is_idempotent(link: Link) -> None:
    with link.transport as t:
        assert t.is_open
    assert not link.transport.is_open
    link.transport.close()
    with pytest.raises(TransportError, match="already opened"):
        link.transport.open()


def test_bad_read_arguments_are_value_errors(link: Link) -> None:
    with pytest.raises(ValueError):
        link.transport.read(0)
    with pytest.raises(ValueError):
        link.transport.read(1, timeout=-1)


def test_loopback_reads_back_what_it_writes() -> None:
    with open_transport("loop://") as t:
        assert isinstance(t, LoopbackTransport)
        t.write(b"\x00\xa5\xff")
        assert t.read(10, timeout=0.5) == b"\x00\xa5\xff"


def test_refused_tcp_connection_says_what_to_check() -> None:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with pytest.raises(ConnectionFailed, match=r"nothing listens on tcp://127\.0\.0\.1:\d+"):
        open_transport(f"tcp://127.0.0.1:{port}")


def test_missing_serial_device_says_so(tmp_path: os.PathLike[str]) -> None:
    with pytest.raises(ConnectionFailed, match="no such device"):
        open_transport(os.path.join(tmp_path, "no-such-tty"))


def test_connection_errors_are_also_builtin_connection_errors() -> None:
    assert issubclass(ConnectionFailed, ConnectionError)
    assert issubclass(ConnectionLost, ConnectionError)
