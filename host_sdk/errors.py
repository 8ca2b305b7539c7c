"""The exception tree of the host SDK.

Every failure the SDK reports to a user is one of these; a bad *argument* (an unknown joint, a
target out of range, a malformed URL) is a :class:`ValueError` raised before anything is sent.
Errors from lower layers (``OSError``, ``serial.SerialException``, :mod:`protocol` decode errors)
are translated at the boundary with ``raise ... from``, so the original stays in ``__cause__``.

::

    DoraHandError
    ├── TransportError            the byte stream to the hand
    │   ├── ConnectionFailed      cannot open, or nothing answered (also ConnectionError)
    │   └── ConnectionLost        an open link broke: unplugged, reset (also ConnectionError)
    ├── InvalidUrl                a hand URL the SDK does not understand (also ValueError)
    ├── VersionMismatch           the hand speaks another protocol version (says both)
    ├── ProtocolViolation         the hand answered with something the protocol does not allow
    ├── CommandError              a command did not succeed
    │   ├── CommandRejected       the hand refused it: ``code``, ``reason`` (from protocol.host)
    │   │   └── LeaseRejected     … because another client holds the lease (also LeaseError)
    │   └── CommandTimeout        no answer in time; names the command (also TimeoutError)
    ├── LeaseError                another client controls the hand (take over explicitly)
    ├── FingerNotPresent          a command names a finger that is not plugged in (also ValueError)
    ├── WaitTimeout               ``wait_for``/``expect`` saw no matching state in time
    │   │                         (also TimeoutError; carries the recent states)
    │   ├── MoveIncomplete        ``move(wait=True)``: joints that did not arrive, and by how much
    │   └── StaleState            ``state()``: the newest state is too old (the link went quiet)
    └── StrategyError             a vendor strategy or flat vector is malformed (also ValueError)

Example::

    >>> from host_sdk.errors import CommandRejected, CommandTimeout
    >>> err = CommandRejected("move", code=3, reason="joint out of range")
    >>> str(err)
    'move rejected by the hand: joint out of range (code 3)'
    >>> isinstance(CommandTimeout("stop", 0.5), TimeoutError)
    True
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = [
    "CommandError",
    "CommandRejected",
    "CommandTimeout",
    "ConnectionFailed",
    "ConnectionLost",
    "DoraHandError",
    "FingerNotPresent",
    "InvalidUrl",
    "LeaseError",
    "LeaseRejected",
    "MoveIncomplete",
    "ProtocolViolation",
    "StaleState",
    "StrategyError",
    "TransportError",
    "VersionMismatch",
    "WaitTimeout",
]


class DoraHandError(Exception):
    """Base of every error the host SDK raises (argument errors are plain ``ValueError``)."""


class TransportError(DoraHandError):
    """The byte stream to the hand failed."""


class ConnectionFailed(TransportError, ConnectionError):
    """The link could not be opened, or the hand did not answer the hello in time."""


class ConnectionLost(TransportError, ConnectionError):
    """An open link broke (cable pulled, peer reset, emulator stopped, transport closed)."""


class InvalidUrl(DoraHandError, ValueError):
    """A hand URL the SDK does not understand; the message lists the accepted forms."""


class VersionMismatch(DoraHandError):
    """The hand speaks a protocol version this SDK does not; the message gives both."""

    def __init__(self, ours: str, theirs: str, detail: str = "") -> None:
        self.ours = ours
        self.theirs = theirs
        msg = f"protocol version mismatch: this SDK speaks {ours}, the hand speaks {theirs}"
        if detail:
            msg += f" ({detail})"
        super().__init__(msg)


class ProtocolViolation(DoraHandError):
    """The hand sent a reply the protocol does not allow here (wrong type, bad payload)."""


class CommandError(DoraHandError):
    """A command to the hand did not succeed."""

    def __init__(self, command: str, message: str) -> None:
        self.command = command
        super().__init__(message)


class CommandRejected(CommandError):
    """The hand refused a command; ``code`` and ``reason`` come from its reject message."""

    def __init__(self, command: str, code: int, reason: str) -> None:
        self.code = code
        self.reason = reason
        super().__init__(command, f"{command} rejected by the hand: {reason} (code {code})")


class CommandTimeout(CommandError, TimeoutError):
    """No answer to a command within ``timeout_s``."""

    def __init__(self, command: str, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        super().__init__(command, f"no answer to {command} within {timeout_s:g} s")


class LeaseError(DoraHandError):
    """This client does not hold the control lease (another one does, or it was taken over).

    ``holder``: the name of the client that holds it, where the hand said ('' if not known).
    """

    def __init__(self, message: str, holder: str = "") -> None:
        self.holder = holder
        super().__init__(message)


class LeaseRejected(CommandRejected, LeaseError):
    """The hand refused a command because this client does not hold the control lease."""


class FingerNotPresent(DoraHandError, ValueError):
    """A command names a finger that the hand does not report as present."""

    def __init__(self, finger: str, present: Sequence[str]) -> None:
        self.finger = finger
        self.present = tuple(present)
        have = ", ".join(self.present) or "none"
        super().__init__(f"the {finger} finger is not plugged in (present: {have})")


class WaitTimeout(DoraHandError, TimeoutError):
    """No state matched a ``wait_for`` predicate in time; ``recent`` holds the last states seen."""

    def __init__(self, what: str, timeout_s: float, recent: Sequence[object] = ()) -> None:
        self.what = what
        self.timeout_s = timeout_s
        self.recent = tuple(recent)
        msg = f"{what} did not happen within {timeout_s:g} s"
        if self.recent:
            msg += f"; last state: {self.recent[-1]}"
        super().__init__(msg)


class MoveIncomplete(WaitTimeout):
    """``move(wait=True)`` ended with joints short of their targets.

    ``missed``: alias → (position °, target °) of each joint that did not arrive, and only
    those. ``blocked``: the wait ended early because those joints pushed at their current limit
    while hardly moving, short of their targets (held by an object or a hard stop), not at the
    timeout.
    """

    def __init__(
        self,
        missed: dict[str, tuple[float, float]],
        timeout_s: float,
        recent: Sequence[object] = (),
        *,
        blocked: bool = False,
        tolerance_deg: float = 0.0,
    ) -> None:
        self.missed = dict(missed)
        self.blocked = blocked
        parts = ", ".join(
            f"{alias} at {pos:.2f}° ({abs(target - pos):.2f}° short of {target:g}°)"
            for alias, (pos, target) in self.missed.items()
        )
        self.what = f"the move ({parts})"
        self.timeout_s = timeout_s
        self.recent = tuple(recent)
        within = f" within ±{tolerance_deg:g}°" if tolerance_deg else ""
        if blocked:
            msg = (
                f"the move stopped short{within}: {parts}; these joints push at their current "
                "limit without getting there (blocked by an object or a hard stop?)"
            )
        else:
            msg = f"the move did not arrive{within} in {timeout_s:.2f} s: {parts}"
        DoraHandError.__init__(self, msg)


class StaleState(WaitTimeout):
    """The newest state from the hand is older than allowed (``age_s``); ``state`` is it."""

    def __init__(self, state: object, age_s: float, max_age_s: float, why: str = "") -> None:
        self.state = state
        self.age_s = age_s
        self.what = "a fresh state"
        self.timeout_s = max_age_s
        self.recent = (state,)
        detail = f" ({why})" if why else ""
        DoraHandError.__init__(
            self,
            f"the newest state from the hand is {age_s:.2f} s old, more than the "
            f"{max_age_s:g} s allowed{detail}: hand.last_state still holds it",
        )


class StrategyError(DoraHandError, ValueError):
    """A vendor strategy file or flat vector command is malformed; the message says where."""
