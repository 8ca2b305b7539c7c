"""Events from the hand (and from the connection) as user objects.

The hand reports a finger joining or leaving, a clutch overload, fault-flag changes, its host
watchdog firing and the host returning, CAN error-state changes, a broken configuration and lease
changes (``protocol.host.messages`` 0x6_). The SDK adds its own: the connection was lost, and
(with ``reconnect=True``) it came back.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

from host_sdk.joints import HandLayout
from host_sdk.state import slot_name
from protocol.host import FaultBits
from protocol.host import messages as m

__all__ = ["Event", "EventKind", "event_from_message"]


class EventKind(enum.Enum):
    """What happened."""

    FINGER_JOINED = "finger_joined"
    FINGER_LEFT = "finger_left"
    OVERLOAD = "overload"
    FAULT = "fault"
    WATCHDOG_FIRED = "watchdog_fired"
    HOST_RETURNED = "host_returned"
    CAN_ERROR_STATE = "can_error_state"
    CONFIG_BROKEN = "config_broken"
    LEASE_CHANGED = "lease_changed"
    CONNECTION_LOST = "connection_lost"
    RECONNECTED = "reconnected"


@dataclass(frozen=True)
class Event:
    """One event. ``finger``: slot name (``left`` …) where it concerns one; ``joint``: vendor
    joint name for an overload; ``faults``: the new fault flags of a FAULT event; ``detail``: a
    one-line description; ``message``: the protocol message (None for SDK-side events)."""

    kind: EventKind
    detail: str
    timestamp_s: float | None = None
    finger: str | None = None
    joint: str | None = None
    faults: FaultBits | None = None
    message: m.Message | None = None
    received_s: float = field(default_factory=time.monotonic)

    def __str__(self) -> str:
        return f"{self.kind.value}: {self.detail}"


def _joint_name(layout: HandLayout, slot: int, joint: int) -> str | None:
    try:
        return layout.by_address(slot, joint).name
    except ValueError:
        return None


def event_from_message(msg: m.Message, layout: HandLayout) -> Event | None:
    """The event for a protocol event message; None for a message that is not an event."""
    t = getattr(msg, "timestamp_us", None)
    ts = t * 1e-6 if isinstance(t, int) else None
    if isinstance(msg, m.FingerJoined):
        f = slot_name(msg.slot)
        return Event(EventKind.FINGER_JOINED, f"the {f} finger joined", ts, f, message=msg)
    if isinstance(msg, m.FingerLeft):
        f = slot_name(msg.slot)
        return Event(EventKind.FINGER_LEFT, f"the {f} finger left", ts, f, message=msg)
    if isinstance(msg, m.Overload):
        f = slot_name(msg.slot)
        j = _joint_name(layout, msg.slot, msg.joint)
        where = j or f"{f} joint {msg.joint}"
        return Event(EventKind.OVERLOAD, f"clutch slipped on {where}", ts, f, j, message=msg)
    if isinstance(msg, m.Fault):
        f = slot_name(msg.slot)
        names = [b.name or "" for b in FaultBits if b and b in msg.bits]
        what = ", ".join(names) if names else "cleared"
        return Event(EventKind.FAULT, f"{f} faults: {what}", ts, f, faults=msg.bits, message=msg)
    if isinstance(msg, m.WatchdogFired):
        return Event(
            EventKind.WATCHDOG_FIRED,
            f"host watchdog fired after {msg.timeout_ms} ms: {msg.behaviour.name.lower()}",
            ts,
            message=msg,
        )
    if isinstance(msg, m.HostReturned):
        return Event(
            EventKind.HOST_RETURNED, f"host heard again after {msg.silent_ms} ms", ts, message=msg
        )
    if isinstance(msg, m.CanErrorStateChanged):
        return Event(
            EventKind.CAN_ERROR_STATE,
            f"CAN node {msg.node}: {msg.state.name} (TEC {msg.tec}, REC {msg.rec})",
            ts,
            message=msg,
        )
    if isinstance(msg, m.ConfigBroken):
        f = slot_name(msg.slot)
        return Event(
            EventKind.CONFIG_BROKEN, f"{f} configuration broken: {msg.reason}", ts, f, message=msg
        )
    if isinstance(msg, m.LeaseChanged):
        holder = msg.holder or "nobody"
        return Event(
            EventKind.LEASE_CHANGED,
            f"lease now held by {holder} (this client: {msg.role.name.lower()})",
            ts,
            message=msg,
        )
    return None
