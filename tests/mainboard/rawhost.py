"""A minimal raw-protocol host for the main-board tests: frames in and out, nothing more.

The SDK's client is tested elsewhere; these tests speak :mod:`protocol.host` frames directly so
that what they check is the main board's behaviour on the wire.
"""

from __future__ import annotations

import os
import socket
import termios
import tty
from collections.abc import Callable
from typing import TypeVar

from firmware_sim.assembly.hand import VirtualHand
from protocol.host import FrameDecoder, decode_message, encode_message, messages

M = TypeVar("M", bound=messages.Message)


class RawHost:
    """One host connection (TCP or the pty) to a virtual-time hand."""

    def __init__(self, hand: VirtualHand, transport: str = "tcp") -> None:
        self.hand = hand
        self.transport = transport
        self.decoder = FrameDecoder()
        self.seq = 0
        self.inbox: list[tuple[float, messages.Message]] = []
        self._sock: socket.socket | None = None
        self._fd: int | None = None
        if transport == "tcp":
            assert hand.tcp_server is not None
            self._sock = socket.create_connection(hand.tcp_server.address)
            self._sock.setblocking(False)
        else:
            assert hand.pty_server is not None
            self._fd = os.open(hand.pty_server.path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            tty.setraw(self._fd)
            termios.tcflush(self._fd, termios.TCIFLUSH)
        hand.advance(0.002)

    def send(self, msg: messages.Message) -> int:
        self.seq = (self.seq + 1) & 0xFFFF
        self.send_raw(encode_message(msg, self.seq))
        return self.seq

    def send_raw(self, data: bytes) -> None:
        if self._sock is not None:
            self._sock.sendall(data)
        else:
            assert self._fd is not None
            os.write(self._fd, data)

    def _read(self) -> None:
        while True:
            try:
                if self._sock is not None:
                    data = self._sock.recv(65536)
                    if not data:
                        return
                else:
                    assert self._fd is not None
                    data = os.read(self._fd, 65536)
            except (BlockingIOError, InterruptedError):
                return
            for frame in self.decoder.feed(data):
                self.inbox.append((self.hand.now, decode_message(frame)))

    def pump(self, seconds: float, step: float = 0.005) -> None:
        """Advance the hand and collect what arrives."""
        clock = self.hand.clock
        end_ns = clock.now_ns + round(seconds * 1e9)
        step_ns = max(1, round(step * 1e9))
        while clock.now_ns < end_ns:
            self.hand.advance(min(step_ns, end_ns - clock.now_ns) / 1e9)
            self._read()

    def take(self, cls: type[M]) -> list[M]:
        """Every message of ``cls`` received so far (removed from the inbox)."""
        out = [m for _, m in self.inbox if isinstance(m, cls)]
        self.inbox = [(t, m) for t, m in self.inbox if not isinstance(m, cls)]
        return out

    def of(self, cls: type[M]) -> list[M]:
        """Every message of ``cls`` received so far (left in the inbox)."""
        return [m for _, m in self.inbox if isinstance(m, cls)]

    def reply_to(self, seq: int, timeout_s: float = 0.5) -> messages.Message:
        """The message answering request ``seq`` (Ack, Reject or the request's reply)."""

        def found() -> messages.Message | None:
            for _, m in self.inbox:
                if getattr(m, "ref_seq", None) == seq:
                    return m
            return None

        end = self.hand.now + timeout_s
        while self.hand.now < end:
            hit = found()
            if hit is not None:
                return hit
            self.pump(0.002, 0.002)
        hit = found()
        if hit is None:
            raise AssertionError(f"no reply to request {seq} within {timeout_s} s")
        return hit

    def request(self, msg: messages.Message, timeout_s: float = 0.5) -> messages.Message:
        return self.reply_to(self.send(msg), timeout_s)

    def wait_for(
        self, predicate: Callable[[messages.Message], bool], timeout_s: float
    ) -> messages.Message:
        end = self.hand.now + timeout_s
        seen = 0
        while True:
            for _, m in self.inbox[seen:]:
                if predicate(m):
                    return m
            seen = len(self.inbox)
            if self.hand.now >= end:
                raise AssertionError(f"nothing matching arrived within {timeout_s} s")
            self.pump(0.005)

    def hello(self, name: str = "test") -> messages.Welcome:
        reply = self.request(messages.Hello(protocol_version=1, client_name=name))
        assert isinstance(reply, messages.Welcome), reply
        return reply

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
