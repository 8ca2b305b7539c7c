"""The byte-stream server base shared by the emulated USB (pty) and Ethernet (TCP) transports.

In the manner of python-can's ``BusABC``: this base owns the life cycle (start, the I/O loop,
delivery to sessions on the clock's thread, backpressure, close) and each transport implements a
few ``_private`` hooks (open its descriptors, accept, name itself).

Two ways to run, chosen from the clock:

* **threaded** (a :class:`~firmware_sim.runtime.RealTimeClock`): an I/O thread blocks in
  ``select`` and hands every accepted connection, received chunk and close to the firmware with
  ``clock.call_soon_threadsafe``, so the firmware only ever runs on the clock's thread, in order;
* **polled** (a :class:`~firmware_sim.runtime.VirtualClock`): a periodic clock task (every
  :data:`POLL_PERIOD_S` of simulated time) makes one non-blocking I/O pass and calls the sessions
  directly. A test in the same process writes to the socket, advances the clock, and reads the
  answer.

Input is bounded and shared fairly (:mod:`firmware_sim.hostlink.input`): received bytes wait in
the connection's :class:`~firmware_sim.hostlink.input.InputBuffer`; a connection whose buffer is
full is not read until the firmware has handled half of it (the kernel's receive window closes
and the peer's ``send`` blocks, as against a real hand's TCP stack); the firmware handles input in
*turns* of at most ``turn_budget_bytes``, split evenly between the connections that have input,
one turn every :data:`POLL_PERIOD_S` while input waits (the first at once). So however fast one
client sends, another's ``Hello`` waits at most a turn or two, the emulator's memory stays
bounded, and the clock's ticks keep their time. A closed connection's unhandled input is
discarded (counted in ``InputBuffer.discarded_bytes``).

Robustness: a session factory or a session callback that raises is logged and costs only that
connection; a peer that vanishes is a close; a peer that does not read fills a bounded backlog
(see :class:`~firmware_sim.hostlink.connection.Connection`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import selectors
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Self

from mypy_extensions import mypyc_attr

from firmware_sim.hostlink.connection import Connection, Session
from firmware_sim.hostlink.input import (
    DEFAULT_INPUT_LIMIT_BYTES,
    DEFAULT_TURN_BUDGET_BYTES,
    fair_turn,
)
from firmware_sim.runtime import Clock, RealTimeClock, Task

log = logging.getLogger(__name__)

POLL_PERIOD_S = 0.001
"""Simulated time between I/O passes of a polled (virtual-time) server, in s."""

SessionFactory = Callable[[Connection], Session]
"""Makes the firmware's session for a new connection (called on the clock's thread)."""

_Handler = Callable[[int], None]


@mypyc_attr(native_class=False)
class ServerClosed(RuntimeError):
    """An operation on a server that was closed."""


class ByteStreamServer(ABC):
    """A host-link server: accepts hosts and connects each one to a firmware session.

    :param session_factory: makes the session of each new connection.
    :param clock: the simulation's clock; a :class:`RealTimeClock` selects the threaded mode.
    :param threaded: force the mode (default: threaded exactly for a real-time clock).
    :param input_limit_bytes: unhandled input held per connection before it is no longer read.
    :param turn_budget_bytes: input the firmware handles per turn, every connection together.
    """

    transport = "stream"

    def __init__(
        self,
        session_factory: SessionFactory,
        clock: Clock,
        *,
        threaded: bool | None = None,
        input_limit_bytes: int = DEFAULT_INPUT_LIMIT_BYTES,
        turn_budget_bytes: int = DEFAULT_TURN_BUDGET_BYTES,
    ) -> None:
        if input_limit_bytes <= 0 or turn_budget_bytes <= 0:
            raise ValueError(
                f"input_limit_bytes ({input_limit_bytes}) and turn_budget_bytes "
                f"({turn_budget_bytes}) must be positive"
            )
        self._factory = session_factory
        self._clock = clock
        if threaded and not isinstance(clock, RealTimeClock):
            raise TypeError("a threaded host-link server needs a RealTimeClock")
        self.threaded = isinstance(clock, RealTimeClock) if threaded is None else threaded
        self._sel = selectors.DefaultSelector()
        self._conns: dict[int, Connection] = {}
        self._events: dict[int, int] = {}
        """The selector events each connection's descriptor is registered for (0: not at all)."""
        self._handlers: dict[int, _Handler] = {}
        self.input_limit_bytes = input_limit_bytes
        self.turn_budget_bytes = turn_budget_bytes
        self._input_lock = threading.Lock()
        self._readers: list[Connection] = []
        """Open connections in the order the fair turns visit them (guarded by the input lock)."""
        self._turn_start = 0
        self._turn_scheduled = False
        self.input_turns = 0
        """Turns of input handling run (a figure for tests and the bench)."""
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)
        self._wake_open = True
        self._sel.register(self._wake_r, selectors.EVENT_READ, self._drain_wake)
        self._serve_thread: threading.Thread | None = None
        self._poll_task: Task | None = None
        self._stop = threading.Event()
        self._started = False
        self._closed = False
        self.connections_total = 0
        """How many connections were accepted since start."""

    # ---- transport hooks ----

    @abstractmethod
    def _open(self) -> None:
        """Open the transport's descriptors and register them (``_register``)."""

    @abstractmethod
    def _close_transport(self) -> None:
        """Close what :meth:`_open` opened (after every connection is closed)."""

    @property
    @abstractmethod
    def url(self) -> str:
        """How a host reaches this server (``tcp://127.0.0.1:2020``, ``/dev/pts/7``)."""

    # ---- life cycle ----

    def start(self) -> None:
        """Open the transport and start serving.

        :raises ServerClosed: after :meth:`close`.
        :raises OSError: when the transport cannot be opened (port in use, no pty).
        """
        if self._closed:
            raise ServerClosed(f"{type(self).__name__} was closed; make a new one")
        if self._started:
            return
        self._open()
        self._started = True
        if self.threaded:
            self._serve_thread = threading.Thread(
                target=self._run_thread, name=f"hostlink-{self.transport}", daemon=True
            )
            self._serve_thread.start()
        else:
            self._poll_task = self._clock.call_every(
                POLL_PERIOD_S, self.poll, name=f"hostlink-{self.transport}-poll", priority=-10
            )

    def close(self) -> None:
        """Stop serving: close every connection (sessions get ``on_close``) and the transport.

        Idempotent. In threaded mode, the sessions' ``on_close`` calls are queued to the clock.
        """
        if self._closed:
            return
        self._closed = True
        if self._poll_task is not None:
            self._poll_task.cancel()
        if self._serve_thread is not None:
            self._stop.set()
            self._wake()
            self._serve_thread.join(timeout=2.0)
        for fd in list(self._conns):
            self._close_conn(fd, "server closing")
        if self._started:
            self._close_transport()
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(self._wake_r)
        self._sel.close()
        self._wake_open = False
        os.close(self._wake_r)
        os.close(self._wake_w)

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def connections(self) -> list[Connection]:
        """The open connections."""
        return list(self._conns.values())

    # ---- the I/O loop ----

    def poll(self) -> None:
        """One non-blocking I/O pass and one input turn (the polled mode's clock task; harmless
        to call by hand)."""
        if self._closed or self.threaded:
            return
        self._io_pass(0.0)
        self._input_turn()

    def _run_thread(self) -> None:
        while not self._stop.is_set():
            try:
                self._io_pass(None)
            except Exception:  # the I/O thread must not die silently
                log.exception("host-link %s I/O loop error", self.transport)

    def _next_deadline(self) -> float | None:
        """The next ``time.monotonic()`` at which the transport has housekeeping to do."""
        return None

    def _housekeeping(self) -> None:  # noqa: B027 - a hook transports may override
        """The transport's timed work (called after every I/O pass)."""

    def _io_pass(self, timeout: float | None) -> None:
        self._update_interest()
        deadline = self._next_deadline()
        if deadline is not None:
            wait = max(0.0, deadline - time.monotonic())
            timeout = wait if timeout is None else min(timeout, wait)
        for key, mask in self._sel.select(timeout):
            handler: _Handler = key.data
            fd = key.fd if isinstance(key.fd, int) else int(key.fd)
            if mask & selectors.EVENT_WRITE and fd in self._conns:
                self._conns[fd].flush()
            if mask & selectors.EVENT_READ:
                handler(fd)
        for fd, conn in list(self._conns.items()):
            if conn.close_requested:
                self._close_conn(fd, "closed by the firmware or for backpressure")
        self._housekeeping()
        self._update_interest()

    def _update_interest(self) -> None:
        """Watch each connection for reading unless its input is full, for writing while output
        waits; a descriptor wanting neither is taken out of the selector."""
        for fd, conn in self._conns.items():
            want = (0 if conn.input.paused else selectors.EVENT_READ) | (
                selectors.EVENT_WRITE if conn.pending_bytes > 0 else 0
            )
            have = self._events.get(fd, 0)
            if want == have:
                continue
            if have == 0:
                self._sel.register(fd, want, self._handlers[fd])
            elif want == 0:
                self._sel.unregister(fd)
            else:
                self._sel.modify(fd, want, self._handlers[fd])
            self._events[fd] = want

    def _wake(self) -> None:
        if not self.threaded or not self._wake_open:
            return
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(self._wake_w, b"\0")

    def _drain_wake(self, fd: int) -> None:
        with contextlib.suppress(BlockingIOError, OSError):
            while os.read(fd, 4096):
                pass

    # ---- helpers for the transports ----

    def _deliver(self, callback: Callable[[], None]) -> None:
        """Run ``callback`` on the clock's thread (queued in threaded mode, direct when polled)."""
        clock = self._clock
        if self.threaded and isinstance(clock, RealTimeClock):
            clock.call_soon_threadsafe(callback)
        else:
            callback()

    def _register_listener(self, fd: int, on_readable: _Handler) -> None:
        self._sel.register(fd, selectors.EVENT_READ, on_readable)

    def _unregister(self, fd: int) -> None:
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(fd)

    def _add_connection(self, fd: int, conn: Connection, on_readable: _Handler) -> None:
        """Register a new connection and have the firmware make its session."""
        self._conns[fd] = conn
        self._handlers[fd] = on_readable
        self._sel.register(fd, selectors.EVENT_READ, on_readable)
        self._events[fd] = selectors.EVENT_READ
        with self._input_lock:
            self._readers.append(conn)
        self.connections_total += 1
        log.info("host connected: %s", conn.url)
        self._deliver(lambda: self._attach(conn))

    def _attach(self, conn: Connection) -> None:
        if conn.closed:
            return
        try:
            conn.session = self._factory(conn)
        except Exception:  # a broken factory costs this connection only
            log.exception("host-link session for %s could not be made; closing it", conn.url)
            conn.request_close()

    def _read_size(self, conn: Connection, chunk: int) -> int:
        """How much the transport may read for ``conn`` now: 0 pauses it (its input is full).

        Called on the I/O side only (the one place input grows), so the space can only grow
        between this and the read.
        """
        space = conn.input.space()
        if space == 0:
            with self._input_lock:
                conn.input.paused = True
        return min(chunk, space)

    def _received(self, conn: Connection, data: bytes) -> None:
        """Queue received bytes for the firmware's next input turn."""
        conn.bytes_in += len(data)
        if conn.rx_filter is not None:
            data = conn.rx_filter(data)
            if not data:
                return
        with self._input_lock:
            if conn.closed:
                return
            conn.input.push(data)
            if not conn.input.space():
                conn.input.paused = True
            start = self.threaded and not self._turn_scheduled
            if start:
                self._turn_scheduled = True
        if start:
            self._clock_soon(self._input_turn)

    def _clock_soon(self, callback: Callable[[], None]) -> None:
        clock = self._clock
        if isinstance(clock, RealTimeClock):
            clock.call_soon_threadsafe(callback)

    def _input_turn(self) -> None:
        """One turn of input handling, on the clock's thread (see the module docstring)."""
        with self._input_lock:
            if self._closed:
                self._turn_scheduled = False
                return
            ready = [c for c in self._readers if c.session is not None and not c.closed]
            taken = fair_turn([c.input for c in ready], self.turn_budget_bytes, self._turn_start)
            if ready:
                self._turn_start = (self._turn_start + 1) % len(ready)
            resumed = False
            for c in ready:
                if c.input.paused and len(c.input) <= c.input.resume_bytes:
                    c.input.paused = False
                    resumed = True
            more = any(len(c.input) for c in self._readers)
            if self.threaded:
                self._turn_scheduled = more
        if taken:
            self.input_turns += 1
        for i, data in taken:
            self._hand_over(ready[i], data)
        if resumed:
            self._wake()
        if more and self.threaded:
            self._clock.call_later(
                POLL_PERIOD_S, self._input_turn, name=f"hostlink-{self.transport}-input"
            )

    def _hand_over(self, conn: Connection, data: bytes) -> None:
        session = conn.session
        if session is None or conn.closed:
            return
        try:
            session.on_data(data)
        except Exception:  # bad input must not take the sim down
            log.exception("host-link session %s failed on input; closing it", conn.url)
            conn.request_close()

    def _close_conn(self, fd: int, why: str) -> None:
        conn = self._conns.pop(fd, None)
        if conn is None:
            return
        self._handlers.pop(fd, None)
        if self._events.pop(fd, 0):
            self._unregister(fd)
        self._close_fd(fd, conn)
        conn.mark_closed()
        with self._input_lock:
            if conn in self._readers:
                self._readers.remove(conn)
            dropped = conn.input.discard()
        if dropped:
            log.info("host %s closed with %d bytes of its input unhandled", conn.url, dropped)
        log.info("host disconnected: %s (%s)", conn.url, why)

        def run() -> None:
            session = conn.session
            if session is None:
                return
            try:
                session.on_close()
            except Exception:
                log.exception("host-link session %s failed while closing", conn.url)

        self._deliver(run)

    def _close_fd(self, fd: int, conn: Connection) -> None:
        """Close a connection's descriptor (transports override, e.g. to keep the pty)."""
        with contextlib.suppress(OSError):
            os.close(fd)
