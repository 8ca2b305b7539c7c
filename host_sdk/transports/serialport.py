"""Serial transport: the hand's USB CDC-ACM (or FTDI) port, or the emulator's pty, via pyserial.

The port opens at 2,000,000 baud (hand-spec §5; a pty ignores the rate), raw, exclusive, with a
bounded write timeout so a stalled reader on the far side cannot hang the SDK. Reads wait in
``select`` on the port and a wake-up pipe, then take what is buffered (``in_waiting or 1``,
python-can-notes: 3× faster than fixed-size reads), so ``close()`` from another thread returns a
blocked reader at once. POSIX only (Linux, macOS): the emulator's pty and ``/dev/ttyACM*``.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select

import serial

from host_sdk.errors import ConnectionFailed
from host_sdk.transports.base import DEFAULT_CONNECT_TIMEOUT_S, Transport
from host_sdk.transports.url import DEFAULT_BAUD, TransportUrl

__all__ = ["SERIAL_WRITE_TIMEOUT_S", "SerialTransport"]

SERIAL_WRITE_TIMEOUT_S = 1.0
"""A write that cannot finish in this time (nobody drains the port) fails, s. At 2 Mbaud a
whole command frame takes well under a millisecond."""


class SerialTransport(Transport):
    """A serial port (``serial:///dev/ttyACM0``, a plain device path, the emulator's pty)."""

    scheme = "serial"

    def __init__(
        self, url: TransportUrl, *, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S
    ) -> None:
        super().__init__(url, connect_timeout_s=connect_timeout_s)
        self._port: serial.Serial | None = None
        self._wake_r = -1
        self._wake_w = -1

    def _open(self) -> None:
        path = self.url.target
        try:
            port = serial.Serial(
                path,
                baudrate=self.url.baud or DEFAULT_BAUD,
                timeout=0,
                write_timeout=SERIAL_WRITE_TIMEOUT_S,
                exclusive=True,
            )
        except serial.SerialException as exc:
            cause = exc.__cause__ or exc.__context__
            code = getattr(cause, "errno", None) or getattr(exc, "errno", None)
            if code == errno.ENOENT:
                why = "no such device (is the hand plugged in, or dorahand-sim running?)"
            elif code in (errno.EACCES, errno.EPERM):
                why = "permission denied (add yourself to the dialout group or install udev rules)"
            elif code in (errno.EBUSY, errno.EAGAIN, errno.EWOULDBLOCK):
                why = "the port is in use by another program"
            else:
                why = str(exc)
            raise ConnectionFailed(f"cannot open serial port {path}: {why}") from exc
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)
        port.reset_input_buffer()
        self._port = port

    def _close(self) -> None:
        if self._wake_w >= 0:
            with contextlib.suppress(OSError):
                os.write(self._wake_w, b"x")
        if self._port is not None:
            self._port.close()
        for fd in (self._wake_r, self._wake_w):
            if fd >= 0:
                os.close(fd)
        self._wake_r = self._wake_w = -1

    def _write(self, data: bytes) -> None:
        port = self._port
        if port is None or not port.is_open:
            raise OSError(errno.EBADF, "the serial port is closed")
        try:
            port.write(data)
        except TypeError as exc:
            # pyserial's write selects on its fd; a close() on another thread (the heartbeat
            # racing Hand.close) makes that None, which select rejects with a TypeError.
            raise OSError(errno.EBADF, "the serial port was closed during the write") from exc

    def _read(self, max_bytes: int, timeout_s: float | None) -> bytes | None:
        port = self._port
        if port is None or self._wake_r < 0:
            return None
        try:
            ready, _, _ = select.select([port.fileno(), self._wake_r], [], [], timeout_s)
            if self._wake_r in ready or not self.is_open:
                return None
            if not ready:
                return b""
            # Readable: data, or a hang-up that pyserial reports as SerialException (an OSError).
            return bytes(port.read(min(max(port.in_waiting, 1), max_bytes)))
        except TypeError:
            # closed on another thread meanwhile: pyserial's fd became None
            if port.is_open and self.is_open:
                raise
            return None
