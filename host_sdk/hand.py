"""The ``Hand`` client: one URL away, plain synchronous calls, typed errors, states and events.

::

    from host_sdk import Hand

    with Hand.connect("tcp://127.0.0.1") as hand:          # or "/dev/ttyACM0", the sim's pty
        print(hand.versions())
        hand.move({"L0": 30, "R0": 30, "M0": 30}, speed_dps=60, wait=True)
        hand.set_current({"L1": 150, "R1": 150, "M1": 150})
        state = hand.state()                               # latest snapshot
        print(state.joints["finger_left_middle_joint"].position_deg)
        hand.release()

How it works: a reader thread decodes the byte stream with :class:`protocol.host.FrameDecoder`
(which resynchronises on garbage and counts what it drops), matches replies to requests by
sequence number, turns the state stream into :class:`~host_sdk.state.HandState` objects and the
event messages into :class:`~host_sdk.events.Event` objects. Callbacks (``on_state``,
``on_event``) run on a separate dispatcher thread, so a callback may itself call the hand.

Every command checks its arguments before anything is sent (``ValueError`` naming the allowed
range); a refusal by the hand raises :class:`~host_sdk.errors.CommandRejected` with its code and
reason; no answer in time raises :class:`~host_sdk.errors.CommandTimeout` naming the command.

Control lease: one client at a time may command a hand; others watch (states, events, queries).
``Hand.connect(url)`` acquires the lease (``control="acquire"``, the default), and fails with
:class:`~host_sdk.errors.LeaseError` if another client holds it; ``control="watch"`` only
watches; ``control="take_over"`` takes the lease explicitly from its holder. While it holds the
lease the client arms the hand's host watchdog and feeds it with heartbeats, so a crashed script
stops driving the hand within ``watchdog_timeout_s``.
"""

from __future__ import annotations

import collections
import itertools
import json
import logging
import math
import os
import queue
import re
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Generic, Literal, TypeVar

from host_sdk.commands import JointCommand, parse_mode
from host_sdk.errors import (
    CommandRejected,
    CommandTimeout,
    ConnectionFailed,
    ConnectionLost,
    DoraHandError,
    FingerNotPresent,
    LeaseError,
    LeaseRejected,
    MoveIncomplete,
    ProtocolViolation,
    StaleState,
    VersionMismatch,
    WaitTimeout,
)
from host_sdk.events import Event, EventKind, event_from_message
from host_sdk.joints import (
    SPEED_MAX_DPS,
    ControlMode,
    HandLayout,
    JointSpec,
    layout_for,
)
from host_sdk.state import HandState, slot_name, state_from_message
from host_sdk.transports import Transport, TransportUrl, open_transport, parse_url
from protocol import params as catalogue
from protocol.errors import ProtocolError
from protocol.host import (
    PROTOCOL_VERSION,
    FrameDecoder,
    LeaseRole,
    Posture,
    RejectCode,
    WatchdogBehaviour,
    decode_message,
    encode_message,
)
from protocol.host import limits as host_limits
from protocol.host import messages as m
from protocol.host.enums import ALL
from protocol.params import ConfigState
from protocol.units import gram_force_to_newton

__all__ = [
    "DEFAULT_COMMAND_TIMEOUT_S",
    "DEFAULT_HELLO_TIMEOUT_S",
    "DEFAULT_STALE_AFTER_S",
    "DEFAULT_TOLERANCE_DEG",
    "DEFAULT_WATCHDOG_TIMEOUT_S",
    "HEARTBEAT_INTERVAL_S",
    "ConfigDifference",
    "FingerConfig",
    "FingerVersions",
    "Hand",
    "Lease",
    "NetworkConfig",
    "Versions",
    "default_client_name",
]

log = logging.getLogger(__name__)

DEFAULT_COMMAND_TIMEOUT_S = 1.0
"""How long a command waits for its Ack/Reject or reply, s. The emulator answers in about a
millisecond; the real hand relays some requests over CAN to a finger board."""

DEFAULT_HELLO_TIMEOUT_S = 2.0
"""How long connecting waits for the hand's Welcome, s."""

CONFIG_TIMEOUT_S = 5.0
"""Timeout of configuration reads and writes (flash writes on the finger boards), s."""

HEARTBEAT_INTERVAL_S = 0.1
"""Heartbeat period while holding the lease, s: five heartbeats per default watchdog timeout."""

DEFAULT_WATCHDOG_TIMEOUT_S = 0.5
"""The host watchdog armed while holding the lease, s: PSYONIC's hand exits API mode after 300 ms
without commands (vendor-and-peers §1); 0.5 s leaves room for a busy host. None disarms it."""

MEASURED_JOINT_SPEED_DPS = 70.0
"""The joints' measured speed, °/s (hand-spec §1), for default ``move(wait=True)`` timeouts of
joints whose speed this client has not set."""

DEFAULT_TOLERANCE_DEG = 0.1
"""``move(wait=True)``'s default arrival band, ±°: the joint sensors' precision (hand-spec §1:
Hall-effect, 0.01° resolution, ±0.1° precision). A looser band returns before the joint is
there (0.5° returned at 29.5° for a 30° target)."""

MOVE_SETTLE_S = 2.0
"""Time a position move needs beyond distance/speed, s: speeding up, slowing down and settling
into ±0.1°. Assumption (not given for the real hand), measured on the emulator: a 30° move at
70 °/s is within 1° after about 0.5 s, and the last degree then settles with a time constant of
about 0.6 s: within ±0.1° 0.6 s after the command moving up to 30°, 2.2 s moving down to 0°."""

MOVE_TIMEOUT_MARGIN = 2.0
"""Factor on a move's expected time for its default timeout (a loaded host, a heavier finger)."""

MOVE_LINK_S = 0.5
"""Added to every default move timeout, s: the command's way to the finger and the states' way
back (the state stream is 60 Hz at most)."""

BLOCKED_WINDOW_S = 0.4
"""``move(wait=True)`` ends early, with :class:`MoveIncomplete` ``blocked=True``, when every
joint not yet there has, for this long in the hand's time (s), driven at nearly its current
limit while hardly moving: pressing on an object, it will not arrive however long one waits.
Measured in the emulator: joint 0 closing on the 62 mm cylinder at 700 mA creeps at about
2 °/s into the (elastic) object."""

BLOCKED_SPEED_FRACTION = 0.2
"""Hardly moving: under this fraction of the joint's move speed (°/s over °/s)."""

BLOCKED_CURRENT_FRACTION = 0.8
"""Nearly at its current limit: at least this fraction of the joint's maximum current (the
one this client set, else the vendor's 700 mA on joint 0, 400 mA on joint 1)."""

BLOCKED_MIN_SHORT_DEG = 1.0
"""Only a joint further than this from its target can count as blocked, °: one settling into
the last degree keeps the full timeout."""

DEFAULT_STALE_AFTER_S = 1.0
""":meth:`Hand.state` refuses a state older than this plus two report periods, s (a 60 Hz
stream sends one every 17 ms; a second without one means the link or the hand went quiet).
``Hand.connect(stale_after_s=...)`` changes it; ``hand.last_state`` never refuses."""

STATE_HISTORY = 16
"""Recent states kept for error messages (``WaitTimeout.recent``)."""

SUBSCRIBER_QUEUE = 1024
"""States or events a slow iterator may fall behind before the oldest are dropped (counted)."""

_POSTURES = {
    "three": Posture.THREE_FINGERS,
    "three_fingers": Posture.THREE_FINGERS,
    "3": Posture.THREE_FINGERS,
    "two": Posture.TWO_FINGERS,
    "two_fingers": Posture.TWO_FINGERS,
    "2": Posture.TWO_FINGERS,
    "two_opposite": Posture.TWO_OPPOSITE,
    "opposite": Posture.TWO_OPPOSITE,
}

_MOTION_TYPES = frozenset(
    cls.TYPE
    for cls in (
        m.ConfigureWatchdog,
        m.Reset,
        m.Release,
        m.SetPosture,
        m.GraspDistance,
        m.GraspCurrent,
        m.JointControl,
        m.SetMaxCurrent,
        m.SetSpeed,
        m.SetReportRate,
        m.RtkpRecord,
        m.RtkpClear,
        m.ConfigWrite,
        m.ConfigReset,
        m.SetNetwork,
        m.ResetNetwork,
    )
)
"""Requests that move or reconfigure the hand: they need the control lease (checked before
sending). ``Stop`` is not among them: an emergency stop goes out from any client, watchers too."""

T = TypeVar("T")


def default_client_name(program: str | None = None) -> str:
    """The name a client gives the hand unless told otherwise: ``program@host:pid``.

    Other clients see it (a :class:`~host_sdk.errors.LeaseError` names the holder), so it says
    which program on which machine holds the hand. ``program``: the script's name by default
    (``sys.argv[0]`` without its folder and ``.py``; ``python`` for ``-c`` and the REPL).
    Shortened to the protocol's 32 bytes (the host's name first, then the program's).
    """
    if program is None:
        arg0 = sys.argv[0] if sys.argv and sys.argv[0] else ""
        program = Path(arg0).name.removesuffix(".py") if arg0 not in ("", "-c", "-") else ""
        if program == "__main__" and sys.argv:
            program = Path(arg0).parent.name or "python"
        program = program or "python"
    host = socket.gethostname().split(".")[0] or "host"
    pid = f":{os.getpid()}"
    limit = host_limits.CLIENT_NAME_MAX_BYTES

    def size(text: str) -> int:
        return len(text.encode("utf-8"))

    while size(f"{program}@{host}{pid}") > limit and size(host) > 8:
        host = host[:-1]
    while size(f"{program}@{host}{pid}") > limit and program:
        program = program[:-1]
    return f"{program}@{host}{pid}"


# --------------------------------------------------------------------------- result objects


@dataclass(frozen=True)
class FingerVersions:
    """A board's firmware and configuration versions."""

    firmware: str
    config_version: int
    config_name: str
    config_state: ConfigState

    def as_json(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "firmware": self.firmware,
            "config_version": self.config_version,
            "config_name": self.config_name,
            "config_state": self.config_state.name.lower(),
        }


@dataclass(frozen=True)
class Versions:
    """Versions of the protocol, the main board and each present board (palm included)."""

    protocol: int
    main: str
    product: str
    boards: Mapping[str, FingerVersions]

    def as_json(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "protocol": self.protocol,
            "main": self.main,
            "product": self.product,
            "boards": {k: v.as_json() for k, v in self.boards.items()},
        }

    def __str__(self) -> str:
        lines = [f"product {self.product}, protocol {self.protocol}, main board {self.main}"]
        for name, v in self.boards.items():
            lines.append(
                f"  {name:<7} firmware {v.firmware}, config {v.config_version} "
                f"{v.config_name!r} ({v.config_state.name.lower()})"
            )
        return "\n".join(lines)


@dataclass(frozen=True)
class NetworkConfig:
    """The hand's Ethernet settings."""

    ip: str
    netmask: str
    gateway: str


@dataclass(frozen=True)
class ConfigDifference:
    """One parameter whose value differs from a reference (``factory``: the reference value;
    ``reference``: what the reference was, e.g. ``"catalogue default"`` or ``"was"``)."""

    name: str
    unit: str
    factory: float
    value: float
    reference: str = "catalogue default"

    def __str__(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.name}: {self.value:g}{unit} ({self.reference} {self.factory:g})"


CONFIG_FILE_FORMAT = "dorahand-finger-config/1"
"""The ``format`` field of configuration JSON files written by :meth:`FingerConfig.save`."""


@dataclass(frozen=True)
class FingerConfig:
    """A board's configuration: parameter name → value (names of :mod:`protocol.params`)."""

    finger: str
    values: Mapping[str, float]

    def diff(
        self, against: FingerConfig | Mapping[str, float] | None = None
    ) -> list[ConfigDifference]:
        """Parameters whose value differs from ``against``: another configuration (e.g. this
        board's, saved when it was new: ``FingerConfig.load("left-factory.json")``) or a
        mapping; by default the protocol catalogue's template values
        (:func:`protocol.params.factory_defaults`).

        A board's factory image is that template *plus its own factory calibration* (Hall
        zero, angle window, current limits, loop gains tuned on its motors), which the hand
        does not report apart: ``diff()`` of a board fresh from the factory lists that
        calibration (35 parameters on the emulator's finger boards), while ``diff(baseline)``
        against the board's own saved configuration is ``[]`` until something is changed.
        """
        if against is None:
            base: Mapping[str, float] = catalogue.factory_defaults()
            label = "catalogue default"
        else:
            base = against.values if isinstance(against, FingerConfig) else against
            label = "was"
        out = []
        for name, value in self.values.items():
            ref = base.get(name)
            if ref is None or _same(ref, value):
                continue
            unit = catalogue.param_by_name(name).unit
            out.append(ConfigDifference(name, unit, ref, value, label))
        return out

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the configuration as JSON (``{"format", "finger", "values"}``)."""
        p = Path(path)
        doc = {"format": CONFIG_FILE_FORMAT, "finger": self.finger, "values": dict(self.values)}
        p.write_text(json.dumps(doc, indent=2, sort_keys=False) + "\n", encoding="utf-8")
        return p

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> FingerConfig:
        """Read and check a configuration JSON file (names, types and ranges).

        :raises ValueError: not such a file, an unknown parameter, or a value out of range.
        """
        p = Path(path)
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise ValueError(f"{p}: not valid JSON ({exc})") from None
        if not isinstance(doc, dict) or not isinstance(doc.get("values"), dict):
            raise ValueError(f"{p}: not a finger configuration (no 'values' object)")
        if doc.get("format", CONFIG_FILE_FORMAT) != CONFIG_FILE_FORMAT:
            raise ValueError(f"{p}: format {doc.get('format')!r}, expected {CONFIG_FILE_FORMAT}")
        values = _check_config_values(doc["values"], where=str(p))
        return cls(str(doc.get("finger", "")), values)


def _same(a: float, b: float) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-9) or (
            math.isnan(float(a)) and math.isnan(float(b))
        )
    return a == b


def _check_config_values(values: Mapping[str, Any], where: str = "config") -> dict[str, float]:
    out: dict[str, float] = {}
    for name, value in values.items():
        try:
            param = catalogue.param_by_name(str(name))
        except ProtocolError:
            raise ValueError(f"{where}: unknown parameter {name!r}") from None
        if param.access is catalogue.Access.RO:
            raise ValueError(f"{where}: {name} is read-only (a runtime key parameter)")
        try:
            out[param.name] = catalogue.check_value(param, value)
        except ProtocolError as exc:
            raise ValueError(f"{where}: {exc}") from None
    return out


# --------------------------------------------------------------------------- plumbing


class _Pending:
    """A request waiting for its reply."""

    __slots__ = ("callback", "command", "done", "expected", "reply")

    def __init__(
        self,
        command: str,
        expected: type[m.Message] | None,
        callback: Callable[[_Pending], None] | None = None,
    ) -> None:
        self.command = command
        self.expected = expected
        self.done = threading.Event()
        self.reply: m.Message | BaseException | None = None
        self.callback = callback


_CLOSED = object()


class _Subscription(Generic[T]):
    """A bounded queue of new items for one consumer; the oldest are dropped (and counted)."""

    def __init__(self, maxlen: int = SUBSCRIBER_QUEUE) -> None:
        self._items: collections.deque[T] = collections.deque(maxlen=maxlen)
        self._cond = threading.Condition()
        self._end: BaseException | object | None = None
        self.dropped = 0

    def put(self, item: T) -> None:
        with self._cond:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(item)
            self._cond.notify_all()

    def end(self, reason: BaseException | object) -> None:
        with self._cond:
            if self._end is None:
                self._end = reason
            self._cond.notify_all()

    def get(self, timeout: float | None) -> T | object:
        """The next item; ``_CLOSED`` at the end; None on timeout; raises a stored error."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while not self._items:
                if self._end is not None:
                    if isinstance(self._end, BaseException):
                        raise self._end
                    return _CLOSED
                remaining = None if deadline is None else deadline - time.monotonic()
                if remaining is not None and remaining <= 0:
                    return None
                self._cond.wait(remaining)
            return self._items.popleft()


class Lease:
    """The control lease of this connection: ``hand.lease.acquire()`` and friends."""

    def __init__(self, hand: Hand) -> None:
        self._hand = hand
        self.role: LeaseRole = LeaseRole.NONE
        """This client's role: HOLDER, OTHER (someone else holds it) or NONE (nobody)."""
        self.holder: str = ""
        """The holder's client name as last reported ('' if unknown or nobody)."""
        self._releasing = False

    @property
    def held(self) -> bool:
        """True while this client holds the lease."""
        return self.role is LeaseRole.HOLDER

    def acquire(self) -> None:
        """Take the lease if nobody holds it.

        :raises LeaseError: another client holds it (use :meth:`take_over` to take it).
        """
        self._hand._request(m.LeaseAcquire(self._hand.client_name), "lease acquire")
        self._became_holder()

    def take_over(self) -> None:
        """Take the lease from whoever holds it (the previous holder is told)."""
        self._hand._request(m.LeaseTakeOver(self._hand.client_name), "lease take-over")
        self._became_holder()

    def release(self) -> None:
        """Give the lease back (the watchdog is disarmed first)."""
        if not self.held:
            return
        self._hand._disarm_watchdog()
        # The hand announces the release (LeaseChanged, role NONE) before it acks it: that
        # announcement is this client's own doing, not a take-over.
        self._releasing = True
        try:
            self._hand._request(m.LeaseRelease(), "lease release")
        finally:
            self._releasing = False
        self.role = LeaseRole.NONE
        self.holder = ""

    def _became_holder(self) -> None:
        self.role = LeaseRole.HOLDER
        self.holder = self._hand.client_name
        self._hand._arm_watchdog()

    def __repr__(self) -> str:
        return f"Lease(role={self.role.name}, holder={self.holder!r})"


# --------------------------------------------------------------------------- the client


class Hand:
    """A connection to one hand (real or emulated). Build it with :meth:`connect`.

    Thread-safe: commands may be called from several threads; replies are matched by sequence
    number.
    """

    def __init__(
        self,
        transport: Transport,
        *,
        url: TransportUrl | None = None,
        client_name: str | None = None,
        command_timeout_s: float = DEFAULT_COMMAND_TIMEOUT_S,
        watchdog_timeout_s: float | None = DEFAULT_WATCHDOG_TIMEOUT_S,
        watchdog_behaviour: WatchdogBehaviour = WatchdogBehaviour.HOLD,
        reconnect: bool = False,
        stale_after_s: float = DEFAULT_STALE_AFTER_S,
    ) -> None:
        """Wrap an *opened* transport; most users call :meth:`connect` instead."""
        if not stale_after_s > 0:
            raise ValueError(f"stale_after_s must be positive, got {stale_after_s!r}")
        if not command_timeout_s > 0:
            raise ValueError(f"command_timeout_s must be positive, got {command_timeout_s!r}")
        if watchdog_timeout_s is not None and not 0.05 <= watchdog_timeout_s <= 60:
            raise ValueError(
                f"watchdog_timeout_s must be 0.05…60 s or None, got {watchdog_timeout_s!r}"
            )
        if reconnect and url is None:
            raise ValueError("reconnect=True needs a URL to reconnect to")
        self.client_name = default_client_name() if client_name is None else client_name
        """The name other clients see for this one (``program@host:pid`` by default)."""
        self.stale_after_s = float(stale_after_s)
        """:meth:`state` refuses a state older than this (plus two report periods), s."""
        self._speeds_dps: dict[str, float] = {}
        """Move speeds this client set, by vendor joint name, °/s (for move timeouts)."""
        self._max_currents_ma: dict[str, float] = {}
        """Maximum currents this client set, by vendor joint name, mA (for blocked moves)."""
        self.url = url or transport.url
        self.command_timeout_s = float(command_timeout_s)
        self.watchdog_timeout_s = watchdog_timeout_s
        self.watchdog_behaviour = watchdog_behaviour
        self.reconnect = reconnect
        self.lease = Lease(self)
        self.layout: HandLayout = layout_for("3F")
        self.protocol_version = PROTOCOL_VERSION
        self.main_version = ""
        self.report_rate_hz = 0
        self._transport = transport
        self._decoder = FrameDecoder()
        self._send_lock = threading.Lock()
        self._seq = itertools.count(1)
        self._pending: dict[int, _Pending] = {}
        self._pending_lock = threading.Lock()
        self._connected = threading.Event()
        self._closing = threading.Event()
        self._lost_error: ConnectionLost | None = None
        self._peer_version: int | None = None
        self._present_mask = 0
        self._composition_changed_s = 0.0
        """Device time of the last FingerJoined/FingerLeft event (a state older than it is stale
        about which boards are present)."""
        self._last_state: HandState | None = None
        self._history: collections.deque[HandState] = collections.deque(maxlen=STATE_HISTORY)
        self._state_cond = threading.Condition()
        self._state_subs: list[_Subscription[HandState]] = []
        self._event_subs: list[_Subscription[Event]] = []
        self._subs_lock = threading.Lock()
        self._expect_events: _Subscription[Event] = _Subscription()
        self._event_subs.append(self._expect_events)
        self._state_callbacks: list[Callable[[HandState], None]] = []
        self._event_callbacks: list[Callable[[Event], None]] = []
        self._dispatch: queue.SimpleQueue[tuple[Callable[[Any], None], Any] | None] = (
            queue.SimpleQueue()
        )
        self._async_errors: collections.deque[DoraHandError] = collections.deque(maxlen=64)
        self._command_listeners: list[Callable[[m.Message], None]] = []
        self.stats: dict[str, int] = collections.Counter()
        self._threads: list[threading.Thread] = []
        self._reader: threading.Thread | None = None
        self._close_callbacks: list[Callable[[], None]] = []
        self._start_thread(self._dispatch_loop, "dispatch")
        self._start_thread(self._heartbeat_loop, "heartbeat")
        self._start_reader()

    # ------------------------------------------------------------------ connecting

    @classmethod
    def connect(
        cls,
        url: str | TransportUrl | Transport,
        *,
        timeout: float = DEFAULT_HELLO_TIMEOUT_S,
        command_timeout: float = DEFAULT_COMMAND_TIMEOUT_S,
        control: Literal["acquire", "watch", "take_over"] = "acquire",
        reconnect: bool = False,
        client_name: str | None = None,
        watchdog_timeout_s: float | None = DEFAULT_WATCHDOG_TIMEOUT_S,
        stale_after_s: float = DEFAULT_STALE_AFTER_S,
    ) -> Hand:
        """Open the link, exchange hello/version, and (by default) take the control lease.

        ``url``: ``tcp://HOST[:PORT]``, ``serial:///dev/ttyACM0``, a device path (the emulator's
        pty), ``loop://`` — or an opened :class:`~host_sdk.transports.Transport`.
        ``timeout``: for opening the link and for the hand's answer to the hello, s.
        ``control``: ``"acquire"`` (fail if another client controls the hand), ``"watch"``
        (never command), ``"take_over"`` (take control from whoever has it).
        ``reconnect``: after a lost connection, keep reopening the link in the background (and
        take the lease back if this client held it); commands raise ConnectionLost meanwhile.
        ``client_name``: what other clients see (e.g. in a LeaseError); ``program@host:pid`` by
        default (:func:`default_client_name`). ``stale_after_s``: :meth:`state` raises
        :class:`~host_sdk.errors.StaleState` for a state older than this (plus two report
        periods).

        For an in-process emulator (``firmware_sim``'s ``VirtualHand`` in virtual time) use
        ``sim.connect()``: it runs the emulator's clock while the client is open.

        :raises InvalidUrl: (ValueError) a malformed URL.
        :raises ConnectionFailed: the link cannot be opened or nothing answered the hello.
        :raises VersionMismatch: the hand speaks another protocol version (both are named).
        :raises LeaseError: ``control="acquire"`` and another client holds the lease.
        """
        if control not in ("acquire", "watch", "take_over"):
            raise ValueError(f"control must be 'acquire', 'watch' or 'take_over', got {control!r}")
        if isinstance(url, Transport):
            transport, parsed = url, None
        else:
            parsed = url if isinstance(url, TransportUrl) else parse_url(url)
            transport = open_transport(parsed, connect_timeout_s=timeout)
        try:
            hand = cls(
                transport,
                url=parsed,
                client_name=client_name,
                command_timeout_s=command_timeout,
                watchdog_timeout_s=watchdog_timeout_s,
                reconnect=reconnect,
                stale_after_s=stale_after_s,
            )
        except BaseException:
            transport.close()
            raise
        try:
            hand._hello(timeout)
            if control == "acquire":
                hand._acquire_or_explain()
            elif control == "take_over":
                hand.lease.take_over()
        except BaseException:
            hand.close()
            raise
        try:
            hand.wait_until_ready(timeout)
        except WaitTimeout:
            last = hand.last_state
            if last is None:
                log.warning("connected to %s, but no state came within %g s", hand.url, timeout)
            else:
                booting = sorted(set(last.fingers_present) - set(last.fingers_reporting))
                log.warning(
                    "connected to %s, but %s did not come up within %g s",
                    hand.url,
                    ", ".join(booting),
                    timeout,
                )
        return hand

    def _hello(self, timeout: float) -> None:
        hello = m.Hello(PROTOCOL_VERSION, self.client_name)
        pend = self._send_request(hello, "hello", m.Welcome)
        deadline = time.monotonic() + timeout
        while not pend.done.wait(0.02):
            if self._peer_version is not None:
                self._drop_pending(pend)
                raise VersionMismatch(str(PROTOCOL_VERSION), str(self._peer_version))
            if time.monotonic() >= deadline:
                self._drop_pending(pend)
                got = self._transport.bytes_read
                detail = (
                    f"{got} bytes came back but no valid frame: is it a DoraHand?"
                    if got
                    else "the hand answered nothing: is it powered, and is this its port? If "
                    "it is an in-process VirtualHand in virtual time, its clock is not running: "
                    "connect with sim.connect(), which runs it (docs/tutorial.md)"
                )
                raise ConnectionFailed(
                    f"the hand at {self.url} did not answer the hello within {timeout:g} s "
                    f"({detail})"
                )
        reply = pend.reply
        if isinstance(reply, ConnectionLost):
            raise ConnectionFailed(
                f"the hand at {self.url} closed the connection during the hello ({reply})"
            ) from reply
        if isinstance(reply, BaseException):
            raise reply
        if isinstance(reply, m.Reject):
            if reply.code is RejectCode.BAD_VERSION:
                raise VersionMismatch(str(PROTOCOL_VERSION), "another version", reply.reason)
            raise CommandRejected("hello", int(reply.code), reply.reason)
        if not isinstance(reply, m.Welcome):
            raise ProtocolViolation(f"the hand answered the hello with {type(reply).__name__}")
        if reply.protocol_version != PROTOCOL_VERSION:
            raise VersionMismatch(str(PROTOCOL_VERSION), str(reply.protocol_version))
        product = f"{int(reply.product)}F"
        try:
            self.layout = layout_for(product)
        except ValueError as exc:
            raise DoraHandError(f"the hand is a {product} hand: {exc}") from None
        self.protocol_version = reply.protocol_version
        self.main_version = reply.main_version
        self.report_rate_hz = reply.report_rate_hz
        self._present_mask = reply.present_mask
        self._composition_changed_s = 0.0  # a new session: the device's clock may have restarted
        self.lease.role = reply.lease
        self._connected.set()
        log.info("connected to %s: %s hand, main %s", self.url, product, reply.main_version)

    def _acquire_or_explain(self) -> None:
        try:
            self.lease.acquire()
        except CommandRejected as exc:
            if exc.code in (RejectCode.LEASE_HELD, RejectCode.NOT_LEASE_HOLDER):
                holder = self.lease.holder or _holder_in(exc.reason)
                raise LeaseError(
                    f"another client controls the hand ({exc.reason}); connect with "
                    "control='watch' to watch it or control='take_over' to take control",
                    holder,
                ) from exc
            raise

    # ------------------------------------------------------------------ life cycle

    def close(self) -> None:
        """Give the lease back, close the link and stop the threads (idempotent)."""
        if self._closing.is_set():
            return
        if self._connected.is_set() and self.lease.held:
            try:
                self.lease.release()
            except DoraHandError as exc:
                log.debug("lease release on close failed: %s", exc)
        self._closing.set()
        self._connected.clear()
        self._transport.close()
        self._fail_pending(ConnectionLost(f"the connection to {self.url} was closed"))
        with self._subs_lock:
            subs: list[_Subscription[Any]] = [*self._state_subs, *self._event_subs]
        for sub in subs:
            sub.end(_CLOSED)
        with self._state_cond:
            self._state_cond.notify_all()
        self._dispatch.put(None)
        me = threading.current_thread()
        for th in self._threads:
            if th is not me:
                th.join(2.0)
        for cb in reversed(self._close_callbacks):
            try:
                cb()
            except Exception:  # one failing callback must not keep the others from running
                log.exception("close callback %r raised", cb)

    def on_close(self, callback: Callable[[], None]) -> Callable[[], None]:
        """Call ``callback()`` once this client is closed (after its link and threads are).

        ``VirtualHand.connect`` uses it to stop the emulator's background clock. Returns a
        function that removes the callback.
        """
        self._close_callbacks.append(callback)
        return lambda: self._remove(self._close_callbacks, callback)

    def __enter__(self) -> Hand:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def connected(self) -> bool:
        """True while the link is up and the hello was answered."""
        return self._connected.is_set()

    def __repr__(self) -> str:
        return f"Hand({self.url}, {self.layout.product}, lease={self.lease.role.name})"

    # ------------------------------------------------------------------ properties

    @property
    def product_type(self) -> str:
        """``"3F"`` or ``"2F"``, from the hand's Welcome."""
        return self.layout.product

    @property
    def fingers_present(self) -> tuple[str, ...]:
        """Boards the hand detects (``palm``, ``left``, ``right``, ``middle``), latest known."""
        return tuple(slot_name(s) for s in range(7) if self._present_mask & (1 << s))

    # ------------------------------------------------------------------ states

    @property
    def last_state(self) -> HandState | None:
        """The latest state received, or None before the first one."""
        return self._last_state

    @property
    def max_state_age_s(self) -> float:
        """The oldest state :meth:`state` returns, s: ``stale_after_s`` plus two report periods."""
        rate = self.report_rate_hz if self.report_rate_hz > 0 else 1
        return self.stale_after_s + 2.0 / rate

    def state(self, timeout: float = 1.0) -> HandState:
        """The latest state, never a stale one; waits up to ``timeout`` s for a fresh one.

        A state is fresh while its ``age_s`` (time since it arrived) is at most
        :attr:`max_state_age_s` (``stale_after_s``, 1 s by default, plus two report periods).
        For whatever came last, however old, read :attr:`last_state`.

        :raises ConnectionLost: the link broke (and ``reconnect`` is off).
        :raises StaleState: (a WaitTimeout) no fresh state: the link or the hand went quiet; it
            says how old the newest one is and carries it (``.state``).
        :raises WaitTimeout: no state has arrived at all (is the report rate 0?).
        """
        deadline = time.monotonic() + timeout
        max_age = self.max_state_age_s
        with self._state_cond:
            while True:
                self._raise_if_lost()
                last = self._last_state
                if last is not None and last.age_s <= max_age:
                    return last
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._closing.is_set():
                    if last is None:
                        raise WaitTimeout("a first state from the hand", timeout)
                    why = (
                        "the client is closed"
                        if self._closing.is_set()
                        else "reconnecting"
                        if not self._connected.is_set()
                        else f"none came in the last {timeout:g} s"
                    )
                    raise StaleState(last, last.age_s, max_age, why)
                self._state_cond.wait(remaining)

    def wait_until_ready(self, timeout: float = DEFAULT_HELLO_TIMEOUT_S) -> HandState:
        """Wait until every board the hand detects is up and in its state stream.

        A finger just plugged in is *present* (detected, being powered, booting) for about
        0.1 s before it is operational (docs/emulator.md, hot swap); meanwhile the hand refuses
        commands to it (``FINGER_ABSENT``, "is booting"). :meth:`connect` calls this, so a
        script that connects right after a finger was plugged in finds it working. Only a state
        sent after the latest ``FINGER_JOINED``/``FINGER_LEFT`` event counts (the event arrives
        before the next state does).

        :raises WaitTimeout: a present board did not report within ``timeout`` s (or no state
            came at all).
        """
        # A finger's FingerJoined event comes at once, the next state up to a report period
        # later: a state from before the latest join or leave cannot say who is present.
        since = self._composition_changed_s
        return self.wait_for(
            lambda s: s.timestamp_s > since and set(s.fingers_present) <= set(s.fingers_reporting),
            timeout,
            "every present board to report",
        )

    def states(self, timeout: float | None = None) -> Iterator[HandState]:
        """Iterate over new states as they arrive (blocking); ends when the hand is closed.

        ``timeout``: longest wait for the next state, s (None: forever).

        :raises WaitTimeout: no state within ``timeout``.
        :raises ConnectionLost: the link broke (and ``reconnect`` is off).
        """
        sub: _Subscription[HandState] = self._subscribe(self._state_subs)
        try:
            while True:
                item = sub.get(timeout)
                if item is _CLOSED:
                    return
                if item is None:
                    raise WaitTimeout("a new state", timeout or 0.0, list(self._history))
                yield item  # type: ignore[misc]
        finally:
            with self._subs_lock:
                if sub in self._state_subs:
                    self._state_subs.remove(sub)
            self.stats["states_dropped_by_iterators"] += sub.dropped

    def on_state(self, callback: Callable[[HandState], None]) -> Callable[[], None]:
        """Call ``callback(state)`` for every new state (on the dispatcher thread).

        Returns a function that removes the callback.
        """
        self._state_callbacks.append(callback)
        return lambda: self._remove(self._state_callbacks, callback)

    def wait_for(
        self,
        predicate: Callable[[HandState], bool],
        timeout: float = 5.0,
        what: str = "the expected state",
    ) -> HandState:
        """The first state (the latest one included) for which ``predicate`` is true.

        :raises WaitTimeout: none within ``timeout`` s; it carries the recent states.
        """
        sub: _Subscription[HandState] = self._subscribe(self._state_subs)
        try:
            latest = self._last_state
            if latest is not None and predicate(latest):
                return latest
            deadline = time.monotonic() + timeout
            while True:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                item = sub.get(remaining)
                if item is None or item is _CLOSED:
                    break
                assert isinstance(item, HandState)
                if predicate(item):
                    return item
        finally:
            with self._subs_lock:
                if sub in self._state_subs:
                    self._state_subs.remove(sub)
        raise WaitTimeout(what, timeout, list(self._history))

    # ------------------------------------------------------------------ events

    def events(self, timeout: float | None = None) -> Iterator[Event]:
        """Iterate over new events (blocking); ends when the hand is closed.

        :raises WaitTimeout: no event within ``timeout`` s.
        """
        sub: _Subscription[Event] = self._subscribe(self._event_subs)
        try:
            while True:
                item = sub.get(timeout)
                if item is _CLOSED:
                    return
                if item is None:
                    raise WaitTimeout("an event", timeout or 0.0)
                yield item  # type: ignore[misc]
        finally:
            with self._subs_lock:
                if sub in self._event_subs:
                    self._event_subs.remove(sub)

    def on_event(self, callback: Callable[[Event], None]) -> Callable[[], None]:
        """Call ``callback(event)`` for every event (on the dispatcher thread).

        Returns a function that removes the callback.
        """
        self._event_callbacks.append(callback)
        return lambda: self._remove(self._event_callbacks, callback)

    def expect_event(
        self, kind: EventKind | Callable[[Event], bool], timeout: float = 5.0
    ) -> Event:
        """Consume events received since connecting (or the last expect) until one matches.

        Like pytest-embedded's ``expect``: events that arrived before the call count, so
        ``hand.stop(); hand.expect_event(...)`` has no race. Non-matching events are skipped.

        :raises WaitTimeout: no matching event within ``timeout`` s.
        """
        match = kind if callable(kind) else (lambda e: e.kind is kind)
        name = kind.value if isinstance(kind, EventKind) else "a matching event"
        deadline = time.monotonic() + timeout
        seen: list[Event] = []
        while True:
            remaining = deadline - time.monotonic()
            item = self._expect_events.get(max(0.0, remaining))
            if item is None or item is _CLOSED:
                raise WaitTimeout(f"event {name}", timeout, seen)
            assert isinstance(item, Event)
            if match(item):
                return item
            seen.append(item)

    # ------------------------------------------------------------------ queries

    def versions(self) -> Versions:
        """Main board version and each present board's firmware and config versions."""
        main = self._request(m.QueryMainVersion(), "read main version", m.MainVersion)
        assert isinstance(main, m.MainVersion)
        boards: dict[str, FingerVersions] = {}
        for slot in self._present_slots():
            fw = self._request(m.QueryFingerVersion(slot), "read finger version", m.FingerVersion)
            cfg = self._request(
                m.QueryFingerConfigVersion(slot), "read config version", m.FingerConfigVersion
            )
            assert isinstance(fw, m.FingerVersion) and isinstance(cfg, m.FingerConfigVersion)
            boards[slot_name(slot)] = FingerVersions(
                fw.version, cfg.version_num, cfg.version_name, ConfigState(int(cfg.state))
            )
        return Versions(self.protocol_version, main.version, self.product_type, boards)

    def read_product_type(self) -> str:
        """Ask the hand for its variant (``"3F"`` …)."""
        reply = self._request(m.QueryProductType(), "read product type", m.ProductTypeReply)
        assert isinstance(reply, m.ProductTypeReply)
        return f"{int(reply.product)}F"

    def report_rate(self) -> int:
        """The state stream's rate, Hz (asks the hand)."""
        reply = self._request(m.QueryReportRate(), "read report rate", m.ReportRate)
        assert isinstance(reply, m.ReportRate)
        self.report_rate_hz = reply.rate_hz
        return reply.rate_hz

    def network(self) -> NetworkConfig:
        """The hand's Ethernet settings."""
        reply = self._request(m.QueryNetwork(), "read network settings", m.NetworkSettings)
        assert isinstance(reply, m.NetworkSettings)
        return NetworkConfig(reply.ip, reply.netmask, reply.gateway)

    # ------------------------------------------------------------------ joint commands

    def send(self, command: JointCommand, *, wait: bool = True) -> None:
        """Send a :class:`~host_sdk.commands.JointCommand` (joints left out do not move).

        ``wait=False`` does not wait for the Ack (for control loops): a later Reject is raised
        by the next call (see :meth:`raise_async_errors`).
        """
        specs = [self.layout.joint(n) for n in command.targets]
        self._check_present(specs)
        mode = m.JointMode(int(command.mode))
        targets = tuple(
            m.JointTarget(s.finger, s.joint_id, mode, v)
            for s, v in zip(specs, command.targets.values(), strict=True)
        )
        msg = m.JointControl(targets)
        if wait:
            self._request(msg, f"{command.mode.name.lower()} command")
        else:
            self.raise_async_errors()
            self._send_async(msg, f"{command.mode.name.lower()} command")

    def move(
        self,
        targets_deg: Mapping[str, float],
        *,
        speed_dps: float | None = None,
        wait: bool = False,
        tolerance_deg: float = DEFAULT_TOLERANCE_DEG,
        timeout: float | None = None,
    ) -> HandState | None:
        """Position mode: move the named joints to their targets (°); others stay put.

        ``speed_dps``: set these joints' move speed first (it stays set). ``wait``: block until
        every target is reached within ``tolerance_deg`` (±0.1°, the sensors' precision,
        hand-spec §1) and return that state. ``timeout``: default from the farthest joint's
        distance at its speed (the one this client set, else the measured 70 °/s) plus
        :data:`MOVE_SETTLE_S` for speeding up, slowing down and settling, times
        :data:`MOVE_TIMEOUT_MARGIN`, plus :data:`MOVE_LINK_S`. A wait ends early when every
        joint still short of its target (by over 1°) has pushed at nearly its current limit
        while hardly moving for :data:`BLOCKED_WINDOW_S`: on an object it will not arrive.

        :raises ValueError: unknown joint or a target outside ±90° (nothing is sent).
        :raises MoveIncomplete: (a WaitTimeout) ``wait`` and joints did not get there; it names
            only those, with where each stopped and how far short (``.missed``), and whether
            they were blocked (``.blocked``) or the time ran out.
        """
        cmd = JointCommand.create(ControlMode.POSITION, targets_deg, self.layout)
        if not tolerance_deg > 0:
            raise ValueError(f"tolerance_deg must be positive, got {tolerance_deg!r}")
        if speed_dps is not None:
            self.set_speed({n: speed_dps for n in cmd.targets})
        self.send(cmd)
        if not wait:
            return None
        targets = dict(cmd.targets)
        if timeout is None:
            timeout = self._move_timeout(targets)
        watch = _MoveWatch(
            targets,
            tolerance_deg,
            self._speeds_dps,
            {n: self._max_currents_ma.get(n, self.layout.joint(n).max_current_ma) for n in targets},
        )
        try:
            return self.wait_for(watch.done, timeout, "the move")
        except (WaitTimeout, _Blocked):
            last = watch.last or self._last_state
            missed = {
                last.joints[n].alias: (last.joints[n].position_deg, v)
                for n, v in targets.items()
                if last is not None
                and n in last.joints
                and abs(last.joints[n].position_deg - v) > tolerance_deg
            }
            raise MoveIncomplete(
                missed,
                timeout,
                list(self._history),
                blocked=watch.blocked,
                tolerance_deg=tolerance_deg,
            ) from None

    def _move_timeout(self, targets: Mapping[str, float]) -> float:
        """The default timeout of a move to ``targets`` (see :meth:`move`), s."""
        start = self._last_state
        expected = 0.0
        for name, target in targets.items():
            far = 180.0
            if start is not None and name in start.joints:
                far = abs(target - start.joints[name].position_deg)
            speed = self._speeds_dps.get(name, MEASURED_JOINT_SPEED_DPS)
            expected = max(expected, far / speed)
        return (expected + MOVE_SETTLE_S) * MOVE_TIMEOUT_MARGIN + MOVE_LINK_S

    def open(
        self, *, wait: bool = False, speed_dps: float | None = None, timeout: float | None = None
    ) -> HandState | None:
        """Open the hand: every present finger to the OPEN gesture, in position mode.

        The fingers bend back to -30° at the knuckle with the outer joints and the palm bases
        at 0° (:data:`host_sdk.vendor.GESTURES_3F` ``"OPEN"``, this SDK's choice of angles),
        so an object in the hand is let go of and the hand is ready to approach the next one.
        Unlike :meth:`release` (motors off, the joints stay where they are) the joints move and
        are held there. ``wait``/``speed_dps``/``timeout`` as for :meth:`move`.

        :raises MoveIncomplete: ``wait`` and a joint did not get there.
        """
        from host_sdk.vendor import gesture

        present = {j.name for j in self.layout.joints if self._present_mask & (1 << int(j.finger))}
        targets = {n: v for n, v in gesture("OPEN").positions_deg.items() if n in present}
        if not targets:
            raise FingerNotPresent("any", self.fingers_present)
        return self.move(targets, wait=wait, speed_dps=speed_dps, timeout=timeout)

    def set_current(self, targets_ma: Mapping[str, float]) -> None:
        """Current mode: drive the named joints at these currents (mA; joint 0 ≤ 700, joint 1
        ≤ 400; not the palm)."""
        self.send(JointCommand.create(ControlMode.CURRENT, targets_ma, self.layout))

    def set_velocity(self, targets_dps: Mapping[str, float]) -> None:
        """Velocity mode: turn the named joints at these velocities (°/s, ±1000; not the palm)."""
        self.send(JointCommand.create(ControlMode.VELOCITY, targets_dps, self.layout))

    def set_force(
        self, targets: Mapping[str, float], *, unit: Literal["mN", "N", "gf"] = "mN"
    ) -> None:
        """Force mode: press with these forces on the named joints' sensors (not the palm).

        ``unit``: ``"mN"`` (the wire unit), ``"N"`` or ``"gf"`` (grams-force, the vendor GUI's).
        """
        if unit not in ("mN", "N", "gf"):
            raise ValueError(f"unit must be 'mN', 'N' or 'gf', got {unit!r}")
        scale = {"mN": 1.0, "N": 1000.0, "gf": gram_force_to_newton(1.0) * 1000.0}[unit]
        items = {k: float(v) * scale for k, v in targets.items()}
        self.send(JointCommand.create(ControlMode.FORCE, items, self.layout))

    def command(self, mode: ControlMode | int | str, targets: Mapping[str, float]) -> None:
        """Send targets in any mode (number, name or :class:`ControlMode`)."""
        self.send(JointCommand.create(parse_mode(mode), targets, self.layout))

    # ------------------------------------------------------------------ hand commands

    def stop(self, joint: str | None = None, *, finger: str | None = None) -> None:
        """Stop driving: every joint (no argument), one joint, or both joints of a finger.

        Allowed without the control lease (an emergency stop is never refused for that).
        """
        if joint is not None and finger is not None:
            raise ValueError("give a joint or a finger, not both")
        if joint is not None:
            spec = self.layout.joint(joint)
            msg = m.Stop(int(spec.finger), spec.joint_id)
        elif finger is not None:
            msg = m.Stop(self._finger_slot(finger), ALL)
        else:
            msg = m.Stop()
        self._request(msg, "stop")

    def reset(self) -> None:
        """Move every joint to zero (vendor ``hand_reset``)."""
        self._request(m.Reset(), "reset")

    def release(self) -> None:
        """Every motor off (vendor ``hand_release``): the joints stop being driven and stay
        where they are; they do not open.

        The vendor does not document what ``hand_release`` does (vendor-and-peers §2.5); this
        SDK and its emulator **assume** it cuts the drive of every joint, like a STOP that
        lets go instead of holding. Joint 0 can then be back-driven by hand; joint 1's worm
        gear holds itself (hand-spec §2), so a grasped object usually stays wedged. To let go
        of an object, open the hand: :meth:`open`. (The control lease is given back with
        ``hand.lease.release()``.)
        """
        self._request(m.Release(), "release")

    def set_posture(self, posture: Posture | int | str) -> None:
        """Turn the palm bases to a parallel posture: three, two, or two_opposite."""
        self._request(m.SetPosture(_posture(posture)), "set posture")

    def grasp(
        self,
        posture: Posture | int | str = Posture.THREE_FINGERS,
        *,
        distance_mm: float | None = None,
        currents_ma: tuple[float, float] | None = None,
    ) -> None:
        """Parallel grasp in a posture, closing to ``distance_mm`` (0…200 mm) or at a current
        pair ``(joint 0 mA ≤ 700, joint 1 mA ≤ 400)``; give exactly one."""
        p = _posture(posture)
        if (distance_mm is None) == (currents_ma is None):
            raise ValueError("grasp needs exactly one of distance_mm or currents_ma")
        if distance_mm is not None:
            if not 0 <= distance_mm <= 200:
                raise ValueError(f"grasp distance {distance_mm:g} mm is out of range [0, 200] mm")
            msg: m.Message = m.GraspDistance(p, float(distance_mm))
        else:
            assert currents_ma is not None
            if len(currents_ma) != 2:
                raise ValueError("currents_ma is a pair: (joint 0 mA, joint 1 mA)")
            i0, i1 = (float(v) for v in currents_ma)
            if not 0 <= i0 <= 700:
                raise ValueError(f"grasp joint 0 current {i0:g} mA is out of range [0, 700] mA")
            if not 0 <= i1 <= 400:
                raise ValueError(f"grasp joint 1 current {i1:g} mA is out of range [0, 400] mA")
            msg = m.GraspCurrent(p, i0, i1)
        self._request(msg, "grasp")

    def set_max_current(self, limits_ma: Mapping[str, float] | float) -> None:
        """Maximum motor current per joint, mA (joint 0 ≤ 700, joint 1 ≤ 400); a single number
        applies to every present joint."""
        items = self._per_joint(limits_ma, "max current")
        out = []
        for spec, v in items:
            if not 0 <= v <= spec.max_current_ma:
                raise ValueError(
                    f"{spec.name}: max current {v:g} mA is out of range "
                    f"[0, {spec.max_current_ma:g}] mA"
                )
            out.append(m.JointCurrentLimit(int(spec.finger), spec.joint_id, v))
        self._request(m.SetMaxCurrent(tuple(out)), "set max current")
        self._max_currents_ma.update((spec.name, v) for spec, v in items)

    def set_speed(self, speeds_dps: Mapping[str, float] | float) -> None:
        """Speed of position moves per joint, °/s (0.1…1000); a single number applies to every
        present joint."""
        items = self._per_joint(speeds_dps, "speed")
        out = []
        for spec, v in items:
            if not 0.1 <= v <= SPEED_MAX_DPS:
                raise ValueError(
                    f"{spec.name}: speed {v:g} °/s is out of range [0.1, {SPEED_MAX_DPS:g}] °/s"
                )
            out.append(m.JointSpeed(int(spec.finger), spec.joint_id, v))
        self._request(m.SetSpeed(tuple(out)), "set speed")
        self._speeds_dps.update((spec.name, v) for spec, v in items)

    def set_report_rate(self, rate_hz: int) -> None:
        """The state stream's rate, 1…60 Hz (the hand never reports faster than 60 Hz)."""
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float):
            raise ValueError(f"report rate must be a whole number of Hz, got {rate_hz!r}")
        if not float(rate_hz).is_integer() or not 1 <= rate_hz <= 60:
            raise ValueError(f"report rate {rate_hz!r} Hz is out of range [1, 60] Hz")
        self._request(m.SetReportRate(int(rate_hz)), "set report rate")
        self.report_rate_hz = int(rate_hz)

    # ------------------------------------------------------------------ maintenance

    def rtkp_get(self, finger: str | int) -> dict[str, float]:
        """A board's runtime key parameters (``rtkp.*``: CAN errors, temperatures, counts)."""
        slot = self._finger_slot(finger)
        reply = self._request(m.RtkpGet(slot), "read runtime key parameters", m.RtkpReport)
        assert isinstance(reply, m.RtkpReport)
        return {p.param.name: p.value for p in reply.params}

    def rtkp_record(self, finger: str | int) -> None:
        """Make a board record its runtime key parameters to flash now."""
        self._request(m.RtkpRecord(self._finger_slot(finger)), "record runtime key parameters")

    def rtkp_clear(self, finger: str | int) -> None:
        """Clear a board's runtime key parameters."""
        self._request(m.RtkpClear(self._finger_slot(finger)), "clear runtime key parameters")

    def config_read(self, finger: str | int) -> FingerConfig:
        """A board's whole configuration (read page by page)."""
        slot = self._finger_slot(finger)
        values: dict[str, float] = {}
        page, count = 0, 1
        while page < count:
            reply = self._request(
                m.ConfigRead(slot, page), "read configuration", m.ConfigPage, CONFIG_TIMEOUT_S
            )
            assert isinstance(reply, m.ConfigPage)
            count = reply.page_count
            values.update({p.param.name: p.value for p in reply.params})
            page += 1
        return FingerConfig(slot_name(slot), values)

    def config_write(
        self,
        finger: str | int,
        values: Mapping[str, float] | FingerConfig,
        *,
        save: bool = True,
    ) -> None:
        """Write configuration parameters; ``save`` also stores them in the board's flash.

        :raises ValueError: an unknown or read-only parameter, or a value out of range
            (checked for every value before anything is sent).
        """
        slot = self._finger_slot(finger)
        raw = values.values if isinstance(values, FingerConfig) else values
        checked = _check_config_values(raw)
        if not checked:
            raise ValueError("no configuration values to write")
        items = [m.ParamValue.named(k, v) for k, v in checked.items()]
        chunk = 128
        for start in range(0, len(items), chunk):
            part = tuple(items[start : start + chunk])
            last = start + chunk >= len(items)
            self._request(
                m.ConfigWrite(slot, part, save and last),
                "write configuration",
                timeout=CONFIG_TIMEOUT_S,
            )

    def config_reset(self, finger: str | int, *, save: bool = True) -> None:
        """Restore a finger board's factory configuration (the board's own image: catalogue
        defaults and its factory calibration); ``save`` also stores it in flash, replacing a
        changed stored configuration (see :meth:`FingerConfig.diff`)."""
        slot = self._finger_slot(finger)
        self._request(m.ConfigReset(slot, save), "reset configuration", timeout=CONFIG_TIMEOUT_S)

    def set_network(self, ip: str, netmask: str, gateway: str = "0.0.0.0") -> None:
        """Set the hand's IPv4 address, netmask and gateway (takes effect on the hand's side;
        reconnect to the new address)."""
        try:
            msg = m.SetNetwork(ip, netmask, gateway)
        except ProtocolError as exc:
            raise ValueError(str(exc)) from None
        self._request(msg, "set network")

    def reset_network(self) -> None:
        """Restore the hand's factory network settings."""
        self._request(m.ResetNetwork(), "reset network")

    # ------------------------------------------------------------------ control-loop support

    def raise_async_errors(self) -> None:
        """Raise the first Reject (or timeout) of a command sent with ``wait=False``."""
        if self._async_errors:
            raise self._async_errors.popleft()

    def add_command_listener(self, listener: Callable[[m.Message], None]) -> Callable[[], None]:
        """Call ``listener(msg)`` for every command sent (e.g. to mark a recording); returns a
        remover."""
        self._command_listeners.append(listener)
        return lambda: self._remove(self._command_listeners, listener)

    # ------------------------------------------------------------------ internals: requests

    def _next_seq(self) -> int:
        return next(self._seq) & 0xFFFF

    def _send_request(
        self,
        msg: m.Message,
        command: str,
        expected: type[m.Message] | None,
        callback: Callable[[_Pending], None] | None = None,
    ) -> _Pending:
        pend = _Pending(command, expected, callback)
        with self._send_lock:
            seq = self._next_seq()
            frame = encode_message(msg, seq)
            with self._pending_lock:
                self._pending[seq] = pend
            try:
                self._transport.write(frame)
            except ConnectionLost:
                with self._pending_lock:
                    self._pending.pop(seq, None)
                raise
        for listener in list(self._command_listeners):
            listener(msg)
        return pend

    def _drop_pending(self, pend: _Pending) -> None:
        with self._pending_lock:
            for seq, p in list(self._pending.items()):
                if p is pend:
                    del self._pending[seq]

    def _check_sendable(self, msg: m.Message) -> None:
        self._raise_if_lost()
        if not self._connected.is_set():
            raise ConnectionLost(f"not connected to {self.url}")
        if msg.TYPE in _MOTION_TYPES and not self.lease.held:
            who = f"'{self.lease.holder}'" if self.lease.holder else "another client"
            why = (
                f"{who} controls the hand"
                if self.lease.role is LeaseRole.OTHER
                else "this client does not hold the control lease"
            )
            raise LeaseError(
                f"cannot send {type(msg).__name__}: {why}; "
                "call hand.lease.acquire() or hand.lease.take_over()",
                self.lease.holder if self.lease.role is LeaseRole.OTHER else "",
            )

    def _request(
        self,
        msg: m.Message,
        command: str,
        expected: type[m.Message] | None = None,
        timeout: float | None = None,
    ) -> m.Message | None:
        self._check_sendable(msg)
        wait_s = self.command_timeout_s if timeout is None else timeout
        pend = self._send_request(msg, command, expected)
        if not pend.done.wait(wait_s):
            self._drop_pending(pend)
            self._raise_if_lost()
            raise CommandTimeout(command, wait_s)
        return self._result(pend)

    def _send_async(self, msg: m.Message, command: str) -> None:
        self._check_sendable(msg)

        def done(p: _Pending) -> None:
            try:
                self._result(p)
            except DoraHandError as exc:
                self._async_errors.append(exc)

        self._send_request(msg, command, None, done)

    def _result(self, pend: _Pending) -> m.Message | None:
        reply = pend.reply
        if isinstance(reply, BaseException):
            raise reply
        if isinstance(reply, m.Reject):
            raise _rejection(pend.command, reply)
        if pend.expected is None:
            if not isinstance(reply, m.Ack):
                raise ProtocolViolation(
                    f"{pend.command}: expected an Ack, got {type(reply).__name__}"
                )
            return None
        if not isinstance(reply, pend.expected):
            raise ProtocolViolation(
                f"{pend.command}: expected {pend.expected.__name__}, got {type(reply).__name__}"
            )
        return reply

    def _fail_pending(self, error: BaseException) -> None:
        with self._pending_lock:
            pending = list(self._pending.values())
            self._pending.clear()
        for p in pending:
            p.reply = error
            p.done.set()
            if p.callback is not None:
                p.callback(p)

    def _raise_if_lost(self) -> None:
        if self._lost_error is not None and not self._connected.is_set():
            raise self._lost_error

    # ------------------------------------------------------------------ internals: lease

    def _arm_watchdog(self) -> None:
        if self.watchdog_timeout_s is None:
            return
        self._request(
            m.ConfigureWatchdog(round(self.watchdog_timeout_s * 1000), self.watchdog_behaviour),
            "configure watchdog",
        )

    def _disarm_watchdog(self) -> None:
        if self.watchdog_timeout_s is None:
            return
        try:
            self._request(m.ConfigureWatchdog(0), "disarm watchdog", timeout=0.5)
        except DoraHandError as exc:
            log.debug("disarming the watchdog failed: %s", exc)

    # ------------------------------------------------------------------ internals: helpers

    def _present_slots(self) -> list[int]:
        return [s for s in range(7) if self._present_mask & (1 << s)]

    def _check_present(self, specs: Iterable[JointSpec]) -> None:
        for spec in specs:
            if not self._present_mask & (1 << int(spec.finger)):
                raise FingerNotPresent(spec.finger.label, self.fingers_present)

    def _finger_slot(self, finger: str | int) -> int:
        if isinstance(finger, int) and not isinstance(finger, bool):
            slot = finger
        else:
            key = str(finger).strip().lower()
            names = {f.label: int(f) for f in self.layout.fingers}
            if key.isdigit():
                slot = int(key)
            elif key in names:
                slot = names[key]
            else:
                known = ", ".join(f.label for f in self.layout.fingers)
                raise ValueError(f"unknown finger {finger!r}; known: {known}")
        if slot not in [int(f) for f in self.layout.fingers]:
            known = ", ".join(f"{int(f)} {f.label}" for f in self.layout.fingers)
            raise ValueError(f"no board {slot} on the {self.product_type} hand; known: {known}")
        if not self._present_mask & (1 << slot):
            raise FingerNotPresent(slot_name(slot), self.fingers_present)
        return slot

    def _per_joint(
        self, values: Mapping[str, float] | float, what: str
    ) -> list[tuple[JointSpec, float]]:
        if isinstance(values, Mapping):
            out = []
            seen: set[JointSpec] = set()
            for name, v in values.items():
                spec = self.layout.joint(name)
                if spec in seen:
                    raise ValueError(f"{spec.name} is given twice")
                seen.add(spec)
                out.append((spec, _number(v, f"{spec.name} {what}")))
            if not out:
                raise ValueError(f"no joints given for {what}")
            self._check_present(s for s, _ in out)
            return out
        v = _number(values, what)
        present = [j for j in self.layout.joints if self._present_mask & (1 << int(j.finger))]
        if not present:
            raise FingerNotPresent("any", self.fingers_present)
        return [(j, v) for j in present]

    def _subscribe(self, subs: list[_Subscription[T]]) -> _Subscription[T]:
        """A new subscription; ended at once if the hand is closed or the link is gone."""
        sub: _Subscription[T] = _Subscription()
        with self._subs_lock:
            if self._closing.is_set():
                sub.end(_CLOSED)
            elif self._lost_error is not None and not self.reconnect:
                sub.end(self._lost_error)
            subs.append(sub)
        return sub

    @staticmethod
    def _remove(items: list[Any], item: Any) -> None:
        if item in items:
            items.remove(item)

    # ------------------------------------------------------------------ internals: threads

    def _start_thread(self, target: Callable[[], None], name: str) -> threading.Thread:
        th = threading.Thread(target=target, name=f"Hand({self.url}):{name}", daemon=True)
        self._threads.append(th)
        th.start()
        return th

    def _start_reader(self) -> None:
        self._reader = self._start_thread(self._read_loop, "reader")

    def _read_loop(self) -> None:
        transport, decoder = self._transport, self._decoder
        while not self._closing.is_set():
            try:
                data = transport.read(4096, timeout=0.2)
            except ConnectionLost as exc:
                if not self._closing.is_set():
                    self._connection_lost(exc)
                return
            if not data:
                continue
            for frame in decoder.feed(data):
                try:
                    msg = decode_message(frame)
                except ProtocolError as exc:
                    self.stats["malformed_messages"] += 1
                    log.debug("dropped a malformed message of type %#04x: %s", frame.type, exc)
                    continue
                try:
                    self._handle(msg)
                except Exception:  # one bad message must not kill the reader
                    log.exception("error while handling %s", type(msg).__name__)
            for rejected in decoder.pop_rejected():
                if rejected.version != PROTOCOL_VERSION:
                    self._peer_version = rejected.version
                self.stats["rejected_frames"] += 1

    def _handle(self, msg: m.Message) -> None:
        if isinstance(msg, m.HandState):
            self._on_hand_state(msg)
            return
        ref = getattr(msg, "ref_seq", None)
        if ref is not None:
            with self._pending_lock:
                pend = self._pending.pop(ref, None)
            if pend is None:
                self.stats["unmatched_replies"] += 1
                log.debug("reply %s to unknown seq %d", type(msg).__name__, ref)
                return
            pend.reply = msg
            pend.done.set()
            if pend.callback is not None:
                pend.callback(pend)
            return
        event = event_from_message(msg, self.layout)
        if event is None:
            self.stats["unexpected_messages"] += 1
            return
        self._on_event(event)

    def _on_hand_state(self, msg: m.HandState) -> None:
        state = state_from_message(msg, self.layout)
        last = self._last_state
        if last is not None and (state.seq - last.seq) & 0xFFFF_FFFF > 1:
            self.stats["states_missed"] += ((state.seq - last.seq) & 0xFFFF_FFFF) - 1
        self.stats["states_received"] += 1
        self._present_mask = msg.present_mask
        with self._state_cond:
            self._last_state = state
            self._history.append(state)
            self._state_cond.notify_all()
        with self._subs_lock:
            subs = list(self._state_subs)
        for sub in subs:
            sub.put(state)
        for cb in list(self._state_callbacks):
            self._dispatch.put((cb, state))

    def _on_event(self, event: Event) -> None:
        msg = event.message
        if isinstance(msg, m.LeaseChanged):
            was_holder = self.lease.held
            self.lease.role = msg.role
            self.lease.holder = msg.holder
            if was_holder and msg.role is LeaseRole.OTHER:
                log.warning(
                    "control of the hand was taken over by %s", msg.holder or "another client"
                )
            elif was_holder and msg.role is LeaseRole.NONE and not self.lease._releasing:
                log.warning("the hand freed this client's control lease")
        elif isinstance(msg, m.FingerJoined):
            self._present_mask |= 1 << msg.slot
        elif isinstance(msg, m.FingerLeft):
            self._present_mask &= ~(1 << msg.slot)
        if isinstance(msg, m.FingerJoined | m.FingerLeft) and event.timestamp_s is not None:
            self._composition_changed_s = max(self._composition_changed_s, event.timestamp_s)
        self.stats[f"event_{event.kind.value}"] += 1
        with self._subs_lock:
            subs = list(self._event_subs)
        for sub in subs:
            sub.put(event)
        for cb in list(self._event_callbacks):
            self._dispatch.put((cb, event))

    def _dispatch_loop(self) -> None:
        while True:
            item = self._dispatch.get()
            if item is None:
                return
            cb, arg = item
            try:
                cb(arg)
            except Exception:  # a user callback must not stop the others
                log.exception("callback %r raised", cb)

    def _heartbeat_loop(self) -> None:
        while not self._closing.wait(HEARTBEAT_INTERVAL_S):
            if not (self._connected.is_set() and self.lease.held):
                continue
            try:
                with self._send_lock:
                    frame = encode_message(
                        m.Heartbeat(int(time.monotonic() * 1000) & 0xFFFF_FFFF), self._next_seq()
                    )
                    self._transport.write(frame)
            except ConnectionLost:
                continue  # the reader reports it

    def _connection_lost(self, exc: ConnectionLost) -> None:
        self._connected.clear()
        with self._subs_lock:
            self._lost_error = ConnectionLost(f"lost the connection to {self.url}: {exc}")
        self._fail_pending(self._lost_error)
        log.warning("%s", self._lost_error)
        self._on_event(Event(EventKind.CONNECTION_LOST, str(self._lost_error)))
        if self.reconnect and self.url is not None:
            self._start_thread(self._reconnect_loop, "reconnect")
            return
        with self._subs_lock:
            subs: list[_Subscription[Any]] = [*self._state_subs, *self._event_subs]
            for sub in subs:
                sub.end(self._lost_error)
        with self._state_cond:
            self._state_cond.notify_all()

    def _reconnect_loop(self) -> None:
        had_lease = self.lease.held
        delay = 0.1
        while not self._closing.is_set():
            if self._closing.wait(delay):
                return
            delay = min(delay * 2, 2.0)
            try:
                transport = open_transport(self.url)
            except DoraHandError as exc:
                log.debug("reconnect to %s failed: %s", self.url, exc)
                continue
            self._transport = transport
            self._decoder = FrameDecoder()
            self._start_reader()
            try:
                self._hello(DEFAULT_HELLO_TIMEOUT_S)
                self._lost_error = None
                if had_lease:
                    self._acquire_or_explain()
            except DoraHandError as exc:
                log.warning("reconnected to %s but: %s", self.url, exc)
                transport.close()
                continue
            self._on_event(Event(EventKind.RECONNECTED, f"reconnected to {self.url}"))
            return


class _MoveWatch:
    """The predicate of ``move(wait=True)``: arrived, or blocked — every joint still short of
    its target (by over :data:`BLOCKED_MIN_SHORT_DEG`) has, for :data:`BLOCKED_WINDOW_S` of the
    hand's time, pushed at nearly its current limit while moving at a fraction of its speed
    (pressing on an object, the position loop saturated)."""

    def __init__(
        self,
        targets: Mapping[str, float],
        tolerance_deg: float,
        speeds_dps: Mapping[str, float],
        max_currents_ma: Mapping[str, float],
    ) -> None:
        self.targets = targets
        self.tolerance_deg = tolerance_deg
        self.speeds_dps = speeds_dps
        self.max_currents_ma = max_currents_ma
        self.blocked = False
        self.last: HandState | None = None
        self._history: dict[str, collections.deque[tuple[float, float, float]]] = {
            n: collections.deque() for n in targets
        }
        """Joint → recent (hand time s, position °, |current| mA)."""

    def done(self, s: HandState) -> bool:
        self.last = s
        short: list[str] = []
        for name, target in self.targets.items():
            if name not in s.joints:
                short.append(name)
                continue
            js = s.joints[name]
            if abs(js.position_deg - target) > self.tolerance_deg:
                short.append(name)
            hist = self._history[name]
            hist.append((s.timestamp_s, js.position_deg, abs(js.current_ma)))
            while len(hist) > 2 and s.timestamp_s - hist[1][0] >= BLOCKED_WINDOW_S:
                hist.popleft()
        if not short:
            return True
        if all(self._is_blocked(name, s) for name in short):
            self.blocked = True
            raise _Blocked
        return False

    def _is_blocked(self, name: str, s: HandState) -> bool:
        if name not in s.joints:
            return False
        if abs(s.joints[name].position_deg - self.targets[name]) <= BLOCKED_MIN_SHORT_DEG:
            return False
        hist = self._history[name]
        t0, p0, _ = hist[0]
        t1, p1, _ = hist[-1]
        if t1 - t0 < BLOCKED_WINDOW_S:
            return False
        speed = self.speeds_dps.get(name, MEASURED_JOINT_SPEED_DPS)
        if abs(p1 - p0) > BLOCKED_SPEED_FRACTION * speed * (t1 - t0):
            return False
        limit = self.max_currents_ma[name]
        return limit > 0 and min(i for _, _, i in hist) >= BLOCKED_CURRENT_FRACTION * limit


class _Blocked(Exception):
    """Raised by :meth:`_MoveWatch.done` to end the wait (turned into MoveIncomplete)."""


_HOLDER_IN_REASON = (
    re.compile(r"^(?P<name>.+) holds the control lease$"),
    re.compile(r"held by (?P<name>.+)$"),
)
"""How a lease refusal's reason names the holder (the emulator's form, then a short one)."""


def _holder_in(reason: str) -> str:
    for pattern in _HOLDER_IN_REASON:
        found = pattern.search(reason.strip())
        if found:
            return found.group("name")
    return ""


def _number(value: Any, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{what}: {value!r} is not a number")
    if not math.isfinite(value):
        raise ValueError(f"{what}: {value!r} is not a finite number")
    return float(value)


def _posture(posture: Posture | int | str) -> Posture:
    if isinstance(posture, Posture):
        return posture
    if isinstance(posture, int) and not isinstance(posture, bool) and 0 <= posture <= 2:
        return Posture(posture)
    key = str(posture).strip().lower()
    if key in _POSTURES:
        return _POSTURES[key]
    raise ValueError(f"unknown posture {posture!r}; known: three (0), two (1), two_opposite (2)")


def _rejection(command: str, reply: m.Reject) -> CommandRejected:
    code = reply.code
    reason = reply.reason or code.description
    if code in (RejectCode.NOT_LEASE_HOLDER, RejectCode.LEASE_HELD):
        return LeaseRejected(command, int(code), reason)
    return CommandRejected(command, int(code), reason)
