"""Emulated USB: the host link over a pseudo-terminal standing in for the hand's CDC-ACM device.

The real hand enumerates as a USB CDC serial device (hand-spec §5: ids 0483:5740, mapped to
``/dev/DoraHand_ttyUSB``, opened at 2,000,000 baud). The emulator opens a pty pair and serves its
master side; a host opens the slave path (or a stable symlink to it) with pyserial exactly as it
would open the real device. Facts this relies on (python-can-notes.md, "pyserial and
pseudo-terminals"):

* the slave is put in raw mode right after ``openpty()`` (and set to 2,000,000 baud for the
  look of it: a pty ignores the rate), so nothing echoes, eats ``\\x03`` or turns CR into NL before
  a client sets raw mode itself;
* the emulator keeps one slave descriptor open for its whole life, so reads on the master never fail
  with ``EIO`` while no host has the device open;
* a USB device cannot tell when a host closes the port, and neither can a pty: there is one
  connection for the server's life, and host silence is the firmware's host watchdog's business.

Bytes written while no host reads collect in the tty buffer and then in a small backlog that drops
its oldest frames (:attr:`Overflow.DROP_OLDEST`), as a CDC device whose IN endpoint is not polled
loses data. A host should discard stale input when it opens the device (pyserial
``reset_input_buffer()``); the framing of :mod:`protocol.host` resynchronises anyway.
"""

from __future__ import annotations

import contextlib
import logging
import os
import termios
import tty
from pathlib import Path

from firmware_sim.hostlink.connection import Connection, Overflow
from firmware_sim.hostlink.input import DEFAULT_INPUT_LIMIT_BYTES, DEFAULT_TURN_BUDGET_BYTES
from firmware_sim.hostlink.server import ByteStreamServer, SessionFactory
from firmware_sim.runtime import Clock

log = logging.getLogger(__name__)

BAUD_RATE = 2_000_000
"""The real CDC device's baud rate (hand-spec §5)."""

PTY_BACKLOG_BYTES = 64 * 1024
"""Bytes held for a pty nobody reads, beyond the kernel's tty buffer (then the oldest go)."""

READ_SIZE = 65536


class PtyServer(ByteStreamServer):
    """The host link over a pseudo-terminal.

    :param session_factory: makes the firmware's session (once, at start).
    :param clock: the simulation's clock.
    :param link: optional stable path made a symlink to the slave (e.g.
        ``/tmp/DoraHand_ttyUSB``); an existing symlink there is replaced, anything else there is
        an error. Removed again on close.
    """

    transport = "pty"

    def __init__(
        self,
        session_factory: SessionFactory,
        clock: Clock,
        *,
        link: str | os.PathLike[str] | None = None,
        threaded: bool | None = None,
        input_limit_bytes: int = DEFAULT_INPUT_LIMIT_BYTES,
        turn_budget_bytes: int = DEFAULT_TURN_BUDGET_BYTES,
    ) -> None:
        super().__init__(
            session_factory,
            clock,
            threaded=threaded,
            input_limit_bytes=input_limit_bytes,
            turn_budget_bytes=turn_budget_bytes,
        )
        self.link = Path(link) if link is not None else None
        self._master: int | None = None
        self._slave: int | None = None
        self.slave_path = ""
        self._linked = False

    def _open(self) -> None:
        master, slave = os.openpty()
        try:
            tty.setraw(slave)
            attrs = termios.tcgetattr(slave)
            speed = getattr(termios, "B2000000", None)
            if speed is not None:
                attrs[4] = attrs[5] = speed
                termios.tcsetattr(slave, termios.TCSANOW, attrs)
            os.set_blocking(master, False)
            self.slave_path = os.ttyname(slave)
            if self.link is not None:
                self._make_link()
        except BaseException:
            os.close(master)
            os.close(slave)
            raise
        self._master, self._slave = master, slave
        conn = Connection(
            "pty",
            self.slave_path,
            lambda data: os.write(master, data),
            self._wake,
            backlog_bytes=PTY_BACKLOG_BYTES,
            overflow=Overflow.DROP_OLDEST,
            input_limit_bytes=self.input_limit_bytes,
        )
        self._add_connection(master, conn, self._read)

    def _make_link(self) -> None:
        assert self.link is not None
        if self.link.is_symlink():
            self.link.unlink()
        elif self.link.exists():
            raise FileExistsError(
                f"{self.link} exists and is not a symlink; choose another --pty-link path"
            )
        self.link.parent.mkdir(parents=True, exist_ok=True)
        self.link.symlink_to(self.slave_path)
        self._linked = True

    @property
    def path(self) -> str:
        """The path a host opens: the stable link if one was asked for, else the slave."""
        if self.link is not None and self._linked:
            return str(self.link)
        return self.slave_path

    @property
    def url(self) -> str:
        """``serial://`` + :attr:`path`, the form the host SDK's ``open_transport`` takes."""
        return f"serial://{self.path}"

    @property
    def connection(self) -> Connection | None:
        """The pty's one connection (None before start or after close)."""
        return self._conns.get(self._master) if self._master is not None else None

    def _read(self, fd: int) -> None:
        conn = self._conns.get(fd)
        if conn is None:
            return
        while True:
            size = self._read_size(conn, READ_SIZE)
            if size == 0:
                return  # input full: the tty buffer fills and the host's write blocks
            try:
                data = os.read(fd, size)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                # EIO cannot happen while we hold the slave open; anything else is fatal to the pty.
                log.error("pty %s read failed: %s", self.slave_path, exc)
                self._close_conn(fd, f"read failed: {exc}")
                return
            if not data:
                return
            self._received(conn, data)

    def _close_transport(self) -> None:
        if self._master is not None and self._master not in self._conns:
            self._master = None
        if self._slave is not None:
            with contextlib.suppress(OSError):
                os.close(self._slave)
            self._slave = None
        if self._linked and self.link is not None:
            with contextlib.suppress(OSError):
                if self.link.is_symlink() and os.readlink(self.link) == self.slave_path:
                    self.link.unlink()
            self._linked = False
