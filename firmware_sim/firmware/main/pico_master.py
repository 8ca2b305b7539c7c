"""The main board's SPI master to the pico (palm) board (seed 3.3.3; frames: :mod:`protocol.spi`).

One full-duplex transfer per 1 kHz tick (the protocol's assumption): the main board shifts out a
:class:`~protocol.spi.PicoCommand` with the palm joints' targets and limits while the pico shifts
out the :class:`~protocol.spi.PicoStatus` it prepared before the transfer. This module implements
:class:`~firmware_sim.firmware.main.palm_link.PalmLink` on top of it:

* targets are held per joint and go out in every command (a lost transfer costs nothing: the next
  one carries the same targets); ``hold`` re-targets a joint to its last measured angle,
  ``release`` clears ENABLE (motors off);
* every status is checked (length, CRC-8): a bad one is counted in :attr:`PicoMaster.link_errors`
  and ignored; the palm counts as present while good statuses keep arriving
  (:data:`PICO_TIMEOUT_S`); an ``ack_seq`` lagging by more than one transfer means the pico
  refused the command (:attr:`PicoMaster.commands_refused`);
* the palm module's combined force and contact point (eq. 3.4) are computed here from the four
  channels, as the protocol prescribes.

Speed: building a command with construct costs about 30 µs and decoding a status about 20 µs, at
1 kHz a large share of the whole hand's budget in virtual time. The command's bytes are therefore
rebuilt only when a target changes (each transfer patches its sequence number, time and CRC-8 in
place, fields at fixed offsets of the layout), and a status is decoded in full only when its bytes
differ from the previous one's outside the sequence bytes, or when the state is asked for.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from firmware_sim.firmware.pico.palm_tactile import PalmCalibration, combine_palm
from firmware_sim.runtime import Clock, Task
from protocol.errors import ProtocolError
from protocol.host import FaultBits, JointMode, messages
from protocol.spi import (
    TRANSFER_SIZE,
    CommandFlags,
    PalmJointCommand,
    PicoCommand,
    PicoState,
    PicoStatus,
    crc8,
    decode_status,
    encode,
)
from protocol.spi.frames import PALM_CURRENT_LIMIT_MA

log = logging.getLogger(__name__)

SPI_PERIOD_S = 0.001
"""One transfer per 1 kHz tick (protocol.spi's assumption)."""

PICO_TIMEOUT_S = 0.020
"""The palm counts as absent after this long without a good status (20 transfers). Assumption."""

DEFAULT_PALM_SPEED_DPS = 70.0
"""Palm move speed until the host sets one (the measured joint speed, hand-spec §1)."""

_DATA = TRANSFER_SIZE - 1
_SEQ_OFFSET = 0
_TIME_OFFSET = 16
"""Byte offsets in the command layout of protocol.spi.frames (seq u8 at 0, sync_time_us u32 at
16…19); checked against the layout at import."""

_Targets = tuple[list[JointMode], list[float], list[float], list[float], CommandFlags]
"""A snapshot of the command's contents (modes, targets, speeds, current limits, flags)."""

SpiTransfer = Callable[[bytes], bytes]
"""One full-duplex transfer: MOSI bytes in, MISO bytes out (same length)."""


def _check_offsets() -> None:
    joint = PalmJointCommand(JointMode.IDLE, 0.0, 0.0, 0.0)
    raw = encode(PicoCommand(0xA5, CommandFlags.NONE, (joint, joint), 0x0403_0201))
    if raw[_SEQ_OFFSET] != 0xA5 or raw[_TIME_OFFSET : _TIME_OFFSET + 4] != b"\x01\x02\x03\x04":
        raise RuntimeError("protocol.spi command layout changed; update pico_master offsets")


_check_offsets()


class PicoMaster:
    """The SPI master: keeps the palm's targets, runs the transfers, supervises the link.

    :param clock: the main board's clock.
    :param transfer: the SPI bus (chip select, 31 bytes each way).
    :param calibration: the palm module's eq. 3.4 constants.
    """

    def __init__(
        self,
        clock: Clock,
        transfer: SpiTransfer,
        *,
        calibration: PalmCalibration | None = None,
    ) -> None:
        self._clock = clock
        self._transfer = transfer
        self.calibration = calibration or PalmCalibration()
        self._modes = [JointMode.IDLE, JointMode.IDLE]
        self._targets = [0.0, 0.0]
        self._speeds = [DEFAULT_PALM_SPEED_DPS, DEFAULT_PALM_SPEED_DPS]
        self._currents = [0.0, 0.0]  # 0: the pico's own default limit
        self._flags = CommandFlags.NONE
        self._body: bytearray | None = None
        self._accepted = self._snapshot()
        self._change_seq: int | None = None
        self.refusals = 0
        """Palm commands the pico refused (the targets went back to the last accepted ones)."""
        self._seq = 0
        self._last_raw = b""
        self._status: PicoStatus | None = None
        self._status_stale = False
        self._last_good = -math.inf
        self.transfers = 0
        self.link_errors = 0
        """Statuses refused for a bad length or CRC (or that do not decode)."""
        self.commands_refused = 0
        """Consecutive transfers whose ``ack_seq`` lagged by more than one: the pico refused the
        command (0 once it takes one again)."""
        self._task: Task | None = None

    def _snapshot(self) -> _Targets:
        return (
            list(self._modes),
            list(self._targets),
            list(self._speeds),
            list(self._currents),
            self._flags,
        )

    def _restore(self, snap: _Targets) -> None:
        modes, targets, speeds, currents, flags = snap
        self._modes, self._targets = list(modes), list(targets)
        self._speeds, self._currents = list(speeds), list(currents)
        self._flags = flags
        self._body = None

    @property
    def settled(self) -> bool:
        """True when the pico has taken (or refused, and we reverted) the latest change."""
        return self._change_seq is None

    # ---- life cycle ----

    def start(self) -> None:
        """Start the 1 kHz transfers."""
        self._task = self._clock.call_every(
            SPI_PERIOD_S, self.transfer_once, name="main-spi-pico", priority=-2
        )

    def stop(self) -> None:
        """Stop transferring."""
        if self._task is not None:
            self._task.cancel()

    # ---- PalmLink ----

    @property
    def present(self) -> bool:
        """True while good statuses arrive."""
        return self._clock.now - self._last_good <= PICO_TIMEOUT_S

    @property
    def version(self) -> str:
        """The pico firmware's version (the SPI status does not carry one)."""
        return "1.0.0" if self.present else ""

    def position(self, joint: int, angle_deg: float) -> None:
        """Target ``angle_deg`` for palm joint ``joint`` (checked by the SPI frame's limits)."""
        self._modes[joint] = JointMode.POSITION
        self._targets[joint] = angle_deg
        self._flags = (self._flags | CommandFlags.ENABLE) & ~CommandFlags.STOP
        self._body = None

    def hold(self, joints: tuple[int, ...]) -> None:
        """Hold the given joints at their last measured angles."""
        status = self._decoded()
        for joint in joints:
            angle = self._targets[joint]
            if status is not None:
                angle = status.joints[joint].position_deg
            self.position(joint, angle)

    def release(self) -> None:
        """Both palm motors off."""
        self._modes = [JointMode.IDLE, JointMode.IDLE]
        self._flags &= ~CommandFlags.ENABLE
        self._body = None

    def set_limits(
        self, joint: int, *, max_current_ma: float | None = None, speed_dps: float | None = None
    ) -> None:
        """Runtime limits of palm joint ``joint``."""
        if max_current_ma is not None:
            self._currents[joint] = min(float(max_current_ma), float(PALM_CURRENT_LIMIT_MA))
        if speed_dps is not None:
            self._speeds[joint] = speed_dps
        self._body = None

    def state(self) -> messages.PalmState | None:
        """The palm's latest state, with eq. 3.4 applied (None while absent)."""
        if not self.present:
            return None
        status = self._decoded()
        if status is None:
            return None
        # ``trusted`` (60 Hz): the status was range-checked by decode_status, and the estimate's
        # force and contact are clipped to their host ranges below.
        joints = tuple(
            messages.JointState.trusted(
                j.mode, j.position_deg, j.velocity_dps, j.current_ma, float(t)
            )
            for j, t in zip(status.joints, status.temperature_c, strict=True)
        )
        ch = status.channels
        est = combine_palm((ch[0] / 1e3, ch[1] / 1e3, ch[2] / 1e3, ch[3] / 1e3), self.calibration)
        faults = status.faults
        if status.state is PicoState.BOOT:
            faults |= FaultBits.COMM_TIMEOUT  # readings not yet valid
        return messages.PalmState.trusted(
            faults,
            (joints[0], joints[1]),
            (ch[0], ch[1], ch[2], ch[3]),
            max(0.0, min(65535.0, round(est.force_n * 1e3))),
            _mm(est.y_m),
            _mm(est.z_m),
        )

    # ---- the transfer ----

    def _command_body(self) -> bytearray:
        if self._body is None:
            self._change_seq = (self._seq + 1) & 0xFF  # the transfer that first carries it
            joints = tuple(
                PalmJointCommand(
                    self._modes[j], self._targets[j], self._speeds[j], self._currents[j]
                )
                for j in (0, 1)
            )
            frame = PicoCommand(0, self._flags, (joints[0], joints[1]), 0)
            self._body = bytearray(encode(frame)[:_DATA])
        return self._body

    def transfer_once(self) -> None:
        """One transfer: send the command, check the status that comes back."""
        body = self._command_body()
        seq = self._seq = (self._seq + 1) & 0xFF
        body[_SEQ_OFFSET] = seq
        t_us = round(self._clock.now * 1e6) & 0xFFFF_FFFF
        body[_TIME_OFFSET : _TIME_OFFSET + 4] = t_us.to_bytes(4, "little")
        mosi = bytes(body) + bytes([crc8(body)])
        miso = self._transfer(mosi)
        self.transfers += 1
        if len(miso) != TRANSFER_SIZE or crc8(miso[:_DATA]) != miso[_DATA]:
            self.link_errors += 1
            return
        self._last_good = self._clock.now
        ack = miso[1]
        if ((seq - 1 - ack) & 0xFF) > 1 and self.transfers > 2:
            # The link works (the CRC is good) but the pico did not take our last command.
            self.commands_refused += 1
            change = self._change_seq
            if change is not None and ((seq - 1 - change) & 0xFF) < 0x80:
                log.warning("the pico board refused a palm command; keeping the previous targets")
                self.refusals += 1
                self._change_seq = None
                self._restore(self._accepted)
        else:
            self.commands_refused = 0
            change = self._change_seq
            if change is not None and ((ack - change) & 0xFF) < 0x80:
                self._change_seq = None
                self._accepted = self._snapshot()
        if miso[2:_DATA] != self._last_raw[2:_DATA] or self._status is None:
            self._status_stale = True
        self._last_raw = miso

    def _decoded(self) -> PicoStatus | None:
        if self._status_stale and self._last_raw:
            try:
                self._status = decode_status(self._last_raw)
            except ProtocolError as exc:
                self.link_errors += 1
                log.warning("pico status does not decode: %s", exc)
            self._status_stale = False
        return self._status


def _mm(metres: float) -> float:
    if math.isnan(metres):
        return 0.0
    return max(-327.68, min(327.67, round(metres * 1e3, 2)))
