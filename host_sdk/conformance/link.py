"""A raw host-link client for conformance checks: frames in, frames out, nothing hidden.

:class:`host_sdk.Hand` checks every argument before it sends anything, which is what a user wants
and exactly what a conformance check must not do: the checks send malformed frames, out-of-range
values and requests from a second client on purpose. :class:`RawLink` speaks the protocol over any
:class:`~host_sdk.transports.Transport` and keeps everything the device sends:

* replies (``Ack``, ``Reject``, query replies) by the ``ref_seq`` they answer;
* the state stream (:class:`~protocol.host.messages.HandState`) with the host's arrival time;
* events (0x6_ messages) with their arrival time;
* the :class:`~protocol.host.DecoderCounters` of the device's byte stream, so a device that sends
  garbage, bad CRCs or gaps in its sequence numbers is caught.

::

    with RawLink.open("tcp://127.0.0.1:2020") as link:
        welcome = link.hello()
        reply = link.request(messages.QueryReportRate())      # -> ReportRate or Reject
        link.send_raw(bytes.fromhex("a55a..."))               # anything at all
        link.send_raw_paced(frame, chunk_bytes=1, gap_s=0.001)  # split, nothing in between
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import TypeVar

from host_sdk.errors import ConnectionLost
from host_sdk.transports import Transport, open_transport
from protocol.errors import ProtocolError
from protocol.host import (
    PROTOCOL_VERSION,
    FrameDecoder,
    decode_message,
    encode_message,
    messages,
)

__all__ = ["DEFAULT_REPLY_TIMEOUT_S", "RawLink", "Received"]

log = logging.getLogger(__name__)

DEFAULT_REPLY_TIMEOUT_S = 1.0
"""How long a request waits for its answer, s (the emulator answers in about a millisecond; a
real hand relays some requests over CAN)."""

HEARTBEAT_PERIOD_S = 0.1
"""Heartbeat period while :attr:`RawLink.heartbeats` is on, s."""

FIRST_SEQ = 0x100
"""The link's first sequence number: well away from the seq (1) of the golden malformed
vectors, so their answers are never mistaken for answers to the link's own requests."""

M = TypeVar("M", bound=messages.Message)


@dataclass(frozen=True)
class Received:
    """A message from the device and when it arrived (host ``time.monotonic()``, s)."""

    message: messages.Message
    at_s: float
    seq: int


class RawLink:
    """One connection to a device, speaking raw host-link frames.

    :param transport: an opened transport.
    :param name: the client name sent in Hello and lease requests.
    """

    def __init__(self, transport: Transport, *, name: str = "conformance") -> None:
        self.transport = transport
        self.name = name
        self.decoder = FrameDecoder()
        self.malformed: list[tuple[int, str]] = []
        """(type, error) of intact frames from the device whose payload did not decode."""
        self._seq = FIRST_SEQ
        self._send_lock = threading.Lock()
        self._cond = threading.Condition()
        self._replies: dict[int, list[Received]] = {}
        self.states: deque[Received] = deque(maxlen=4096)
        self.events: list[Received] = []
        self.other: list[Received] = []
        self.lost: BaseException | None = None
        self.received: Counter[str] = Counter()
        """How many messages of each type (class name) arrived."""
        self._closing = threading.Event()
        self.heartbeats = threading.Event()
        """Set: send a Heartbeat every :data:`HEARTBEAT_PERIOD_S` (a live host)."""
        self._reader = threading.Thread(target=self._read_loop, name="conformance-rx", daemon=True)
        self._beater = threading.Thread(target=self._beat_loop, name="conformance-hb", daemon=True)
        self._reader.start()
        self._beater.start()

    @classmethod
    def open(cls, url: str, *, name: str = "conformance", timeout: float = 2.0) -> RawLink:
        """Open the transport for ``url`` and start reading."""
        return cls(open_transport(url, connect_timeout_s=timeout), name=name)

    def close(self) -> None:
        """Close the link (idempotent)."""
        self._closing.set()
        self.transport.close()
        self._reader.join(1.0)
        self._beater.join(1.0)

    def __enter__(self) -> RawLink:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ sending

    def next_seq(self) -> int:
        """Take the next sequence number (skips 0…0xFF, the vectors' range)."""
        with self._send_lock:
            return self._take_seq()

    def _take_seq(self) -> int:
        seq = self._seq
        self._seq = (seq + 1) & 0xFFFF
        self._seq = max(self._seq, FIRST_SEQ)
        return seq

    def send(self, msg: messages.Message) -> int:
        """Send ``msg``; returns the frame's sequence number."""
        with self._send_lock:
            seq = self._take_seq()
            self.transport.write(encode_message(msg, seq))
        return seq

    def send_raw(self, data: bytes) -> None:
        """Write ``data`` as it is (malformed frames, garbage), in one write.

        Frames from other threads (the heartbeats) go before or after it, never inside it. To
        write one stream in several pieces, use :meth:`send_raw_paced`: separate ``send_raw``
        calls may have a heartbeat between them, which splits a frame across them in two.
        """
        with self._send_lock:
            self.transport.write(data)

    def send_raw_paced(self, data: bytes, *, chunk_bytes: int = 1, gap_s: float = 0.0) -> None:
        """Write ``data`` in writes of ``chunk_bytes`` bytes, ``gap_s`` seconds apart.

        The link's send lock is held throughout, so no other frame (a heartbeat from
        :attr:`heartbeats`) lands between the pieces: the device receives exactly ``data``,
        split across reads. Heartbeats due meanwhile wait, for about ``len(data) / chunk_bytes
        * gap_s`` seconds (keep that well inside the watchdog's timeout).

        :raises ValueError: ``chunk_bytes`` < 1 or a negative ``gap_s``.
        """
        if chunk_bytes < 1:
            raise ValueError(f"chunk_bytes must be at least 1, got {chunk_bytes}")
        if gap_s < 0:
            raise ValueError(f"gap_s must not be negative, got {gap_s}")
        with self._send_lock:
            for i in range(0, len(data), chunk_bytes):
                if i and gap_s:
                    time.sleep(gap_s)
                self.transport.write(data[i : i + chunk_bytes])

    def request(
        self, msg: messages.Message, timeout: float = DEFAULT_REPLY_TIMEOUT_S
    ) -> messages.Message | None:
        """Send ``msg`` and wait for the message answering it (None: nothing in time)."""
        seq = self.send(msg)
        return self.wait_reply(seq, timeout)

    def wait_reply(
        self, ref_seq: int, timeout: float = DEFAULT_REPLY_TIMEOUT_S, *, ref_type: int | None = None
    ) -> messages.Message | None:
        """The first unclaimed reply with ``ref_seq`` (and ``ref_type`` where given), or None."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                found = self._claim(ref_seq, ref_type)
                if found is not None:
                    return found.message
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.lost is not None:
                    return None
                self._cond.wait(remaining)

    def replies_to(self, ref_seq: int) -> list[messages.Message]:
        """Every reply received so far for ``ref_seq`` (claimed or not)."""
        with self._cond:
            return [r.message for r in self._replies.get(ref_seq, [])]

    def _claim(self, ref_seq: int, ref_type: int | None) -> Received | None:
        items = self._replies.get(ref_seq)
        if not items:
            return None
        for i, item in enumerate(items):
            if ref_type is None or getattr(item.message, "ref_type", ref_type) == ref_type:
                return items.pop(i)
        return None

    def drop_replies(self) -> None:
        """Forget replies nobody claimed (between checks)."""
        with self._cond:
            self._replies.clear()

    def hello(self, timeout: float = 2.0) -> messages.Message | None:
        """Say Hello; the Welcome (or a Reject, or None)."""
        return self.request(messages.Hello(PROTOCOL_VERSION, self.name), timeout)

    # ------------------------------------------------------------------ the stream

    def wait_event(
        self,
        match: Callable[[messages.Message], bool],
        timeout: float,
        *,
        since: float = 0.0,
    ) -> Received | None:
        """The first event arrived after ``since`` (monotonic s) that ``match`` accepts."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for ev in self.events:
                    if ev.at_s >= since and match(ev.message):
                        return ev
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.lost is not None:
                    return None
                self._cond.wait(remaining)

    def collect_states(self, duration_s: float) -> list[Received]:
        """The states that arrive during the next ``duration_s`` seconds."""
        start = time.monotonic()
        time.sleep(duration_s)
        with self._cond:
            return [s for s in self.states if s.at_s >= start]

    def latest_state(self, timeout: float = 1.0) -> messages.HandState | None:
        """The newest state, waiting up to ``timeout`` for a first one."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while not self.states:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.lost is not None:
                    return None
                self._cond.wait(remaining)
            msg = self.states[-1].message
            assert isinstance(msg, messages.HandState)
            return msg

    def next_state(self, timeout: float = 1.0) -> messages.HandState | None:
        """The first state that arrives after this call."""
        now = time.monotonic()
        deadline = now + timeout
        with self._cond:
            while True:
                if self.states and self.states[-1].at_s >= now:
                    msg = self.states[-1].message
                    assert isinstance(msg, messages.HandState)
                    return msg
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.lost is not None:
                    return None
                self._cond.wait(remaining)

    # ------------------------------------------------------------------ threads

    def _read_loop(self) -> None:
        while not self._closing.is_set():
            try:
                data = self.transport.read(65536, timeout=0.1)
            except ConnectionLost as exc:
                with self._cond:
                    self.lost = exc
                    self._cond.notify_all()
                return
            if not data:
                continue
            now = time.monotonic()
            frames = self.decoder.feed(data)
            if not frames:
                continue
            with self._cond:
                for frame in frames:
                    try:
                        msg = decode_message(frame)
                    except ProtocolError as exc:
                        self.malformed.append((frame.type, str(exc)))
                        continue
                    rec = Received(msg, now, frame.seq)
                    self.received[type(msg).__name__] += 1
                    if isinstance(msg, messages.HandState):
                        self.states.append(rec)
                    elif (ref := getattr(msg, "ref_seq", None)) is not None:
                        self._replies.setdefault(ref, []).append(rec)
                    elif 0x60 <= msg.TYPE <= 0x6F:
                        self.events.append(rec)
                    else:
                        self.other.append(rec)
                self._cond.notify_all()

    def _beat_loop(self) -> None:
        while not self._closing.wait(HEARTBEAT_PERIOD_S):
            if not self.heartbeats.is_set() or self.lost is not None:
                continue
            try:
                self.send(messages.Heartbeat(int(time.monotonic() * 1000) & 0xFFFF_FFFF))
            except ConnectionLost:
                return
