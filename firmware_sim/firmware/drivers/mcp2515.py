"""The MCP2515 driver as it runs on a board: everything goes through SPI instruction sequences.

The driver knows the chip only as an :class:`SpiDevice` (one ``transfer`` per chip-select frame)
and, optionally, the level of its INT line (a GPIO read). It carries its own copy of the register
addresses and bits — the "header" a firmware author writes from the data sheet — and never imports
or touches the chip model, so a driver bug and a model bug cannot cancel each other out.

Sequences follow the Linux ``mcp251x`` and Zephyr drivers (reference §2, §5):

* reset: RESET, then read CANSTAT until OPMOD = Configuration;
* configure: one WRITE of CNF3, CNF2, CNF1, CANINTE; WRITEs of filters and masks; RXBnCTRL; CANCTRL;
  read-back of the CNF registers to prove the chip took them;
* send: LOAD TX BUFFER (header + used data bytes), BIT MODIFY of TXP when it changes, then RTS as a
  separate, short instruction (silicon errata DS80179G);
* TX completion: READ STATUS when the driver needs a free buffer (TX interrupts are optional);
* service (the ISR): READ CANINTF + EFLG in one two-byte READ, READ RX BUFFER per full buffer (which
  clears its RXnIF), one BIT MODIFY clearing the other handled flags; repeated until INT is
  released.

Transmit order: the chip sends the pending buffer with the highest TXP first and, on a tie, the
*higher* buffer number (DS §3.2). :meth:`Mcp2515Driver.send` therefore loads a frame only into a
free buffer numbered below every pending buffer of the same priority, so frames of one priority
leave in the order they were sent; when no such buffer is free it returns False and the caller
keeps the frame.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum, IntEnum
from typing import Protocol

from firmware_sim.bus.frame import CanFrame

log = logging.getLogger(__name__)

FRAME_LOG_LEVEL = 9
"""Per-frame trace level, below DEBUG (python-can's convention)."""

# ---- the driver's register header (MCP2515 DS20001801J, Table 11-1 and 12-1) -------------------

_RESET = 0xC0
_READ = 0x03
_WRITE = 0x02
_BIT_MODIFY = 0x05
_READ_STATUS = 0xA0
_RX_STATUS = 0xB0
_LOAD_TX = (0x40, 0x42, 0x44)  # from TXBnSIDH
_RTS = (0x81, 0x82, 0x84)
_READ_RX = (0x90, 0x94)  # from RXBnSIDH

_RXF_BASES = (0x00, 0x04, 0x08, 0x10, 0x14, 0x18)
_RXM_BASES = (0x20, 0x24)
_CANSTAT = 0x0E
_CANCTRL = 0x0F
_TEC = 0x1C
_CNF3 = 0x28
_CANINTF = 0x2C
_EFLG = 0x2D
_TXBCTRL = (0x30, 0x40, 0x50)
_RXB0CTRL = 0x60
_RXB1CTRL = 0x70

_INT_RX0, _INT_RX1 = 0x01, 0x02
_INT_TX = (0x04, 0x08, 0x10)
_INT_ERR, _INT_WAK, _INT_MERR = 0x20, 0x40, 0x80
_EFLG_RX0OVR, _EFLG_RX1OVR, _EFLG_TXBO = 0x40, 0x80, 0x20
_EFLG_TXEP, _EFLG_RXEP, _EFLG_EWARN = 0x10, 0x08, 0x01
_CANCTRL_ABAT, _CANCTRL_OSM = 0x10, 0x08
_RXB_RXM_ANY = 0x60
_RXB0_BUKT = 0x04
_CNF2_BTLMODE, _CNF2_SAM = 0x80, 0x40
_STATUS_TXREQ = (0x04, 0x10, 0x40)

_STATUS_TXIF = (0x08, 0x20, 0x80)
"""TX0IF, TX1IF, TX2IF in the READ STATUS byte (DS Figure 12-8)."""


def _status_tx_flags(status: int) -> int:
    """The TXnIF bits of a READ STATUS byte, as CANINTF bits."""
    return (
        (_INT_TX[0] if status & _STATUS_TXIF[0] else 0)
        | (_INT_TX[1] if status & _STATUS_TXIF[1] else 0)
        | (_INT_TX[2] if status & _STATUS_TXIF[2] else 0)
    )


_READ_CANINTF_EFLG = bytes((_READ, _CANINTF, 0, 0))
_READ_RX_FRAMES = (bytes((_READ_RX[0],)) + bytes(13), bytes((_READ_RX[1],)) + bytes(13))
_RTS_BYTES = tuple(bytes((op,)) for op in _RTS)

_RX_ERROR_INTERRUPTS = _INT_RX0 | _INT_RX1 | _INT_ERR | _INT_MERR
_INT_TX_ANY = _INT_TX[0] | _INT_TX[1] | _INT_TX[2]

_MAX_SERVICE_ROUNDS = 8
_MODE_POLLS = 4


class SpiDevice(Protocol):
    """An SPI peripheral as the MCU sees it: one chip-select frame per call, full duplex."""

    def transfer(self, data: bytes) -> bytes:
        """Clock ``data`` out on MOSI and return what came back on MISO."""
        ...


class OperatingMode(IntEnum):
    """MCP2515 operating modes (REQOP/OPMOD codes)."""

    NORMAL = 0b000
    SLEEP = 0b001
    LOOPBACK = 0b010
    LISTEN_ONLY = 0b011
    CONFIGURATION = 0b100


class ErrorState(Enum):
    """The controller's CAN error state as EFLG reports it."""

    ERROR_ACTIVE = "error-active"
    ERROR_WARNING = "error-warning"
    ERROR_PASSIVE = "error-passive"
    BUS_OFF = "bus-off"


class Mcp2515DriverError(Exception):
    """Base of the driver's errors."""


class ChipNotResponding(Mcp2515DriverError):
    """The chip did not behave as an MCP2515 after reset or configuration (wiring, SPI, power)."""


class BitTimingError(Mcp2515DriverError, ValueError):
    """No legal MCP2515 bit timing gives the requested bit rate with this oscillator."""


@dataclass(frozen=True)
class AcceptanceFilter:
    """One acceptance filter (RXFn) in the chip's 29-bit SID:EID layout.

    Use :meth:`standard` or :meth:`extended`. ``value`` holds SID10..0 in bits 28..18 and EID17..0
    in bits 17..0; for a standard frame in filtered mode, EID15..0 are compared with data bytes 0
    and 1 (DS §4.5, "data-byte filtering").
    """

    value: int
    is_extended: bool

    @classmethod
    def standard(cls, can_id: int, data: int = 0) -> AcceptanceFilter:
        """A filter for standard frames with id ``can_id``; ``data`` = byte0 << 8 | byte1."""
        if not 0 <= can_id <= 0x7FF or not 0 <= data <= 0xFFFF:
            raise ValueError(f"standard filter id 0x{can_id:X} / data 0x{data:X} out of range")
        return cls(can_id << 18 | data, False)

    @classmethod
    def extended(cls, can_id: int) -> AcceptanceFilter:
        """A filter for extended frames with the 29-bit id ``can_id``."""
        if not 0 <= can_id <= 0x1FFF_FFFF:
            raise ValueError(f"extended filter id 0x{can_id:X} out of range")
        return cls(can_id, True)


@dataclass(frozen=True)
class AcceptanceMask:
    """One acceptance mask (RXMn): a 1 bit means "this bit must equal the filter's"."""

    value: int

    @classmethod
    def standard(cls, id_mask: int = 0x7FF, data_mask: int = 0) -> AcceptanceMask:
        """Mask for standard frames: SID bits ``id_mask``, data-byte bits ``data_mask``."""
        if not 0 <= id_mask <= 0x7FF or not 0 <= data_mask <= 0xFFFF:
            raise ValueError("standard mask out of range")
        return cls(id_mask << 18 | data_mask)

    @classmethod
    def extended(cls, id_mask: int = 0x1FFF_FFFF) -> AcceptanceMask:
        """Mask for extended frames over all 29 id bits."""
        if not 0 <= id_mask <= 0x1FFF_FFFF:
            raise ValueError("extended mask out of range")
        return cls(id_mask)


@dataclass(frozen=True)
class BitTimingConfig:
    """The CNF registers chosen for a bit rate, and what they give."""

    cnf1: int
    cnf2: int
    cnf3: int
    oscillator_hz: int

    @property
    def brp(self) -> int:
        """BRP register value."""
        return self.cnf1 & 0x3F

    @property
    def tq_per_bit(self) -> int:
        """1 + PropSeg + PS1 + PS2."""
        return 1 + (self.cnf2 & 7) + 1 + ((self.cnf2 >> 3) & 7) + 1 + (self.cnf3 & 7) + 1

    @property
    def bitrate(self) -> float:
        """Fosc / (2 · (BRP + 1) · N_TQ)."""
        return self.oscillator_hz / (2 * (self.brp + 1) * self.tq_per_bit)

    @property
    def sample_point(self) -> float:
        """(1 + PropSeg + PS1) / N_TQ."""
        return (1 + (self.cnf2 & 7) + 1 + ((self.cnf2 >> 3) & 7) + 1) / self.tq_per_bit


def compute_bit_timing(
    bitrate: int,
    oscillator_hz: int = 16_000_000,
    *,
    sample_point: float = 0.75,
    triple_sample: bool = False,
) -> BitTimingConfig:
    """Choose CNF1–CNF3 for ``bitrate`` within the MCP2515's rules.

    The search for prescaler and segment lengths is python-can's
    :meth:`can.BitTiming.from_sample_point` (with the CAN core clock Fosc/2, as the Linux driver
    models it); this function then splits TSEG1 into PropSeg and PS1 (each 1–8 TQ), keeps
    PS2 ≥ 2 TQ and makes SJW smaller than PS2 (DS §5.3).
    ``sample_point`` is a fraction (default 0.75, the value common MCP2515 tables use).

    :raises BitTimingError: when no legal timing exists (e.g. 1 Mbit/s from 8 MHz needs 4 TQ, below
        the chip's minimum of 5).
    """
    import can

    try:
        bt = can.BitTiming.from_sample_point(
            f_clock=oscillator_hz // 2, bitrate=bitrate, sample_point=sample_point * 100.0
        )
    except ValueError as exc:
        raise BitTimingError(
            f"no MCP2515 bit timing gives {bitrate} bit/s from a {oscillator_hz / 1e6:g} MHz "
            f"oscillator: {exc}"
        ) from exc
    tseg1, tseg2 = bt.tseg1, bt.tseg2
    if bt.brp > 64 or tseg2 < 2 or tseg2 > 8 or not 2 <= tseg1 <= 16 or tseg1 < tseg2:
        raise BitTimingError(
            f"{bitrate} bit/s from {oscillator_hz / 1e6:g} MHz needs BRP {bt.brp}, TSEG1 {tseg1}, "
            f"TSEG2 {tseg2}: outside the MCP2515's ranges"
        )
    ps1 = min(8, tseg1 - 1)
    prop = tseg1 - ps1
    sjw = max(1, min(4, bt.sjw, tseg2 - 1, ps1))
    cnf1 = (sjw - 1) << 6 | (bt.brp - 1)
    cnf2 = _CNF2_BTLMODE | (_CNF2_SAM if triple_sample else 0) | (ps1 - 1) << 3 | (prop - 1)
    cnf3 = tseg2 - 1
    return BitTimingConfig(cnf1, cnf2, cnf3, oscillator_hz)


@dataclass(frozen=True)
class ControllerStatus:
    """TEC, REC and EFLG as read from the chip."""

    tec: int
    rec: int
    eflg: int

    @property
    def state(self) -> ErrorState:
        """The error state EFLG reports."""
        if self.eflg & _EFLG_TXBO:
            return ErrorState.BUS_OFF
        if self.eflg & (_EFLG_TXEP | _EFLG_RXEP):
            return ErrorState.ERROR_PASSIVE
        if self.eflg & _EFLG_EWARN:
            return ErrorState.ERROR_WARNING
        return ErrorState.ERROR_ACTIVE

    @property
    def rx_overflow(self) -> bool:
        """An RX buffer overflowed (EFLG.RX0OVR or RX1OVR) since the flags were last cleared."""
        return bool(self.eflg & (_EFLG_RX0OVR | _EFLG_RX1OVR))


@dataclass
class DriverStatistics:
    """Counts the driver keeps (what a board would report in diagnostics)."""

    tx_queued: int = 0
    tx_done: int = 0
    """Buffers seen free again: at TXnIF with ``tx_interrupts``, else when READ STATUS shows
    TXREQ cleared (sent, or aborted)."""
    tx_refused: int = 0
    rx_frames: int = 0
    rx_chip_overflows: int = 0
    """Frames the chip lost because its RX buffers were full (EFLG.RXnOVR seen)."""
    rx_queue_overflows: int = 0
    """Frames dropped because the driver's software queue was full."""
    bus_errors: int = 0
    """MERRF interrupts (an error during a frame, sent or received)."""
    error_interrupts: int = 0
    interrupts_serviced: int = 0


def encode_frame_header(frame: CanFrame) -> bytes:
    """SIDH, SIDL, EID8, EID0, DLC and the data bytes, as LOAD TX BUFFER sends them."""
    ident = frame.arbitration_id
    if frame.is_extended:
        head = bytes(
            (
                ident >> 21,
                ((ident >> 18) & 0x07) << 5 | 0x08 | (ident >> 16) & 0x03,
                (ident >> 8) & 0xFF,
                ident & 0xFF,
            )
        )
    else:
        head = bytes((ident >> 3, (ident & 0x07) << 5, 0, 0))
    dlc = frame.wire_dlc | (0x40 if frame.is_remote else 0)
    return head + bytes((dlc,)) + frame.data


def decode_rx_buffer(raw: bytes) -> CanFrame:
    """A frame from the 13 bytes SIDH…D7 of an RX buffer (DS §4: SRR/IDE in SIDL, RTR in DLC)."""
    sidh, sidl, eid8, eid0, dlc_reg = raw[0], raw[1], raw[2], raw[3], raw[4]
    sid = sidh << 3 | sidl >> 5
    dlc = dlc_reg & 0x0F
    if sidl & 0x08:
        ident = sid << 18 | (sidl & 0x03) << 16 | eid8 << 8 | eid0
        remote = bool(dlc_reg & 0x40)
        extended = True
    else:
        ident = sid
        remote = bool(sidl & 0x10)
        extended = False
    # register fields cannot hold an out-of-range id or more than 8 bytes: no checks needed
    if remote:
        return CanFrame.trusted(ident, b"", extended, True, dlc or None)
    if dlc > 8:
        return CanFrame.trusted(ident, bytes(raw[5:13]), extended, False, dlc)
    return CanFrame.trusted(ident, bytes(raw[5 : 5 + dlc]), extended, False, None)


class Mcp2515Driver:
    """Board-side driver of an MCP2515 on an SPI bus.

    :param spi: the chip's SPI device (``transfer(bytes) -> bytes``).
    :param int_pin: reads the INT line, True while asserted (low); lets :meth:`service` stop without
        one more SPI read. Optional: without it the ISR re-reads CANINTF.
    :param rx_queue_size: frames the driver buffers between :meth:`service` and :meth:`receive`.
    :param name: used in log messages.
    """

    def __init__(
        self,
        spi: SpiDevice,
        *,
        int_pin: Callable[[], bool] | None = None,
        rx_queue_size: int = 64,
        name: str = "can",
    ) -> None:
        if rx_queue_size <= 0:
            raise ValueError(f"rx_queue_size must be positive, got {rx_queue_size}")
        self._spi = spi
        self._int_pin = int_pin
        self.name = name
        self._rx: deque[CanFrame] = deque()
        self._rx_limit = rx_queue_size
        self._busy = [False, False, False]
        self._txp = [0, 0, 0]
        self._frame_listeners: list[Callable[[CanFrame], None]] = []
        self.stats = DriverStatistics()
        self.bit_timing: BitTimingConfig | None = None
        self.last_status = ControllerStatus(0, 0, 0)
        self._serviced = _RX_ERROR_INTERRUPTS | _INT_WAK
        self._cleared = _INT_ERR | _INT_MERR | _INT_WAK

    # ---- SPI primitives ---------------------------------------------------------------------

    def _read(self, addr: int, n: int) -> bytes:
        return self._spi.transfer(bytes((_READ, addr)) + bytes(n))[2:]

    def _write(self, addr: int, values: bytes) -> None:
        self._spi.transfer(bytes((_WRITE, addr)) + values)

    def _modify(self, addr: int, mask: int, value: int) -> None:
        self._spi.transfer(bytes((_BIT_MODIFY, addr, mask, value)))

    def read_status(self) -> int:
        """The READ STATUS byte (RXnIF, TXREQn, TXnIF)."""
        return self._spi.transfer(bytes((_READ_STATUS, 0)))[1]

    def rx_status(self) -> int:
        """The RX STATUS byte (which buffers are full, frame type, filter hit)."""
        return self._spi.transfer(bytes((_RX_STATUS, 0)))[1]

    # ---- bring-up --------------------------------------------------------------------------------

    def reset(self) -> None:
        """RESET instruction; confirm Configuration mode.

        :raises ChipNotResponding: when CANSTAT does not show Configuration mode afterwards.
        """
        self._spi.transfer(bytes((_RESET,)))
        self._busy = [False, False, False]
        self._txp = [0, 0, 0]
        self._rx.clear()
        if self.current_mode() is not OperatingMode.CONFIGURATION:
            raise ChipNotResponding(
                f"{self.name}: CANSTAT reads 0x{self._read(_CANSTAT, 1)[0]:02X} after RESET, "
                "expected Configuration mode (0x80): check SPI wiring and the chip's supply"
            )

    def configure(
        self,
        bitrate: int,
        *,
        oscillator_hz: int = 16_000_000,
        mode: OperatingMode = OperatingMode.NORMAL,
        filters: Sequence[AcceptanceFilter] | None = None,
        masks: Sequence[AcceptanceMask] | None = None,
        rollover: bool = True,
        one_shot: bool = False,
        sample_point: float = 0.75,
        triple_sample: bool = False,
        cnf: tuple[int, int, int] | None = None,
        tx_interrupts: bool = False,
    ) -> BitTimingConfig:
        """Reset the chip and set it up: bit timing, filters, interrupts, then ``mode``.

        :param bitrate: bit/s (ignored for the timing when ``cnf`` is given, but still checked).
        :param oscillator_hz: the board's crystal.
        :param filters: up to six acceptance filters for RXF0…RXF5 (RXF0–1 feed RXB0 through the
            first mask, RXF2–5 feed RXB1 through the second); unused filters repeat the last one
            given for their buffer (or the last one overall). None: accept every frame (RXM = 11).
        :param masks: one or two masks (one is used for both buffers). Required with ``filters``.
        :param rollover: let a frame for a full RXB0 go to RXB1 (BUKT).
        :param one_shot: attempt each frame once (CANCTRL.OSM).
        :param cnf: explicit (CNF1, CNF2, CNF3), e.g. from a vendor table.
        :param tx_interrupts: raise INT when a frame has been sent (TXnIE). Off by default: the
            driver learns that a buffer is free again from READ STATUS when it needs one, which
            saves an interrupt and two SPI transactions per frame; turn it on to count
            ``stats.tx_done`` as frames leave.
        :returns: the bit timing written.
        :raises BitTimingError: for an impossible bit rate.
        :raises ChipNotResponding: when the chip does not take the configuration.
        """
        if cnf is not None:
            timing = BitTimingConfig(cnf[0], cnf[1], cnf[2], oscillator_hz)
        else:
            timing = compute_bit_timing(
                bitrate, oscillator_hz, sample_point=sample_point, triple_sample=triple_sample
            )
        if filters is not None and len(filters) > 6:
            raise ValueError(f"the MCP2515 has six acceptance filters, got {len(filters)}")
        if filters is not None and not masks:
            raise ValueError("acceptance filters need at least one mask")
        if masks is not None and not 1 <= len(masks) <= 2:
            raise ValueError(f"the MCP2515 has two acceptance masks, got {len(masks)}")

        self.reset()
        enabled = _RX_ERROR_INTERRUPTS | (_INT_TX_ANY if tx_interrupts else 0)
        self._write(_CNF3, bytes((timing.cnf3, timing.cnf2, timing.cnf1, enabled)))
        self._serviced = enabled | _INT_WAK
        self._cleared = enabled & ~(_INT_RX0 | _INT_RX1) | _INT_WAK
        rxb0 = _RXB0_BUKT if rollover else 0
        rxb1 = 0
        if filters:
            assert masks
            regs = _filter_registers(filters)
            self._write(_RXF_BASES[0], b"".join(regs[0:3]))
            self._write(_RXF_BASES[3], b"".join(regs[3:6]))
            m0 = masks[0].value
            m1 = masks[1].value if len(masks) > 1 else m0
            self._write(_RXM_BASES[0], _id_registers(m0, False) + _id_registers(m1, False))
        else:
            rxb0 |= _RXB_RXM_ANY
            rxb1 |= _RXB_RXM_ANY
        self._write(_RXB0CTRL, bytes((rxb0,)))
        self._write(_RXB1CTRL, bytes((rxb1,)))
        readback = self._read(_CNF3, 3)
        if readback != bytes((timing.cnf3, timing.cnf2, timing.cnf1)):
            raise ChipNotResponding(
                f"{self.name}: CNF3..CNF1 read back as {readback.hex()}, wrote "
                f"{timing.cnf3:02x}{timing.cnf2:02x}{timing.cnf1:02x}"
            )
        self._one_shot = one_shot
        self.bit_timing = timing
        self.set_mode(mode)
        if abs(timing.bitrate - bitrate) > 0.005 * bitrate:
            log.warning(
                "%s: CNF gives %.0f bit/s, %d bit/s requested", self.name, timing.bitrate, bitrate
            )
        log.debug(
            "%s: configured %.0f bit/s (CNF1..3 %02X %02X %02X), sample point %.1f %%, %s",
            self.name,
            timing.bitrate,
            timing.cnf1,
            timing.cnf2,
            timing.cnf3,
            timing.sample_point * 100,
            mode.name,
        )
        return timing

    _one_shot = False

    def set_mode(self, mode: OperatingMode) -> bool:
        """Request ``mode`` (keeping OSM as configured); True once CANSTAT confirms it.

        The chip defers a mode change until the frame it is sending has finished (DS §10), so a
        False here means "requested, not yet in effect": check :meth:`current_mode` later.
        """
        value = mode << 5 | (_CANCTRL_OSM if self._one_shot else 0)  # CLKEN = 0: CLKOUT off
        self._write(_CANCTRL, bytes((value,)))
        return any(self.current_mode() is mode for _ in range(_MODE_POLLS))

    def current_mode(self) -> OperatingMode:
        """CANSTAT.OPMOD.

        :raises ChipNotResponding: for an OPMOD code that is no mode (e.g. 0xFF from a floating
            MISO line).
        """
        raw = self._read(_CANSTAT, 1)[0] >> 5
        try:
            return OperatingMode(raw)
        except ValueError:
            raise ChipNotResponding(
                f"{self.name}: CANSTAT.OPMOD = {raw:03b} is not a mode: is the chip there?"
            ) from None

    # ---- transmit ---------------------------------------------------------------------------

    def send(self, frame: CanFrame, *, priority: int = 0) -> bool:
        """Queue ``frame`` in a TX buffer and request its transmission.

        :param priority: TXP, 0 (lowest) … 3 (highest); frames of one priority leave in order.
        :returns: False (frame not taken) when no suitable TX buffer is free.
        """
        if not 0 <= priority <= 3:
            raise ValueError(f"TX priority must be 0..3, got {priority}")
        n = self._free_buffer(priority)
        if n is None:
            self._refresh_tx_state()
            n = self._free_buffer(priority)
            if n is None:
                self.stats.tx_refused += 1
                return False
        spi = self._spi
        spi.transfer(bytes((_LOAD_TX[n],)) + encode_frame_header(frame))
        if self._txp[n] != priority:
            self._modify(_TXBCTRL[n], 0x03, priority)
            self._txp[n] = priority
        spi.transfer(_RTS_BYTES[n])
        self._busy[n] = True
        self.stats.tx_queued += 1
        if log.isEnabledFor(FRAME_LOG_LEVEL):
            log.log(FRAME_LOG_LEVEL, "%s TXB%d <- %s", self.name, n, frame)
        return True

    def _free_buffer(self, priority: int) -> int | None:
        busy, txp = self._busy, self._txp
        limit = 3
        for n in range(3):
            if busy[n] and txp[n] == priority:
                limit = n
                break
        for n in range(limit - 1, -1, -1):
            if not busy[n]:
                return n
        return None

    def _refresh_tx_state(self) -> None:
        status = self.read_status()
        busy = self._busy
        stale = 0
        for n in range(3):
            if busy[n] and not status & _STATUS_TXREQ[n]:
                busy[n] = False
                self.stats.tx_done += 1
                stale |= _INT_TX[n]
        stale &= self._cleared & _status_tx_flags(status)
        if stale:
            # TX interrupts on, and READ STATUS saw these frames sent before the ISR did: clear
            # their TXnIF now, so that the ISR does not take the flag for the next frame loaded
            # into the same buffer (and free that buffer while its TXREQ is set).
            self._modify(_CANINTF, stale, 0)

    def tx_pending(self) -> int:
        """Number of TX buffers still waiting to be sent (READ STATUS)."""
        self._refresh_tx_state()
        return sum(self._busy)

    def abort_all(self) -> None:
        """Abort every pending transmission (CANCTRL.ABAT, wait for TXREQ = 0, clear ABAT)."""
        self._modify(_CANCTRL, _CANCTRL_ABAT, _CANCTRL_ABAT)
        for _ in range(_MODE_POLLS):
            if not self.read_status() & (_STATUS_TXREQ[0] | _STATUS_TXREQ[1] | _STATUS_TXREQ[2]):
                break
        self._modify(_CANCTRL, _CANCTRL_ABAT, 0)
        self._refresh_tx_state()

    # ---- receive ----------------------------------------------------------------------------

    def on_frame(self, listener: Callable[[CanFrame], None]) -> None:
        """Call ``listener(frame)`` from :meth:`service` for every frame received (instead of
        queueing it for :meth:`receive`)."""
        self._frame_listeners.append(listener)

    def receive(self, *, poll: bool = True) -> CanFrame | None:
        """The oldest received frame, or None.

        :param poll: when the software queue is empty, look at the chip (READ STATUS) and fetch a
            waiting frame — for firmware that polls instead of taking the interrupt.
        """
        if self._rx:
            return self._rx.popleft()
        if poll:
            status = self.read_status()
            if status & (_INT_RX0 | _INT_RX1):
                for n in (0, 1):
                    if status & (_INT_RX0 << n):
                        self._fetch(n)
                if self._rx:
                    return self._rx.popleft()
        return None

    @property
    def rx_queued(self) -> int:
        """Frames waiting in the driver's software queue."""
        return len(self._rx)

    def _fetch(self, n: int) -> None:
        raw = self._spi.transfer(_READ_RX_FRAMES[n])
        try:
            frame = decode_rx_buffer(raw[1:])
        except ValueError as exc:  # cannot happen with a sane chip; never crash the board
            log.warning("%s: undecodable RX buffer %s: %s", self.name, raw[1:].hex(), exc)
            return
        self.stats.rx_frames += 1
        if log.isEnabledFor(FRAME_LOG_LEVEL):
            log.log(FRAME_LOG_LEVEL, "%s RXB%d -> %s", self.name, n, frame)
        if self._frame_listeners:
            for listener in self._frame_listeners:
                listener(frame)
            return
        rx = self._rx
        if len(rx) >= self._rx_limit:
            rx.popleft()
            self.stats.rx_queue_overflows += 1
        rx.append(frame)

    # ---- interrupt service routine ----------------------------------------------------------

    def service(self) -> None:
        """The interrupt service routine: call it when INT is asserted (or periodically).

        Reads CANINTF and EFLG, empties the full RX buffers, books finished transmissions, reads
        TEC/REC on an error interrupt and clears RX overflow flags, then clears the handled flags,
        repeating until INT is released.
        """
        spi = self._spi
        stats = self.stats
        stats.interrupts_serviced += 1
        int_pin = self._int_pin
        for _ in range(_MAX_SERVICE_ROUNDS):
            flags = spi.transfer(_READ_CANINTF_EFLG)
            intf = flags[2]
            if not intf & self._serviced:
                return
            if intf & _INT_RX0:
                self._fetch(0)
            if intf & _INT_RX1:
                self._fetch(1)
            clear = intf & self._cleared
            if clear:
                # Only TXnIF flags this driver enabled and clears say "sent": with TX interrupts
                # off the chip still sets TXnIF, and nobody clears it, so an old flag would book a
                # buffer that was loaded again since as free — the next send() would load it while
                # TXREQ is set and the pending frame would be lost.
                if clear & _INT_TX_ANY:
                    busy = self._busy
                    for n in range(3):
                        if clear & _INT_TX[n] and busy[n]:
                            busy[n] = False
                            stats.tx_done += 1
                if intf & _INT_MERR:
                    stats.bus_errors += 1
                if intf & _INT_ERR:
                    stats.error_interrupts += 1
                    self._on_error_interrupt(flags[3])
                spi.transfer(bytes((_BIT_MODIFY, _CANINTF, clear, 0)))
            if int_pin is not None and not int_pin():
                return
        log.warning(
            "%s: INT still asserted after %d service rounds", self.name, _MAX_SERVICE_ROUNDS
        )

    def _on_error_interrupt(self, eflg: int) -> None:
        overflow = eflg & (_EFLG_RX0OVR | _EFLG_RX1OVR)
        if overflow:
            self.stats.rx_chip_overflows += bin(overflow).count("1")
            self._modify(_EFLG, overflow, 0)
        counters = self._read(_TEC, 2)
        previous = self.last_status.state
        self.last_status = ControllerStatus(counters[0], counters[1], eflg)
        state = self.last_status.state
        if state is not previous:
            level = logging.WARNING if state is ErrorState.BUS_OFF else logging.INFO
            log.log(
                level,
                "%s: %s (TEC=%d REC=%d)",
                self.name,
                state.value,
                counters[0],
                counters[1],
            )

    # ---- status -----------------------------------------------------------------------------

    def status(self) -> ControllerStatus:
        """TEC, REC and EFLG in one READ (0x1C … 0x2D)."""
        raw = self._read(_TEC, _EFLG - _TEC + 1)
        self.last_status = ControllerStatus(raw[0], raw[1], raw[-1])
        return self.last_status


def _id_registers(value: int, extended: bool) -> bytes:
    """SIDH, SIDL, EID8, EID0 for a 29-bit SID:EID value (EXIDE in SIDL for filters)."""
    sid = value >> 18
    return bytes(
        (
            sid >> 3,
            (sid & 0x07) << 5 | (0x08 if extended else 0) | (value >> 16) & 0x03,
            (value >> 8) & 0xFF,
            value & 0xFF,
        )
    )


def _filter_registers(filters: Sequence[AcceptanceFilter]) -> list[bytes]:
    """Six filter blocks: unused ones repeat the last filter of their buffer (or the last one)."""
    rxb0 = list(filters[:2])
    rxb1 = list(filters[2:6])
    fill0 = rxb0[-1]
    fill1 = rxb1[-1] if rxb1 else filters[-1]
    while len(rxb0) < 2:
        rxb0.append(fill0)
    while len(rxb1) < 4:
        rxb1.append(fill1)
    return [_id_registers(f.value, f.is_extended) for f in (*rxb0, *rxb1)]
