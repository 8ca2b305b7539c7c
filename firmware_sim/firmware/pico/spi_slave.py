"""The pico's SPI slave: one full-duplex transfer per chip-select, frames of :mod:`protocol.spi`.

On every transfer the pico shifts out on MISO the :class:`~protocol.spi.PicoStatus` it prepared
before chip-select fell (the state after the previous command) while it shifts in the main
board's :class:`~protocol.spi.PicoCommand` on MOSI. At chip-select rise (the end of the transfer,
the firmware's SPI-complete interrupt) it checks the command:

* wrong length or bad CRC-8: counted in ``crc_errors`` (the status field saturates at 255),
  ignored — the previous command stays in force and no joint moves;
* CRC good but not a valid command (non-zero reserved bytes, a value out of range, a mode other
  than POSITION or IDLE — the palm joints take position commands only, spec §5): counted in
  :attr:`PicoSpiSlave.refused`, ignored the same way, and ``ack_seq`` does not advance, so the
  main board sees that this command was not taken; the reason is kept in
  :attr:`PicoSpiSlave.last_refusal`;
* otherwise carried out (:meth:`PicoFirmware.command`) and acknowledged: the next status carries
  ``ack_seq`` = this command's ``seq``.

While the board is unpowered MISO floats high: every byte reads 0xFF, which never passes the
CRC check (:mod:`protocol.spi.crc8`). Units: the frames carry °, °/s, mA, mN, °C (scaled by the
layouts); the firmware works in SI; this module converts, once.
"""

from __future__ import annotations

import logging
import math
import struct

from firmware_sim.firmware.control import ControlMode
from firmware_sim.firmware.pico.firmware import (
    ModeRefused,
    PalmJointRequest,
    PicoFirmware,
    TargetRefused,
)
from protocol import units
from protocol.errors import FrameError, ProtocolError
from protocol.host.enums import FaultBits, JointMode
from protocol.spi import (
    TRANSFER_SIZE,
    CommandFlags,
    PalmJointCommand,
    PalmJointStatus,
    PicoCommand,
    PicoState,
    PicoStatus,
    crc8,
    decode_command,
    decode_status,
    encode,
)

log = logging.getLogger(__name__)

FLOATING_BYTE = 0xFF
"""What MISO reads with the slave unpowered or not driving it (pull-up)."""

_DATA = TRANSFER_SIZE - 1
_SEQ = 0
_TIME = 16
"""Offsets of ``seq`` and ``sync_time_us`` in the command (protocol.spi.frames' layout)."""
_STATUS = struct.Struct("<BBBBH" + "Bhhh" * 2 + "4H" + "2b")
"""The status layout of :class:`protocol.spi.PicoStatus` as raw integers (checked at import
against :func:`protocol.spi.encode`: building the record with construct costs about 50 µs, this
about 3 µs, at 1 kHz)."""


class PicoSpiSlave:
    """The SPI peripheral and its interrupt handler on the pico board."""

    def __init__(self, firmware: PicoFirmware) -> None:
        self.firmware = firmware
        self.reset()

    def reset(self) -> None:
        """Power-on reset of the slave's state."""
        self.seq = 0
        self.ack_seq = 0
        self.transfers = 0
        self.crc_errors = 0
        """Transfers refused for a wrong length or a bad CRC-8 (not saturated here)."""
        self.refused = 0
        """Transfers with a good CRC whose command was refused (mode, range, reserved bytes)."""
        self.accepted = 0
        self.last_refusal = ""
        self._last_key = b""
        self._last_command: PicoCommand | None = None
        self._last_decoded: (
            tuple[PicoCommand, tuple[PalmJointRequest, PalmJointRequest], int] | None
        ) = None

    # -- the status the pico prepares ---------------------------------------------------------
    def status_bytes(self) -> bytes:
        """The :data:`TRANSFER_SIZE` status bytes as they would be shifted out now."""
        fw = self.firmware
        raw: list[int] = [self.seq, self.ack_seq, int(fw.state), min(self.crc_errors, 255)]
        raw.append(fw.fault_bits())
        for j in (0, 1):
            s = fw.joints[j]
            raw.append(
                int(
                    JointMode.POSITION
                    if fw.joint_mode(j) is ControlMode.POSITION
                    else JointMode.IDLE
                )
            )
            raw.append(_i16(round(math.degrees(s.angle_rad) * 100.0)))
            raw.append(_i16(round(math.degrees(s.velocity_rad_s) * 10.0)))
            raw.append(_i16(round(s.current_a * 1e3)))
        for f in fw.film_forces_n:
            mn = round(f * 1e3)
            raw.append(0 if mn < 0 else (0xFFFF if mn > 0xFFFF else mn))
        for s in fw.joints:
            t = round(s.temperature_c)
            raw.append(-128 if t < -128 else (127 if t > 127 else t))
        data = _STATUS.pack(*raw)
        return data + bytes([crc8(data)])

    def status(self) -> PicoStatus:
        """The status frame as it would be shifted out now, decoded (for tests and tools)."""
        return decode_status(self.status_bytes())

    # -- one chip-select frame -----------------------------------------------------------------
    def transfer(self, mosi: bytes) -> bytes:
        """Clock ``mosi`` in and return what was clocked out on MISO (same length)."""
        n = len(mosi)
        if not self.firmware.running:
            return bytes([FLOATING_BYTE]) * n
        miso = self.status_bytes()
        if n != TRANSFER_SIZE:
            miso = (miso + bytes([FLOATING_BYTE]) * n)[:n]
        self.transfers += 1
        self.seq = (self.seq + 1) & 0xFF
        self._receive(bytes(mosi))
        return miso

    def _receive(self, mosi: bytes) -> None:
        if len(mosi) == TRANSFER_SIZE and crc8(mosi[:_DATA]) == mosi[_DATA]:
            key = mosi[_SEQ + 1 : _TIME] + mosi[_TIME + 4 : _DATA]
            if key == self._last_key and self._last_command is not None:
                # The same command as the last accepted one but for its seq and time (what the
                # master sends every tick while a target holds): no need to parse it again.
                cmd = self._last_command
                self._carry_out(cmd, mosi[_SEQ], int.from_bytes(mosi[_TIME : _TIME + 4], "little"))
                return
        else:
            key = b""
        try:
            cmd = decode_command(mosi)
        except FrameError as exc:  # wrong length, bad CRC
            self.crc_errors += 1
            log.debug("pico SPI: transfer dropped: %s", exc)
            return
        except ProtocolError as exc:  # reserved bytes, a value or mode out of range
            self._refuse(str(exc))
            return
        if self._carry_out(cmd, cmd.seq, cmd.sync_time_us):
            self._last_key = key
            self._last_command = cmd

    def _carry_out(self, cmd: PicoCommand, seq: int, sync_time_us: int) -> bool:
        # The SI requests and the flag bits of the last command are kept: the master repeats one
        # command every millisecond, and enum-flag tests cost about a microsecond each.
        cached = self._last_decoded
        if cached is None or cached[0] is not cmd:
            cached = (cmd, (_request(cmd.joints[0]), _request(cmd.joints[1])), int(cmd.flags))
            self._last_decoded = cached
        flags = cached[2]
        try:
            self.firmware.command(
                cached[1],
                enable=bool(flags & _ENABLE),
                stop=bool(flags & _STOP),
                clear_faults=bool(flags & _CLEAR_FAULTS),
                tare=bool(flags & _TARE),
                sync_time_us=sync_time_us,
            )
        except (ModeRefused, TargetRefused) as exc:
            self._refuse(str(exc))
            return False
        self.accepted += 1
        self.ack_seq = seq
        return True

    def _refuse(self, reason: str) -> None:
        self.refused += 1
        self.last_refusal = reason
        log.info("pico SPI: command refused: %s", reason)


_ENABLE = int(CommandFlags.ENABLE)
_STOP = int(CommandFlags.STOP)
_CLEAR_FAULTS = int(CommandFlags.CLEAR_FAULTS)
_TARE = int(CommandFlags.TARE)


def _request(cmd: PalmJointCommand) -> PalmJointRequest:
    """One joint's command in SI units (0 °/s or 0 mA: the board's default limit)."""
    mode = ControlMode.POSITION if cmd.mode is JointMode.POSITION else ControlMode.OFF
    return PalmJointRequest(
        mode,
        math.radians(cmd.target_deg),
        math.radians(cmd.speed_dps) if cmd.speed_dps > 0.0 else None,
        units.wire_to_amp(cmd.current_limit_ma) if cmd.current_limit_ma > 0.0 else None,
    )


def _i16(raw: int) -> int:
    return -32768 if raw < -32768 else (32767 if raw > 32767 else raw)


def _check_status_layout() -> None:
    """Refuse to run if :data:`_STATUS` no longer packs what :func:`protocol.spi.encode` builds."""
    joint = PalmJointStatus(JointMode.POSITION, -123.45, 67.8, -321.0)
    ref = PicoStatus(
        0xA5,
        0x5A,
        PicoState.RUNNING,
        7,
        FaultBits.OVERTEMP_J1,
        (joint, joint),
        (1.0, 2.0, 40000.0, 65535.0),
        (-5, 99),
    )
    mine = _STATUS.pack(
        0xA5,
        0x5A,
        int(PicoState.RUNNING),
        7,
        int(FaultBits.OVERTEMP_J1),
        0,
        -12345,
        678,
        -321,
        0,
        -12345,
        678,
        -321,
        1,
        2,
        40000,
        65535,
        -5,
        99,
    )
    if mine + bytes([crc8(mine)]) != encode(ref):
        raise RuntimeError("protocol.spi status layout changed; update the pico's status packer")


_check_status_layout()


__all__ = ["FLOATING_BYTE", "PicoSpiSlave"]
