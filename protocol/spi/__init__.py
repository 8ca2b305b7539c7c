"""The SPI link between the main board and the pico (palm) board: fixed-length full-duplex frames.

::

    from protocol.spi import PicoCommand, PicoStatus, encode, decode_command, decode_status

See :mod:`protocol.spi.frames` for the layout and :mod:`protocol.spi.crc8` for the check byte.
"""

from __future__ import annotations

from protocol.spi.crc8 import crc8
from protocol.spi.frames import (
    TRANSFER_SIZE,
    CommandFlags,
    PalmJointCommand,
    PalmJointStatus,
    PicoCommand,
    PicoState,
    PicoStatus,
    decode_command,
    decode_status,
    encode,
    idle_command,
)

__all__ = [
    "TRANSFER_SIZE",
    "CommandFlags",
    "PalmJointCommand",
    "PalmJointStatus",
    "PicoCommand",
    "PicoState",
    "PicoStatus",
    "crc8",
    "decode_command",
    "decode_status",
    "encode",
    "idle_command",
]
