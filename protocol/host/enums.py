"""Enumerations of the host link: slots, joints, modes, product types, fault bits.

Numbers follow the vendor SDK where it has them (vendor-and-peers.md §2.4): slots palm 0 and fingers
1..6 (3F: 1 left, 2 right, 3 middle), joints 0 (knuckle base) and 1 (outer), control modes 0
position, 1 current, 2 velocity, 3 force, parallel postures 0 three fingers, 1 two fingers, 2 two
opposite. The rest are this emulator's own wire numbers (the vendor's are not recoverable from its
files) and say so.
"""

from __future__ import annotations

import enum

PALM_SLOT = 0
"""Slot of the palm (pico board): vendor ``PALM_ID_0``."""
FINGER_SLOTS = range(1, 7)
"""Finger slots 1..6 (vendor ``FINGER_ID_1..6``); the 3F uses 1 left, 2 right, 3 middle."""
SLOT_COUNT = 7
"""Slots 0..6: the palm and up to six fingers."""
JOINTS_PER_SLOT = 2
"""Every board drives two joints: 0 (knuckle base / palm A) and 1 (outer / palm B)."""
ALL = 0xFF
"""Wildcard slot or joint in :class:`~protocol.host.messages.Stop` ("every slot", "both joints")."""


class JointMode(enum.IntEnum):
    """A joint's control mode; POSITION..FORCE are the vendor's numbers, IDLE is state-only."""

    POSITION = 0
    CURRENT = 1
    VELOCITY = 2
    FORCE = 3
    IDLE = 4
    """Not driven (stopped, released, or the slot's power is off); never a target mode."""


class ProductType(enum.IntEnum):
    """Hand variant (vendor: "3F or 5F"; the 2F variant is seed §4.3)."""

    HAND_3F = 3
    HAND_2F = 2
    HAND_5F = 5


class Posture(enum.IntEnum):
    """Parallel-grasp posture (vendor gesture numbers)."""

    THREE_FINGERS = 0
    TWO_FINGERS = 1
    TWO_OPPOSITE = 2


class WatchdogBehaviour(enum.IntEnum):
    """What the hand does when the host's heartbeats stop."""

    HOLD = 0
    """Keep every joint at its present position (worm-geared joint 1 holds unpowered anyway)."""
    STOP = 1
    """Stop driving every joint (like the vendor's STOP)."""


class CanErrorState(enum.IntEnum):
    """CAN controller error state (ISO 11898-1 fault confinement; MCP2515 EFLG)."""

    ERROR_ACTIVE = 0
    ERROR_WARNING = 1
    ERROR_PASSIVE = 2
    BUS_OFF = 3


class ConfigState(enum.IntEnum):
    """A finger configuration's state (vendor proto ``config_common.state``; 3 from the manual)."""

    UPDATE = 0
    BROKEN = 1
    NORMAL = 2
    DEBUG = 3
    """Debug mode: position protection disabled (GUI manual, table 5)."""


class FaultBits(enum.IntFlag):
    """Fault flags of one slot (palm or finger), as carried in the state stream and Fault events.

    Wire bit numbers are this emulator's own (the vendor's are not recoverable).
    """

    NONE = 0
    OVERLOAD_J0 = 1 << 0
    """Joint 0's plunger clutch has slipped (outside torque above its bearing limit)."""
    OVERLOAD_J1 = 1 << 1
    OVERCURRENT_J0 = 1 << 2
    OVERCURRENT_J1 = 1 << 3
    OVERTEMP_J0 = 1 << 4
    OVERTEMP_J1 = 1 << 5
    ANGLE_SENSOR = 1 << 6
    """The Hall angle sensor reads out of range or does not change while driven."""
    TACTILE_SENSOR = 1 << 7
    CAN_ERROR = 1 << 8
    """The slot's CAN controller is error-passive or bus-off (SPI link error for the palm)."""
    COMM_TIMEOUT = 1 << 9
    """The main board has not heard from the board within its timeout."""
    CONFIG_BROKEN = 1 << 10
    POWER = 1 << 11
    """The slot's supply is out of range or its soft-start failed."""
    POSITION_LIMIT = 1 << 12
    """A joint reached its configured angle limit."""


class LeaseRole(enum.IntEnum):
    """This connection's relation to the control lease."""

    NONE = 0
    """Nobody holds the lease."""
    OTHER = 1
    """Another client holds it; this one may watch (state, queries) but not command."""
    HOLDER = 2
    """This client holds it."""
