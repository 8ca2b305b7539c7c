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
    │                             (also TimeoutError; carries the recent states)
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
    "ProtocolViolation",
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
    """This client does not hold the control lease (another one does, or it was taken over)."""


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


class StrategyError(DoraHandError, ValueError):
    """A vendor strategy file or flat vector command is malformed; the message says where."""
