"""The abstract byte-stream transport to a hand (the python-can ``BusABC`` pattern).

The public methods own the policy: life cycle, argument checks, the ``closed`` guard, thread
safety of writes, error translation and statistics. An implementation overrides four small hooks:

- ``_open()``: open the link or raise :class:`~host_sdk.errors.ConnectionFailed`;
- ``_close()``: release it; must also wake a reader blocked in ``_read``;
- ``_write(data)``: write every byte or raise ``OSError``;
- ``_read(max_bytes, timeout_s)``: return up to ``max_bytes`` bytes, ``b""`` when nothing came
  within ``timeout_s``, or ``None`` at end of stream (the peer closed).

Any ``OSError`` (or pyserial's ``SerialException``) raised by a hook on an open transport turns
into :class:`~host_sdk.errors.ConnectionLost`; the transport is then closed. One reader thread and
any number of writer threads may use a transport at once.
"""

from __future__ import annotations

import logging
import threading
from abc import ABC, abstractmethod
from types import TracebackType
from typing import ClassVar, Self

from host_sdk.errors import ConnectionFailed, ConnectionLost, TransportError
from host_sdk.transports.url import TransportUrl

__all__ = ["DEFAULT_CONNECT_TIMEOUT_S", "TRAFFIC_LOG_LEVEL", "Transport"]

log = logging.getLogger(__name__)

DEFAULT_CONNECT_TIMEOUT_S = 2.0
"""How long opening a link (TCP connect) may take by default, s. A local emulator answers in
milliseconds; a hand on a LAN well under a second."""

TRAFFIC_LOG_LEVEL = 5
"""Per-read/per-write log records go out at this level, below DEBUG, so a 60 Hz stream cannot
flood a DEBUG log (python-can's ``RECV_LOGGING_LEVEL`` idea)."""


class Transport(ABC):
    """A bidirectional byte stream to one hand; usable as a context manager.

    :param url: where the hand is (see :func:`host_sdk.transports.parse_url`).
    :param connect_timeout_s: how long ``open()`` may wait for the link.
    """

    scheme: ClassVar[str] = ""
    """The URL scheme this class serves (``serial``, ``tcp``, ``loop``)."""

    _is_closed: bool = True  # True until open() succeeds, so close()/__del__ are always safe

    def __init__(
        self, url: TransportUrl, *, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S
    ) -> None:
        if not connect_timeout_s > 0:
            raise ValueError(f"connect_timeout_s must be positive, got {connect_timeout_s!r}")
        self.url = url
        self.connect_timeout_s = float(connect_timeout_s)
        self.bytes_written = 0
        self.bytes_read = 0
        self._write_lock = threading.Lock()
        self._state_lock = threading.Lock()
        self._was_opened = False

    # ----------------------------------------------------------------- life cycle

    def open(self) -> Self:
        """Open the link; returns ``self``.

        :raises ConnectionFailed: the device or host cannot be reached.
        :raises TransportError: the transport was already opened once (open a new one).
        """
        with self._state_lock:
            if self._was_opened:
                raise TransportError(f"{self} was already opened; create a new transport")
            self._was_opened = True
            try:
                self._open()
            except ConnectionFailed:
                raise
            except Exception as exc:  # a hook that raised something else: still a failed connect
                raise ConnectionFailed(f"cannot open {self.url}: {exc}") from exc
            self._is_closed = False
        log.debug("%s opened", self)
        return self

    def close(self) -> None:
        """Close the link (idempotent); a blocked ``read`` returns or raises ConnectionLost."""
        with self._state_lock:
            if self._is_closed:
                return
            self._is_closed = True
        try:
            self._close()
        except OSError as exc:
            log.debug("%s: error while closing: %s", self, exc)
        log.debug("%s closed", self)

    @property
    def is_open(self) -> bool:
        """True between a successful ``open()`` and ``close()`` (or a lost connection)."""
        return not self._is_closed

    def __enter__(self) -> Self:
        if not self._was_opened:
            self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def __del__(self) -> None:
        if not self._is_closed:
            self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.url})"

    # ----------------------------------------------------------------- data

    def write(self, data: bytes) -> None:
        """Write all of ``data`` (thread-safe: concurrent writes never interleave).

        :raises ConnectionLost: the link is closed or broke.
        """
        if self._is_closed:
            raise ConnectionLost(f"{self} is closed")
        payload = bytes(data)
        if not payload:
            return
        with self._write_lock:
            try:
                self._write(payload)
            except (OSError, ValueError) as exc:  # pyserial raises SerialException(OSError)
                self._lost()
                raise ConnectionLost(f"{self}: write failed: {exc}") from exc
        self.bytes_written += len(payload)
        log.log(TRAFFIC_LOG_LEVEL, "%s -> %d bytes", self, len(payload))

    def read(self, max_bytes: int = 4096, timeout: float | None = None) -> bytes:
        """Return up to ``max_bytes`` bytes; ``b""`` if none came within ``timeout`` seconds.

        ``timeout=None`` waits until data arrives or the link breaks.

        :raises ConnectionLost: the link is closed, the peer closed it, or it broke.
        :raises ValueError: ``max_bytes`` < 1 or a negative timeout.
        """
        if max_bytes < 1:
            raise ValueError(f"max_bytes must be at least 1, got {max_bytes}")
        if timeout is not None and timeout < 0:
            raise ValueError(f"timeout must not be negative, got {timeout}")
        if self._is_closed:
            raise ConnectionLost(f"{self} is closed")
        try:
            data = self._read(max_bytes, timeout)
        except (OSError, ValueError) as exc:
            if self._is_closed:
                raise ConnectionLost(f"{self} is closed") from exc
            self._lost()
            raise ConnectionLost(f"{self}: read failed: {exc}") from exc
        if data is None:
            closed_here = self._is_closed
            self._lost()
            why = "is closed" if closed_here else "was closed by the hand"
            raise ConnectionLost(f"{self} {why}")
        if data:
            self.bytes_read += len(data)
            log.log(TRAFFIC_LOG_LEVEL, "%s <- %d bytes", self, len(data))
        return data

    def _lost(self) -> None:
        self.close()

    # ----------------------------------------------------------------- hooks

    @abstractmethod
    def _open(self) -> None:
        """Open the link; raise ConnectionFailed (or OSError) if it cannot be reached."""

    @abstractmethod
    def _close(self) -> None:
        """Release the link and wake any reader blocked in ``_read``."""

    @abstractmethod
    def _write(self, data: bytes) -> None:
        """Write every byte of ``data`` or raise OSError."""

    @abstractmethod
    def _read(self, max_bytes: int, timeout_s: float | None) -> bytes | None:
        """Up to ``max_bytes`` bytes; ``b""`` on timeout; None at end of stream."""
