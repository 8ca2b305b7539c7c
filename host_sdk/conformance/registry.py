"""The check registry: each check is a small function registered with :func:`check`.

A check gets the run's :class:`Context` and either returns what it observed (a short string:
it passed), raises :class:`CheckFailed` (observed and expected), or :class:`CheckSkipped` (why it
does not apply to this device). Checks run in registration order within the order of
:data:`GROUPS`; each module of :mod:`host_sdk.conformance.checks` registers one group.

::

    @check("queries", "report_rate", "QueryReportRate is answered by ReportRate")
    def report_rate(ctx: Context) -> str:
        reply = ctx.expect_reply(messages.QueryReportRate(), messages.ReportRate)
        return f"{reply.rate_hz} Hz"
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, TypeVar

from host_sdk.conformance.link import DEFAULT_REPLY_TIMEOUT_S, RawLink
from protocol.host import RejectCode, messages

__all__ = [
    "CHECKS",
    "GROUPS",
    "Check",
    "CheckFailed",
    "CheckSkipped",
    "Context",
    "check",
    "describe",
]

GROUPS = ("handshake", "queries", "commands", "lease", "watchdog", "stream", "malformed", "link")
"""Check groups, in the order they run."""

M = TypeVar("M", bound=messages.Message)


class CheckFailed(AssertionError):
    """The device did not do what the protocol requires."""

    def __init__(self, observed: str, expected: str, detail: str = "") -> None:
        super().__init__(f"{observed} (expected {expected})")
        self.observed = observed
        self.expected = expected
        self.detail = detail


class CheckSkipped(Exception):
    """The check does not apply to this device (the message says why)."""


@dataclass(frozen=True)
class Check:
    """A registered check."""

    group: str
    name: str
    description: str
    func: Callable[[Context], str]
    expected: str = ""

    @property
    def id(self) -> str:
        """``group.name``."""
        return f"{self.group}.{self.name}"


CHECKS: list[Check] = []
"""Every registered check (filled when :mod:`host_sdk.conformance.checks` is imported)."""


def check(
    group: str, name: str, description: str, expected: str = ""
) -> Callable[[Callable[[Context], str]], Callable[[Context], str]]:
    """Register a check function under ``group.name``."""
    if group not in GROUPS:
        raise ValueError(f"unknown check group {group!r}; groups: {', '.join(GROUPS)}")

    def register(func: Callable[[Context], str]) -> Callable[[Context], str]:
        if any(c.group == group and c.name == name for c in CHECKS):
            raise ValueError(f"check {group}.{name} is registered twice")
        CHECKS.append(Check(group, name, description, func, expected))
        return func

    return register


def describe(msg: messages.Message | None) -> str:
    """A short readable form of a device's answer, for reports."""
    if msg is None:
        return "no answer"
    if isinstance(msg, messages.Reject):
        return f"Reject {msg.code.name} ({msg.reason!r})"
    if isinstance(msg, messages.Ack):
        return f"Ack ref_seq={msg.ref_seq} ref_type={msg.ref_type:#04x}"
    return type(msg).__name__


@dataclass
class Context:
    """What every check may use: the device's URL, the main link (said Hello, holds the lease,
    sends heartbeats), and a way to open more links.

    ``welcome``: the Welcome the main link got. ``present_slots``: the boards present at the
    start. ``notes``: values checks record for later ones and for the report header.
    """

    url: str
    link: RawLink
    welcome: messages.Welcome
    reply_timeout_s: float = DEFAULT_REPLY_TIMEOUT_S
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def present_slots(self) -> tuple[int, ...]:
        """Slots present in the Welcome's mask (0 = palm)."""
        return tuple(s for s in range(7) if self.welcome.present_mask & (1 << s))

    @property
    def finger_slots(self) -> tuple[int, ...]:
        """Present finger slots (1…6)."""
        return tuple(s for s in self.present_slots if s)

    def absent_slot(self) -> int | None:
        """A slot number 1…6 with no finger in it, or None."""
        for s in range(6, 0, -1):
            if s not in self.present_slots:
                return s
        return None

    @contextlib.contextmanager
    def second_link(self, name: str = "conformance-2", *, hello: bool = True) -> Iterator[RawLink]:
        """Another connection to the device (closed afterwards).

        :raises CheckSkipped: the device does not accept a second connection (a serial link).
        """
        if not self.url.startswith("tcp:"):
            raise CheckSkipped("a serial link has one host only; run over TCP for lease checks")
        try:
            other = RawLink.open(self.url, name=name)
        except Exception as exc:  # a serial device has one link only
            raise CheckSkipped(f"cannot open a second connection: {exc}") from exc
        try:
            if hello:
                w = other.hello(self.reply_timeout_s * 2)
                if not isinstance(w, messages.Welcome):
                    raise CheckSkipped(
                        f"a second connection is not served (Hello answered by {describe(w)})"
                    )
            yield other
        finally:
            other.close()

    # ---- helpers for checks ----

    def reply(self, msg: messages.Message, link: RawLink | None = None) -> messages.Message | None:
        """Send ``msg`` on ``link`` (default: the main link) and return its answer or None."""
        return (link or self.link).request(msg, self.reply_timeout_s)

    def expect_reply(
        self, msg: messages.Message, expected: type[M], link: RawLink | None = None
    ) -> M:
        """Send ``msg``; its answer, which must be of type ``expected`` with matching fields.

        :raises CheckFailed: anything else (a Reject, the wrong type, no answer).
        """
        lk = link or self.link
        seq = lk.send(msg)
        got = lk.wait_reply(seq, self.reply_timeout_s)
        if not isinstance(got, expected):
            raise CheckFailed(describe(got), f"{expected.__name__} answering seq {seq}")
        if isinstance(got, messages.Ack) and got.ref_type != msg.TYPE:
            raise CheckFailed(f"Ack with ref_type {got.ref_type:#04x}", f"ref_type {msg.TYPE:#04x}")
        return got

    def expect_ack(self, msg: messages.Message, link: RawLink | None = None) -> str:
        """Send ``msg``; it must be acknowledged. Returns a description."""
        t0 = time.monotonic()
        self.expect_reply(msg, messages.Ack, link)
        return f"Ack in {(time.monotonic() - t0) * 1e3:.1f} ms"

    def expect_reject(
        self,
        msg: messages.Message,
        codes: RejectCode | tuple[RejectCode, ...],
        link: RawLink | None = None,
    ) -> messages.Reject:
        """Send ``msg``; it must be refused with one of ``codes``."""
        allowed = codes if isinstance(codes, tuple) else (codes,)
        lk = link or self.link
        seq = lk.send(msg)
        got = lk.wait_reply(seq, self.reply_timeout_s)
        want = " or ".join(f"Reject {c.name}" for c in allowed)
        if not isinstance(got, messages.Reject) or got.code not in allowed:
            raise CheckFailed(describe(got), want)
        if got.ref_type != msg.TYPE:
            raise CheckFailed(f"Reject with ref_type {got.ref_type:#04x}", f"{msg.TYPE:#04x}")
        if not got.reason:
            raise CheckFailed("Reject without a reason", "a reason a person can act on")
        return got

    def probe(self, link: RawLink | None = None) -> str:
        """The link still works: QueryReportRate is answered."""
        lk = link or self.link
        got = lk.request(messages.QueryReportRate(), self.reply_timeout_s)
        if not isinstance(got, messages.ReportRate):
            raise CheckFailed(
                f"the next request got {describe(got)}",
                "the same session keeps working (QueryReportRate answered)",
            )
        return f"session still answers ({got.rate_hz} Hz)"
