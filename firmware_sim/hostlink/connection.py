"""One byte-stream peer of the host link, and the session interface the main board implements.

A :class:`Connection` is what a :class:`~firmware_sim.hostlink.server.ByteStreamServer` hands to the
main board for every host that connects (one per TCP client; one for the pty, which is always
"plugged in" like the real CDC device). The firmware side implements :class:`Session`.

Threading: :meth:`Connection.send` may be called from any thread; it never blocks. Bytes the peer
cannot take yet wait in a bounded backlog of whole ``send()`` chunks (each one a frame), so a
slow or absent reader never stalls the simulation; what happens when the backlog is full is the
connection's :attr:`Connection.overflow` policy.
"""

from __future__ import annotations

import enum
import logging
import threading
from collections import deque
from collections.abc import Callable
from typing import Protocol

from firmware_sim.hostlink.input import DEFAULT_INPUT_LIMIT_BYTES, InputBuffer

log = logging.getLogger(__name__)

DEFAULT_BACKLOG_BYTES = 1 << 20
"""Bytes a connection holds for a peer that does not read (1 MiB: about 40 s of a 60 Hz state
stream of 400-byte frames)."""


class Session(Protocol):
    """What the main board gives a server for each connection (called on the clock's thread)."""

    def on_data(self, data: bytes) -> None:
        """Bytes arrived from the host (any split: frames may straddle calls)."""
        ...

    def on_close(self) -> None:
        """The host went away (TCP closed or reset) or the server shut down."""
        ...


class Overflow(enum.Enum):
    """What a full backlog does."""

    DISCONNECT = "disconnect"
    """Close the connection (a TCP client that does not read)."""

    DROP_OLDEST = "drop_oldest"
    """Drop the oldest whole chunks not yet started (a pty nobody reads: the USB CDC device's
    IN endpoint is not polled, so its data is lost, not queued for ever)."""


class Connection:
    """One host's byte stream.

    :param transport: ``"tcp"`` or ``"pty"``.
    :param peer: a readable name of the peer (``"127.0.0.1:53422"``, the pty's slave path).
    :param write: the non-blocking write of the underlying descriptor: returns how many bytes it
        took (0 or raises :class:`BlockingIOError` when it takes none).
    :param wake: called when bytes are left waiting, so the server's I/O loop watches for
        writability.
    :param backlog_bytes: the most bytes held for the peer.
    :param overflow: what happens when that is exceeded.
    :param input_limit_bytes: the most received bytes held unhandled before the server stops
        reading this peer (see :class:`~firmware_sim.hostlink.input.InputBuffer`).
    """

    def __init__(
        self,
        transport: str,
        peer: str,
        write: Callable[[memoryview], int],
        wake: Callable[[], None],
        *,
        backlog_bytes: int = DEFAULT_BACKLOG_BYTES,
        overflow: Overflow = Overflow.DISCONNECT,
        input_limit_bytes: int = DEFAULT_INPUT_LIMIT_BYTES,
    ) -> None:
        self.transport = transport
        self.peer = peer
        self._write = write
        self._wake = wake
        self.backlog_bytes = backlog_bytes
        self.overflow = overflow
        self._lock = threading.Lock()
        self._chunks: deque[memoryview] = deque()
        self._pending = 0
        self._closed = False
        self._close_requested = False
        self.bytes_in = 0
        self.bytes_out = 0
        self.dropped_bytes = 0
        """Bytes discarded by :attr:`Overflow.DROP_OLDEST`."""
        self.input = InputBuffer(input_limit_bytes)
        """Received bytes the firmware has not handled yet (the server's input lock guards it)."""
        self.session: Session | None = None
        self.tx_filter: Callable[[bytes], bytes] | None = None
        """Fault injection: applied to every chunk sent to the host (may corrupt or drop bytes)."""
        self.rx_filter: Callable[[bytes], bytes] | None = None
        """Fault injection: applied to every chunk received from the host."""

    def __repr__(self) -> str:
        return f"<Connection {self.transport} {self.peer}{' closed' if self._closed else ''}>"

    @property
    def url(self) -> str:
        """The peer as a URL-ish string (for logs and events)."""
        return f"{self.transport}:{self.peer}"

    @property
    def closed(self) -> bool:
        """True once the connection is closed (by either side)."""
        return self._closed

    @property
    def pending_bytes(self) -> int:
        """Bytes waiting for the peer to read."""
        return self._pending

    def send(self, data: bytes) -> None:
        """Queue ``data`` for the host and write what the descriptor takes now (never blocks).

        Sending on a closed connection does nothing (the host is gone; the firmware need not care).
        """
        if self.tx_filter is not None:
            data = self.tx_filter(data)
        if not data:
            return
        with self._lock:
            if self._closed or self._close_requested:
                return
            if not self._chunks:
                try:
                    n = self._write(memoryview(data))
                except BlockingIOError:
                    n = 0
                except OSError as exc:
                    log.info("host %s: write failed (%s); closing", self.url, exc)
                    self._close_requested = True
                    self._wake()
                    return
                self.bytes_out += n
                if n == len(data):
                    return
                rest = memoryview(data)[n:]
            else:
                rest = memoryview(data)
            self._chunks.append(rest)
            self._pending += len(rest)
            if self._pending > self.backlog_bytes:
                self._on_overflow()
        self._wake()

    def _on_overflow(self) -> None:
        # With self._lock held.
        if self.overflow is Overflow.DISCONNECT:
            log.warning(
                "host %s reads too slowly (%d bytes waiting); closing its connection",
                self.url,
                self._pending,
            )
            self._close_requested = True
            return
        # DROP_OLDEST: keep the chunk being written (its head may already be out), drop whole ones.
        first = True
        kept: deque[memoryview] = deque()
        while self._chunks and self._pending > self.backlog_bytes:
            chunk = self._chunks.popleft()
            if first:
                kept.append(chunk)
                first = False
                continue
            self._pending -= len(chunk)
            self.dropped_bytes += len(chunk)
        kept.extend(self._chunks)
        self._chunks = kept

    def flush(self) -> bool:
        """Write waiting bytes (called by the server's I/O loop). True if some remain."""
        with self._lock:
            while self._chunks and not self._closed:
                chunk = self._chunks[0]
                try:
                    n = self._write(chunk)
                except BlockingIOError:
                    return True
                except OSError as exc:
                    log.info("host %s: write failed (%s); closing", self.url, exc)
                    self._close_requested = True
                    return False
                self.bytes_out += n
                self._pending -= n
                if n < len(chunk):
                    self._chunks[0] = chunk[n:]
                    return True
                self._chunks.popleft()
            return False

    @property
    def close_requested(self) -> bool:
        """True when the connection should be closed by the server loop."""
        return self._close_requested

    def request_close(self) -> None:
        """Ask the server to close this connection (thread-safe; the session gets ``on_close``)."""
        with self._lock:
            self._close_requested = True
        self._wake()

    def mark_closed(self) -> None:
        """Called by the server once the descriptor is closed."""
        with self._lock:
            self._closed = True
            self._chunks.clear()
            self._pending = 0
