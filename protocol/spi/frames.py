# ruff: noqa: RUF009 - ``wire(spec)`` is a field specifier (it returns dataclasses.field), not a default
"""The SPI transfer between the main board (master) and the pico board (palm, slave).

Every transfer is full duplex and fixed length (:data:`TRANSFER_SIZE` = 31 bytes): while the main
board shifts out a :class:`PicoCommand` on MOSI, the pico shifts out a :class:`PicoStatus` on
MISO. The pico can only send what it prepared *before* the transfer began, so the status of
transfer k reports the state after command k−1: ``PicoStatus.ack_seq`` names the last command
the pico accepted, and the main board treats a status whose ``ack_seq`` lags by more than one
transfer as a link fault.

Layout (little-endian; the last byte of both is the CRC-8/SAE-J1850 of the 30 bytes before it)::

    command (MOSI)                          status (MISO)
    0      seq          u8                  0      seq          u8
    1      flags        u8 CommandFlags     1      ack_seq      u8
    2..8   joint 0      PalmJointCommand    2      state        u8 PicoState
    9..15  joint 1      PalmJointCommand    3      crc_errors   u8 (saturates at 255)
    16..19 sync_time_us u32                 4..5   faults       u16 FaultBits (host-link bits)
    20..29 reserved     10 × 0x00           6..12  joint 0      PalmJointStatus
    30     crc8                             13..19 joint 1      PalmJointStatus
                                            20..27 channels     4 × u16 mN
                                            28..29 temperature  2 × i8 °C
                                            30     crc8

The palm joints take position targets only (hand-spec §5), so a command's mode is POSITION or
IDLE. The palm module's combined force and contact point (seed eq. 3.4) are computed by the main
board from the four channels; they do not travel on SPI.

Assumptions (the seed gives no SPI figures): one transfer per 1 kHz control tick, at a clock of
8 MHz (31 bytes ≈ 31 µs); reserved bytes must be zero so a later version can use them.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, ClassVar

from protocol.errors import CrcError, FrameError, PayloadError, RangeError
from protocol.host import limits
from protocol.host.enums import FaultBits, JointMode
from protocol.host.schema import Array, Nested, Record, Scalar, guard, record, wire
from protocol.spi.crc8 import crc8

__all__ = [
    "RESERVED_SIZE",
    "TRANSFER_SIZE",
    "CommandFlags",
    "PalmJointCommand",
    "PalmJointStatus",
    "PicoCommand",
    "PicoState",
    "PicoStatus",
    "SpiFrame",
    "decode_command",
    "decode_status",
    "encode",
    "idle_command",
]

TRANSFER_SIZE = 31
"""Bytes per SPI transfer, both directions: 30 data bytes and the CRC-8."""
DATA_SIZE = TRANSFER_SIZE - 1
RESERVED_SIZE = 10
"""Zero bytes at the end of a command's data (the status uses all 30)."""

PALM_CURRENT_LIMIT_MA = 700
"""Ceiling of a palm joint's current limit; an assumption (the finger joint 0 motor's 700 mA:
the seed does not give the palm rotation motors' ratings)."""


class CommandFlags(enum.IntFlag):
    """Bits of :attr:`PicoCommand.flags`."""

    NONE = 0
    ENABLE = 1 << 0
    """Drive the joints (clear: motors off, as after power-up)."""
    STOP = 1 << 1
    """Stop both joints now, whatever their targets (the host's Stop, the watchdog's STOP)."""
    CLEAR_FAULTS = 1 << 2
    """Clear latched faults that are no longer present."""
    TARE = 1 << 3
    """Zero the tactile channels' offsets (nothing may touch the palm)."""


class PicoState(enum.IntEnum):
    """The pico board's state, as reported in every status."""

    BOOT = 0
    """Starting up: joints not driven, readings not yet valid."""
    READY = 1
    """Running, joints not enabled."""
    RUNNING = 2
    """Running and driving its joints."""
    FAULT = 3
    """A latched fault stopped the joints (see ``faults``); CLEAR_FAULTS to recover."""


_MODE = Scalar("u8", 0, 4, enum=JointMode, doc="POSITION=0 or IDLE=4")


def _check_mode(mode: JointMode, what: str) -> None:
    if mode not in (JointMode.POSITION, JointMode.IDLE):
        raise RangeError(f"{what}: palm joints are position-only; mode {mode.name} not allowed")


@record
@dataclass(frozen=True, slots=True)
class PalmJointCommand(Record):
    """One palm joint's target and limits."""

    mode: JointMode = wire(_MODE)
    target_deg: float = wire(
        Scalar(
            "i16",
            limits.PALM_ANGLE_MIN_DEG,
            limits.PALM_ANGLE_MAX_DEG,
            0.01,
            "°",
            doc="target angle",
        )
    )
    speed_dps: float = wire(
        Scalar("u16", 0, limits.VELOCITY_LIMIT_DPS, 0.1, "°/s", doc="speed limit of moves")
    )
    current_limit_ma: float = wire(
        Scalar("u16", 0, PALM_CURRENT_LIMIT_MA, 1.0, "mA", doc="motor current limit")
    )

    def _check(self) -> None:
        _check_mode(self.mode, "PalmJointCommand.mode")


@record
@dataclass(frozen=True, slots=True)
class PalmJointStatus(Record):
    """One palm joint's measured state."""

    mode: JointMode = wire(_MODE)
    position_deg: float = wire(Scalar("i16", -327.68, 327.67, 0.01, "°", doc="angle"))
    velocity_dps: float = wire(Scalar("i16", -3276.8, 3276.7, 0.1, "°/s", doc="velocity"))
    current_ma: float = wire(Scalar("i16", -32768, 32767, 1.0, "mA", doc="motor current"))

    def _check(self) -> None:
        _check_mode(self.mode, "PalmJointStatus.mode")


class SpiFrame(Record):
    """Base of the two SPI frames: fixed length, CRC-8 at the end."""

    __slots__ = ()
    PADDING: ClassVar[int] = 0


_SEQ = Scalar("u8", 0, 255, doc="transfer counter, +1 per transfer, wraps")


@record
@dataclass(frozen=True, slots=True)
class PicoCommand(SpiFrame):
    """Main board → pico (MOSI): targets and limits of the two palm joints."""

    PADDING: ClassVar[int] = RESERVED_SIZE

    seq: int = wire(_SEQ)
    flags: CommandFlags = wire(Scalar("u8", 0, 0xFF, enum=CommandFlags, doc="command flags"))
    joints: tuple[PalmJointCommand, PalmJointCommand] = wire(
        Array(Nested(PalmJointCommand), 2, 2, fixed=True, doc="joint 0 (A), joint 1 (B)")
    )
    sync_time_us: int = wire(
        Scalar("u32", 0, 0xFFFF_FFFF, unit_name="µs", doc="main-board time (wraps)")
    )


@record
@dataclass(frozen=True, slots=True)
class PicoStatus(SpiFrame):
    """Pico → main board (MISO): the palm's joints, tactile channels and faults."""

    seq: int = wire(_SEQ)
    ack_seq: int = wire(Scalar("u8", 0, 255, doc="seq of the last command accepted"))
    state: PicoState = wire(Scalar("u8", 0, 3, enum=PicoState, doc="board state"))
    crc_errors: int = wire(Scalar("u8", 0, 255, doc="commands refused for a bad CRC (saturating)"))
    faults: FaultBits = wire(Scalar("u16", 0, 0xFFFF, enum=FaultBits, doc="fault flags"))
    joints: tuple[PalmJointStatus, PalmJointStatus] = wire(
        Array(Nested(PalmJointStatus), 2, 2, fixed=True, doc="joint 0 (A), joint 1 (B)")
    )
    channels: tuple[float, float, float, float] = wire(
        Array(
            Scalar("u16", 0, 65535, 1.0, "mN"),
            4,
            4,
            fixed=True,
            doc="palm film sensors s0…s3 (eq. 3.4)",
        )
    )
    temperature_c: tuple[int, int] = wire(
        Array(Scalar("i8", -128, 127, unit_name="°C"), 2, 2, fixed=True, doc="motor temps")
    )


for _cls in (PicoCommand, PicoStatus):
    if _cls.wire_size() != (DATA_SIZE - _cls.PADDING, DATA_SIZE - _cls.PADDING):
        raise RuntimeError(f"{_cls.__name__} does not fill {DATA_SIZE} bytes")


def encode(frame: SpiFrame) -> bytes:
    """The :data:`TRANSFER_SIZE` bytes of a command or status, CRC included."""
    data = bytes(type(frame).compiled().build(frame.to_raw())) + bytes(type(frame).PADDING)
    return data + bytes([crc8(data)])


def _decode(cls: type[Any], data: bytes) -> Any:
    data = bytes(data)
    if len(data) != TRANSFER_SIZE:
        raise FrameError(f"SPI transfer of {len(data)} bytes; it is always {TRANSFER_SIZE}")
    if crc8(data[:DATA_SIZE]) != data[DATA_SIZE]:
        raise CrcError(
            f"SPI {cls.__name__}: CRC-8 {data[DATA_SIZE]:#04x} does not match "
            f"{crc8(data[:DATA_SIZE]):#04x}"
        )
    body_size = DATA_SIZE - cls.PADDING
    if any(data[body_size:DATA_SIZE]):
        raise PayloadError(f"SPI {cls.__name__}: reserved bytes {body_size}…29 are not zero")
    layout = cls.compiled()
    parsed = guard(lambda: layout.parse(data[:body_size]), f"SPI {cls.__name__}")
    return guard(lambda: cls.from_raw(parsed), f"SPI {cls.__name__}")


def decode_command(data: bytes) -> PicoCommand:
    """Decode a MOSI transfer (the pico's side). FrameError, CrcError, PayloadError, RangeError."""
    out: PicoCommand = _decode(PicoCommand, data)
    return out


def decode_status(data: bytes) -> PicoStatus:
    """Decode a MISO transfer (the main board's side). Same errors as :func:`decode_command`."""
    out: PicoStatus = _decode(PicoStatus, data)
    return out


def idle_command(seq: int, sync_time_us: int = 0) -> PicoCommand:
    """A command that drives nothing (both joints IDLE, ENABLE clear): what the main board
    sends before it has a target, e.g. right after power-up."""
    joint = PalmJointCommand(JointMode.IDLE, 0.0, 0.0, 0.0)
    return PicoCommand(seq, CommandFlags.NONE, (joint, joint), sync_time_us)
