"""In-memory transports: ``loop://`` (reads back what it writes) and connected pairs.

They are real transports (the same contract as serial and TCP: timeouts, end of stream,
``ConnectionLost``), not mocks; tests and in-process tools use them where no OS link is wanted.
"""

from __future__ import annotations

import threading
import time

from host_sdk.transports.base import DEFAULT_CONNECT_TIMEOUT_S, Transport
from host_sdk.transports.url import TransportUrl

__all__ = ["LoopbackTransport", "MemoryTransport"]


class _Channel:
    """One direction of an in-memory stream: a byte buffer, a condition, a closed flag."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.cond = threading.Condition()
        self.closed = False

    def put(self, data: bytes) -> None:
        with self.cond:
            if self.closed:
                raise BrokenPipeError("the other end is closed")
            self.buffer += data
            self.cond.notify_all()

    def take(self, max_bytes: int, timeout_s: float | None) -> bytes | None:
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        with self.cond:
            while not self.buffer:
                if self.closed:
                    return None
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return b""
                self.cond.wait(remaining)
            out = bytes(self.buffer[:max_bytes])
            del self.buffer[:max_bytes]
            return out

    def close(self) -> None:
        with self.cond:
            self.closed = True
            self.cond.notify_all()


class MemoryTransport(Transport):
    """One end of an in-memory byte stream; make connected ends with :meth:`pair`."""

    scheme = "memory"

    def __init__(
        self,
        url: TransportUrl | None = None,
        *,
        connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
        rx: _Channel | None = None,
        tx: _Channel | None = None,
    ) -> None:
        super().__init__(url or TransportUrl("memory"), connect_timeout_s=connect_timeout_s)
        self._rx = rx or _Channel()
        self._tx = tx or self._rx

    @classmethod
    def pair(cls) -> tuple[MemoryTransport, MemoryTransport]:
        """Two opened, connected ends: what one writes the other reads."""
        a_to_b, b_to_a = _Channel(), _Channel()
        a = cls(TransportUrl("memory", "a"), rx=b_to_a, tx=a_to_b)
        b = cls(TransportUrl("memory", "b"), rx=a_to_b, tx=b_to_a)
        return a.open(), b.open()

    def _open(self) -> None:
        pass

    def _close(self) -> None:
        self._tx.close()
        self._rx.close()

    def _write(self, data: bytes) -> None:
        self._tx.put(data)

    def _read(self, max_bytes: int, timeout_s: float | None) -> bytes | None:
        return self._rx.take(max_bytes, timeout_s)


class LoopbackTransport(MemoryTransport):
    """``loop://``: every byte written is read back (pyserial's ``loop://`` semantics)."""

    scheme = "loop"

    def __init__(
        self,
        url: TransportUrl | None = None,
        *,
        connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
    ) -> None:
        super().__init__(url or TransportUrl("loop"), connect_timeout_s=connect_timeout_s)
