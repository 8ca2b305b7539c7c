"""Host SDK of the DoraHand: transports, the ``Hand`` client, services and the ``dorahand`` CLI.

It never imports ``firmware_sim``: nothing here knows whether a hand is real or emulated.

::

    from host_sdk import Hand, JointCommand, ControlLoop

    with Hand.connect("tcp://127.0.0.1") as hand:
        hand.move({"L0": 30}, wait=True)

The names below are imported on first use (PEP 562), so ``import host_sdk`` stays cheap for the
CLI and for services that need only a part.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from host_sdk.commands import JointCommand
    from host_sdk.control_loop import ControlLoop, LoopStats
    from host_sdk.errors import (
        CommandRejected,
        CommandTimeout,
        ConnectionFailed,
        ConnectionLost,
        DoraHandError,
        FingerNotPresent,
        LeaseError,
        MoveIncomplete,
        StaleState,
        VersionMismatch,
        WaitTimeout,
    )
    from host_sdk.events import Event, EventKind
    from host_sdk.hand import FingerConfig, Hand, Versions
    from host_sdk.joints import THREE_FINGER, TWO_FINGER, ControlMode, HandLayout
    from host_sdk.recorder import SessionRecorder
    from host_sdk.state import HandState, JointState, TactileModule

_EXPORTS = {
    "Hand": "host_sdk.hand",
    "FingerConfig": "host_sdk.hand",
    "Versions": "host_sdk.hand",
    "HandState": "host_sdk.state",
    "JointState": "host_sdk.state",
    "TactileModule": "host_sdk.state",
    "Event": "host_sdk.events",
    "EventKind": "host_sdk.events",
    "JointCommand": "host_sdk.commands",
    "ControlMode": "host_sdk.joints",
    "HandLayout": "host_sdk.joints",
    "THREE_FINGER": "host_sdk.joints",
    "TWO_FINGER": "host_sdk.joints",
    "ControlLoop": "host_sdk.control_loop",
    "LoopStats": "host_sdk.control_loop",
    "SessionRecorder": "host_sdk.recorder",
    "DoraHandError": "host_sdk.errors",
    "ConnectionFailed": "host_sdk.errors",
    "ConnectionLost": "host_sdk.errors",
    "VersionMismatch": "host_sdk.errors",
    "CommandRejected": "host_sdk.errors",
    "CommandTimeout": "host_sdk.errors",
    "LeaseError": "host_sdk.errors",
    "FingerNotPresent": "host_sdk.errors",
    "WaitTimeout": "host_sdk.errors",
    "MoveIncomplete": "host_sdk.errors",
    "StaleState": "host_sdk.errors",
}

__all__ = [
    "THREE_FINGER",
    "TWO_FINGER",
    "CommandRejected",
    "CommandTimeout",
    "ConnectionFailed",
    "ConnectionLost",
    "ControlLoop",
    "ControlMode",
    "DoraHandError",
    "Event",
    "EventKind",
    "FingerConfig",
    "FingerNotPresent",
    "Hand",
    "HandLayout",
    "HandState",
    "JointCommand",
    "JointState",
    "LeaseError",
    "LoopStats",
    "MoveIncomplete",
    "SessionRecorder",
    "StaleState",
    "TactileModule",
    "VersionMismatch",
    "Versions",
    "WaitTimeout",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'host_sdk' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
