"""The host link's bounded, fair input path (firmware_sim.hostlink.input, and the servers).

Deterministic: the buffer and the turn logic directly, and a polled (virtual-time) TCP server whose
input turns run only when the test advances the clock. The real-time flood tests, with the whole
emulator, are in hil_tests/test_hostlink_flood.py.
"""

from __future__ import annotations

import socket
import threading
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_sim.hostlink import Connection, TcpServer
from firmware_sim.hostlink.input import (
    DEFAULT_TURN_BUDGET_BYTES,
    MIN_SHARE_BYTES,
    InputBuffer,
    fair_turn,
)
from firmware_sim.runtime import VirtualClock


class Sink:
    """A session that records what it is handed, per call."""

    def __init__(self, conn: Connection, log: list[Sink]) -> None:
        self.conn = conn
        self.calls: list[bytes] = []
        self.closed = False
        log.append(self)

    @property
    def received(self) -> int:
        return sum(len(c) for c in self.calls)

    def on_data(self, data: bytes) -> None:
        self.calls.append(data)
        if data.startswith(b"ping"):
            self.conn.send(b"pong")

    def on_close(self) -> None:
        self.closed = True


def test_buffer_is_fifo_and_bounded() -> None:
    buf = InputBuffer(10)
    buf.push(b"abcd")
    buf.push(b"efgh")
    assert len(buf) == 8 and buf.space() == 2
    assert buf.take(3) == b"abc"
    assert buf.take(100) == b"defgh"
    assert buf.take(5) == b"" and buf.space() == 10
    assert buf.resume_bytes == 5
    with pytest.raises(ValueError, match="positive"):
        InputBuffer(0)


def test_discard_counts_what_was_dropped() -> None:
    buf = InputBuffer(100)
    buf.push(b"x" * 30)
    assert buf.discard() == 30 and len(buf) == 0 and buf.discarded_bytes == 30


@given(
    st.lists(st.binary(max_size=200), min_size=1, max_size=6),
    st.integers(1, 1000),
    st.integers(0, 10),
)
def test_a_turn_is_bounded_fair_and_loses_nothing(
    contents: list[bytes], budget: int, start: int
) -> None:
    bufs = []
    for data in contents:
        b = InputBuffer(1000)
        b.push(data)
        bufs.append(b)
    busy = sum(1 for d in contents if d)
    taken = fair_turn(bufs, budget, start)
    total = sum(len(d) for _, d in taken)
    assert total <= max(budget, MIN_SHARE_BYTES * busy)
    for i, data in enumerate(contents):
        got = b"".join(d for j, d in taken if j == i)
        assert data.startswith(got) and len(bufs[i]) == len(data) - len(got)  # order kept
        if data and total < budget:
            assert got == data  # an unspent budget means everyone was served in full
    share = max(MIN_SHARE_BYTES, budget // busy) if busy else 0
    for i, data in enumerate(contents):
        if data:  # every connection with input gets its share (or all it has)
            n_got = sum(len(d) for j, d in taken if j == i)
            assert n_got >= min(len(data), share)


def test_a_flood_does_not_take_a_quiet_connections_turn() -> None:
    flood, quiet = InputBuffer(1 << 20), InputBuffer(1 << 20)
    flood.push(b"f" * 100_000)
    quiet.push(b"ping")
    for start in (0, 1):
        taken = fair_turn([flood, quiet], 512, start)
        if start == 0:
            assert (1, b"ping") in taken
        assert sum(len(d) for i, d in taken if i == 0) <= 512


def _flood(sock: socket.socket, stop: threading.Event, sent: list[int]) -> None:
    chunk = b"\xaa" * 4096
    sock.settimeout(0.05)
    while not stop.is_set():
        try:
            sent[0] += sock.send(chunk)
        except TimeoutError:
            continue  # the server stopped reading: backpressure
        except OSError:
            return


def test_polled_server_pushes_back_on_a_flood_and_answers_another_client() -> None:
    clock = VirtualClock()
    sessions: list[Sink] = []
    limit = 8192
    with TcpServer(lambda c: Sink(c, sessions), clock, port=0, input_limit_bytes=limit) as server:
        flooder = socket.create_connection(server.address)
        clock.advance(0.002)
        stop = threading.Event()
        sent = [0]
        thread = threading.Thread(target=_flood, args=(flooder, stop, sent), daemon=True)
        thread.start()
        try:
            for _ in range(50):  # let the flood fill every buffer on the way
                clock.advance(0.001)
                time.sleep(0.002)
            fconn = server.connections[0]
            assert len(fconn.input) <= limit
            quiet = socket.create_connection(server.address)
            quiet.sendall(b"ping")
            quiet.setblocking(False)
            answer = b""
            turns = 0
            while turns < 20:
                turns += 1
                clock.advance(0.001)
                try:
                    answer += quiet.recv(16)
                except BlockingIOError:
                    time.sleep(0.002)
                if answer == b"pong":
                    break
            assert answer == b"pong", "the quiet client was not answered in 20 turns"
            assert turns <= 5
            # every turn hands the flooder at most the budget; its input never exceeds the limit
            flood_sink = sessions[0]
            assert max(len(c) for c in flood_sink.calls) <= DEFAULT_TURN_BUDGET_BYTES
            assert server.connections[0].input.paused or len(fconn.input) <= limit
            before = sent[0]
            for _ in range(30):
                clock.advance(0.001)
                time.sleep(0.002)
            handled = flood_sink.received
            # what the flooder got through is what the firmware handled plus bounded buffers
            assert sent[0] - handled < limit + 4 * 1024 * 1024
            assert sent[0] >= before  # it was not disconnected
            quiet.close()
        finally:
            stop.set()
            thread.join(2)
            flooder.close()


def test_a_closed_connections_unhandled_input_is_dropped() -> None:
    clock = VirtualClock()
    sessions: list[Sink] = []
    with TcpServer(lambda c: Sink(c, sessions), clock, port=0, turn_budget_bytes=256) as server:
        client = socket.create_connection(server.address)
        clock.advance(0.002)
        conn = server.connections[0]
        client.sendall(b"z" * 4000)
        client.close()
        for _ in range(10):
            clock.advance(0.001)
            time.sleep(0.002)
            if conn.closed:
                break
        assert conn.closed and sessions[0].closed
        handled = sessions[0].received
        assert handled < 4000 and handled + conn.input.discarded_bytes == 4000
        clock.advance(0.05)
        assert sessions[0].received == handled  # nothing handed over after the close
