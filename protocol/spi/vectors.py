"""Golden SPI vectors: ``protocol/vectors/spi.json``, generated from :mod:`protocol.spi.frames`.

A JSON list, one object per line:

* ``{"frame": "PicoCommand" | "PicoStatus", "data": HEX, "fields": {...}}``: a valid transfer
  and its fields (user units; enumerations by name, flags as integers);
* ``{"malformed": NAME, "direction": "PicoCommand" | "PicoStatus", "data": HEX, "error": ERROR}``:
  a transfer the receiving side must refuse with that :mod:`protocol.errors` class.

Regenerate with ``python -m protocol.spi.vectors`` (``--check`` only compares);
``tests/protocol/test_spi_frames.py`` fails when the file is out of date.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path
from typing import Any

from protocol import errors, vectorfile
from protocol.host.enums import FaultBits, JointMode
from protocol.host.vectors import fields_of
from protocol.spi.crc8 import crc8
from protocol.spi.frames import (
    DATA_SIZE,
    CommandFlags,
    PalmJointCommand,
    PalmJointStatus,
    PicoCommand,
    PicoState,
    PicoStatus,
    SpiFrame,
    decode_command,
    decode_status,
    encode,
    idle_command,
)

__all__ = ["VECTORS_PATH", "examples", "generate", "load", "malformed", "render"]

VECTORS_PATH = vectorfile.VECTORS_DIR / "spi.json"
Vector = dict[str, Any]


def examples() -> list[SpiFrame]:
    """Valid transfers: idle, a typical command and status, and extremes."""
    run = CommandFlags.ENABLE
    return [
        idle_command(0),
        PicoCommand(
            1,
            run,
            (
                PalmJointCommand(JointMode.POSITION, 30.0, 70.0, 500),
                PalmJointCommand(JointMode.POSITION, -30.0, 70.0, 500),
            ),
            1_000,
        ),
        PicoCommand(
            255,
            run | CommandFlags.STOP | CommandFlags.CLEAR_FAULTS | CommandFlags.TARE,
            (
                PalmJointCommand(JointMode.POSITION, -90.0, 1000.0, 700),
                PalmJointCommand(JointMode.POSITION, 150.0, 0.1, 0),
            ),
            0xFFFF_FFFF,
        ),
        PicoStatus(
            0,
            0,
            PicoState.BOOT,
            0,
            FaultBits.NONE,
            (PalmJointStatus(JointMode.IDLE, 0.0, 0.0, 0),) * 2,
            (0, 0, 0, 0),
            (25, 25),
        ),
        PicoStatus(
            2,
            1,
            PicoState.RUNNING,
            0,
            FaultBits.NONE,
            (
                PalmJointStatus(JointMode.POSITION, 29.87, 12.5, 180),
                PalmJointStatus(JointMode.POSITION, -29.91, -12.4, -175),
            ),
            (1500, 20, 700, 0),
            (31, 30),
        ),
        PicoStatus(
            255,
            254,
            PicoState.FAULT,
            255,
            FaultBits.OVERTEMP_J0 | FaultBits.OVERCURRENT_J0,
            (
                PalmJointStatus(JointMode.IDLE, 327.67, -3276.8, 32767),
                PalmJointStatus(JointMode.IDLE, -327.68, 3276.7, -32768),
            ),
            (65535, 65535, 65535, 65535),
            (-128, 127),
        ),
    ]


def _with_crc(data: bytes) -> bytes:
    return data[:DATA_SIZE] + bytes([crc8(data[:DATA_SIZE])])


def malformed() -> list[tuple[str, str, bytes]]:
    """(name, frame class, data) of transfers to refuse."""
    cmd = encode(examples()[1])
    status = encode(examples()[4])
    bad_mode = bytearray(cmd)
    bad_mode[2] = int(JointMode.CURRENT)
    over = bytearray(cmd)
    struct.pack_into("<h", over, 3, 15001)  # 150.01°
    reserved = bytearray(cmd)
    reserved[25] = 1
    bad_state = bytearray(status)
    bad_state[2] = 4
    bad_flag = bytearray(cmd)
    bad_flag[1] = 0x10
    return [
        ("command_bad_crc", "PicoCommand", cmd[:-1] + bytes([cmd[-1] ^ 0x01])),
        ("command_bit_flip", "PicoCommand", bytes([cmd[0] ^ 0x80]) + cmd[1:]),
        ("command_short", "PicoCommand", cmd[:-1]),
        ("command_long", "PicoCommand", cmd + b"\x00"),
        ("all_zeros", "PicoStatus", bytes(31)),
        ("all_ones", "PicoStatus", b"\xff" * 31),
        ("command_current_mode", "PicoCommand", _with_crc(bytes(bad_mode))),
        ("command_angle_above_150_deg", "PicoCommand", _with_crc(bytes(over))),
        ("command_reserved_not_zero", "PicoCommand", _with_crc(bytes(reserved))),
        ("command_undefined_flag", "PicoCommand", _with_crc(bytes(bad_flag))),
        ("status_bad_state", "PicoStatus", _with_crc(bytes(bad_state))),
        ("status_bad_crc", "PicoStatus", status[:-1] + bytes([status[-1] ^ 0xFF])),
    ]


def _decoder(name: str) -> Any:
    return decode_command if name == "PicoCommand" else decode_status


def generate() -> list[Vector]:
    """Every SPI vector: valid transfers, then malformed ones."""
    out: list[Vector] = [
        {"frame": type(f).__name__, "data": encode(f).hex(), "fields": fields_of(f)}
        for f in examples()
    ]
    for name, direction, data in malformed():
        try:
            _decoder(direction)(data)
        except errors.ProtocolError as exc:
            error = type(exc).__name__
        else:  # pragma: no cover - a generator bug
            raise AssertionError(f"malformed SPI vector {name} decodes")
        out.append({"malformed": name, "direction": direction, "data": data.hex(), "error": error})
    return out


def render(vectors: list[Vector] | None = None) -> str:
    """The file's text: a JSON list, one vector per line."""
    return vectorfile.render(generate() if vectors is None else vectors)


def load(path: Path = VECTORS_PATH) -> list[Vector]:
    """The committed vectors."""
    return vectorfile.load(path)


def main(argv: list[str] | None = None) -> int:
    """``python -m protocol.spi.vectors [--check]``: write (or compare) the vectors file."""
    return vectorfile.main(
        argv, module="protocol.spi.vectors", path=VECTORS_PATH, generate=generate
    )


if __name__ == "__main__":
    sys.exit(main())
