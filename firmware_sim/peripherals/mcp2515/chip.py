"""A register-level model of the Microchip MCP2515 stand-alone CAN controller.

What firmware sees is what the model offers: 128 registers behind the SPI instruction set
(:meth:`Mcp2515.transfer`, one chip-select frame per call) and an active-low INT pin
(:attr:`Mcp2515.int_asserted`). Its CAN side implements
:class:`firmware_sim.bus.port.CanController`, so it can be attached to the modelled
:class:`~firmware_sim.bus.medium.CanMedium` or straight to a python-can bus
(:class:`~firmware_sim.bus.pycan.PythonCanLink`); with nothing attached it still runs Loopback mode
on its own.

Facts come from the data sheet DS20001801J as collected in mcp2515-and-can.md; where that reference
marks a behaviour unverified, the choice is a field of :class:`Mcp2515Assumptions`.

Structure, after Renode's peripheral models: the register map is data (:mod:`.registers`); the SPI
instruction decoder is one explicit dispatch on the opcode with the chip-select rising edge at the
end of :meth:`transfer` (where READ RX BUFFER clears its RXnIF); every change of CANINTE/CANINTF
goes through :meth:`_update_int`, the one place that recomputes INT and CANSTAT.ICOD; and each
access to something the model does not implement logs a warning (once per kind and chip).

Fidelity notes (honest ones, as Renode leaves them):

* SPI transfers take no simulated time; the model does not check SCK rate or SPI mode.
* The oscillator start-up timer after reset is not modelled (the chip answers at once); after a wake
  from Sleep it is (128 OSC1 cycles before Listen-Only is entered).
* CLKOUT/SOF, the SAM triple sampling and WAKFIL are stored, not modelled.
* A frame's bits are not simulated: the medium decides each attempt's outcome at its end.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from firmware_sim.bus.confinement import FaultConfinement
from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.port import CanLink, NodeMode, TxOutcome
from firmware_sim.bus.timing import IFS_BITS, frame_bits
from firmware_sim.peripherals.mcp2515.assumptions import Mcp2515Assumptions
from firmware_sim.peripherals.mcp2515.bit_timing import Mcp2515BitTiming
from firmware_sim.peripherals.mcp2515.registers import (
    D0,
    DLC,
    DLC_RTR,
    EID0,
    EID8,
    FILTER_BASES,
    MASK_BASES,
    REGISTERS,
    RX_BASES,
    SIDH,
    SIDL,
    SIDL_EXIDE,
    SIDL_SRR,
    TX_BASES,
    CanCtrl,
    Eflg,
    Int,
    Mode,
    Reg,
    RxCtrl,
    TxCtrl,
    name_of,
)
from firmware_sim.runtime import Clock, Task

log = logging.getLogger(__name__)

FRAME_LOG_LEVEL = 9
"""Per-frame and per-instruction trace level, below DEBUG (python-can's convention), so a 1 kHz
loop cannot flood a DEBUG log."""

HIGH_Z = 0xFF
"""What the model returns for bytes clocked while SO is high-impedance (instruction, address)."""

_HZ1 = bytes([HIGH_Z])
_HZ2 = bytes([HIGH_Z, HIGH_Z])

OSC_STARTUP_CYCLES = 128
"""Oscillator start-up timer: OSC1 cycles before the chip runs after a wake-up (DS §8.1)."""

# Per-address write kinds, derived from the register map.
_PLAIN, _READONLY, _HOOKED = 0, 1, 2
_KIND = bytes(
    _READONLY if spec.write_mask == 0 else (_HOOKED if spec.hooked else _PLAIN)
    for spec in REGISTERS
)
_WMASK = bytes(spec.write_mask for spec in REGISTERS)
_CONFIG_ONLY = bytes(1 if spec.config_only else 0 for spec in REGISTERS)
_BIT_MODIFIABLE = bytes(1 if spec.bit_modify else 0 for spec in REGISTERS)

# Plain-int copies of the register map's enum members: IntFlag arithmetic is slow in a hot path.
_CC_ABAT = int(CanCtrl.ABAT)
_CC_CLKEN = int(CanCtrl.CLKEN)
_CC_OSM = int(CanCtrl.OSM)
_E_EWARN = int(Eflg.EWARN)
_E_RX0OVR = int(Eflg.RX0OVR)
_E_RX1OVR = int(Eflg.RX1OVR)
_E_RXEP = int(Eflg.RXEP)
_E_RXWAR = int(Eflg.RXWAR)
_E_TXBO = int(Eflg.TXBO)
_E_TXEP = int(Eflg.TXEP)
_E_TXWAR = int(Eflg.TXWAR)
_I_ERR = int(Int.ERR)
_I_MERR = int(Int.MERR)
_I_RX0 = int(Int.RX0)
_I_RX1 = int(Int.RX1)
_I_TX0 = int(Int.TX0)
_I_TX1 = int(Int.TX1)
_I_TX2 = int(Int.TX2)
_I_WAK = int(Int.WAK)
_R_BFPCTRL = int(Reg.BFPCTRL)
_R_CANCTRL = int(Reg.CANCTRL)
_R_CANINTE = int(Reg.CANINTE)
_R_CANINTF = int(Reg.CANINTF)
_R_CANSTAT = int(Reg.CANSTAT)
_R_CNF1 = int(Reg.CNF1)
_R_CNF2 = int(Reg.CNF2)
_R_CNF3 = int(Reg.CNF3)
_R_EFLG = int(Reg.EFLG)
_R_REC = int(Reg.REC)
_R_RXB0CTRL = int(Reg.RXB0CTRL)
_R_RXB1CTRL = int(Reg.RXB1CTRL)
_R_TEC = int(Reg.TEC)
_R_TXB0CTRL = int(Reg.TXB0CTRL)
_R_TXB1CTRL = int(Reg.TXB1CTRL)
_R_TXB2CTRL = int(Reg.TXB2CTRL)
_R_TXRTSCTRL = int(Reg.TXRTSCTRL)
_RX_BUKT = int(RxCtrl.BUKT)
_RX_BUKT1 = int(RxCtrl.BUKT1)
_RX_FILHIT0 = int(RxCtrl.FILHIT0)
_RX_RXRTR = int(RxCtrl.RXRTR)
_TX_ABTF = int(TxCtrl.ABTF)
_TX_MLOA = int(TxCtrl.MLOA)
_TX_TXERR = int(TxCtrl.TXERR)
_TX_TXREQ = int(TxCtrl.TXREQ)

_TX_FLAGS = (_I_TX0, _I_TX1, _I_TX2)
_RX_FLAGS = (_I_RX0, _I_RX1)


def _icod_table() -> bytes:
    # Lowest code = highest priority: ERR(1) WAK(2) TX0(3) TX1(4) TX2(5) RX0(6) RX1(7); MERR none.
    order = (
        (_I_ERR, 1),
        (_I_WAK, 2),
        (_I_TX0, 3),
        (_I_TX1, 4),
        (_I_TX2, 5),
        (_I_RX0, 6),
        (_I_RX1, 7),
    )
    out = bytearray(256)
    for v in range(256):
        for flag, code in order:
            if v & flag:
                out[v] = code
                break
    return bytes(out)


_ICOD = _icod_table()

IntListener = Callable[[bool], None]


def _rx_header(frame: CanFrame) -> bytes:
    """RXBnSIDH…RXBnDLC for a received frame (SRR in SIDL for a standard remote frame, RTR in DLC
    for an extended one: DS §4)."""
    ident = frame.arbitration_id
    dlc = frame.wire_dlc
    if frame.is_extended:
        return bytes(
            (
                ident >> 21,
                ((ident >> 18) & 0x07) << 5 | SIDL_EXIDE | (ident >> 16) & 0x03,
                (ident >> 8) & 0xFF,
                ident & 0xFF,
                dlc | (DLC_RTR if frame.is_remote else 0),
            )
        )
    return bytes(
        (ident >> 3, (ident & 0x07) << 5 | (SIDL_SRR if frame.is_remote else 0), 0, 0, dlc)
    )


_LAST_RX_HEADER: list[tuple[CanFrame | None, bytes]] = [(None, b"")]
"""The last frame loaded into an RX buffer and its header bytes: every receiver of one bus frame
gets the same object, so the header is built once per frame, not once per chip."""


class Mcp2515:
    """The MCP2515 CAN controller behind its SPI interface.

    :param clock: the simulation clock (frame timing in Loopback mode, wake-up delay).
    :param oscillator_hz: crystal frequency (1–25 MHz; 8 and 16 MHz are the common boards).
    :param name: instance name used in log messages and as the default bus node name.
    :param assumptions: choices for behaviour the data sheet leaves open.
    """

    def __init__(
        self,
        clock: Clock,
        oscillator_hz: int = 16_000_000,
        *,
        name: str = "mcp2515",
        assumptions: Mcp2515Assumptions | None = None,
    ) -> None:
        if not 1_000_000 <= oscillator_hz <= 25_000_000:
            raise ValueError(
                "MCP2515 oscillator must be 1..25 MHz (Linux mcp251x limits), "
                f"got {oscillator_hz} Hz"
            )
        self.clock = clock
        self.oscillator_hz = oscillator_hz
        self.name = name
        self.assumptions = assumptions or Mcp2515Assumptions()
        self._r = bytearray(128)
        self._confinement = FaultConfinement(self._on_error_counters)
        self._link: CanLink | None = None
        self._int_listeners: tuple[IntListener, ...] = ()
        self._int = False
        self._int_notified = False
        self._warned: set[str] = set()
        self._txrts_pins = [True, True, True]
        self._in_spi = False
        self.spi_transfers = 0
        """Number of chip-select frames seen (for tests and figures)."""
        self.trace_spi = False
        """Log every SPI transaction at :data:`FRAME_LOG_LEVEL` (off by default: ten a frame)."""
        self._init_state()
        self.reset()

    def _init_state(self) -> None:
        self._mode = Mode.CONFIGURATION
        self._in_flight: int | None = None
        self._abort_in_flight = False
        self._pending_mode: Mode | None = None
        self._tx_cache: list[CanFrame | None] = [None, None, None]
        self._filters: list[tuple[int, bool]] | None = None
        self._masks: list[int] | None = None
        self._data_filtering = False
        self._accept_cache: dict[tuple[object, ...], tuple[int | None, int | None]] = {}
        self._bit_time_ns: int | None = None
        self._loopback_task: Task | None = None
        self._wake_task: Task | None = None
        self._mab = bytearray(8)

    # ==== pins and public state ===============================================================

    @property
    def int_asserted(self) -> bool:
        """True while the active-low INT pin is driven low: (CANINTE & CANINTF) != 0 (DS §7)."""
        return self._int

    def on_int(self, listener: IntListener) -> Callable[[], None]:
        """Call ``listener(asserted)`` on every change of the INT pin; returns an unsubscribe.

        Never called in the middle of an SPI transfer: a change caused by an instruction is
        reported after chip select rises, so a listener may issue SPI transfers itself (an ISR).
        """
        self._int_listeners = (*self._int_listeners, listener)

        def unsubscribe() -> None:
            self._int_listeners = tuple(x for x in self._int_listeners if x is not listener)

        return unsubscribe

    @property
    def mode(self) -> Mode:
        """The current operating mode (CANSTAT.OPMOD)."""
        return self._mode

    @property
    def confinement(self) -> FaultConfinement:
        """TEC, REC and error state (what TEC, REC and EFLG show)."""
        return self._confinement

    @property
    def bit_timing(self) -> Mcp2515BitTiming:
        """The bit timing CNF1–CNF3 give with this chip's oscillator."""
        r = self._r
        return Mcp2515BitTiming.from_registers(
            r[_R_CNF1], r[_R_CNF2], r[_R_CNF3], self.oscillator_hz
        )

    def peek(self, address: int) -> int:
        """Read a register without SPI and without side effects — for tests and tools only.

        Firmware must use :meth:`transfer`; the driver never calls this.
        """
        address &= 0x7F
        low = address & 0x0F
        if low >= 0x0E:  # CANSTAT / CANCTRL and their mirrors: one physical register each
            return self._r[low]
        return self._r[address]

    def set_txrts_pin(self, n: int, high: bool) -> None:
        """Drive the TXnRTS input (n = 0..2). In RTS mode (TXRTSCTRL.BnRTSM) a falling edge
        requests transmission of TXBn; in digital-input mode TXRTSCTRL.BnRTS reads the level."""
        old = self._txrts_pins[n]
        self._txrts_pins[n] = high
        self._refresh_txrts()
        if old and not high and self._r[_R_TXRTSCTRL] & (1 << n):
            self._request_tx_mask(1 << n)
        self._flush_int()

    def rxbf_pin(self, n: int) -> bool | None:
        """Level of the RXnBF output (n = 0, 1): None while high-impedance (BnBFE = 0)."""
        bfp = self._r[_R_BFPCTRL]
        if not bfp & (0x04 << n):
            return None
        if bfp & (0x01 << n):  # buffer-full interrupt: low while RXBn holds a message
            return not self._r[_R_CANINTF] & (_I_RX0 << n)
        return bool(bfp & (0x10 << n))

    @property
    def clkout_hz(self) -> float | None:
        """CLKOUT frequency, or None when disabled or used as the SOF output (not modelled)."""
        ctrl = self._r[_R_CANCTRL]
        if not ctrl & _CC_CLKEN or self._r[_R_CNF3] & 0x80:
            return None
        return self.oscillator_hz / (1 << (ctrl & 0x03))

    # ==== reset ===============================================================================

    def reset(self) -> None:
        """RESET (instruction, pin or power-up; DS §12.2): registers to their reset values,
        Configuration mode, TEC = REC = 0."""
        for task in (self._loopback_task, self._wake_task):
            if task is not None:
                task.cancel()
        self._init_state()
        r = self._r
        fill = self.assumptions.buffer_reset_fill
        for spec in REGISTERS:
            r[spec.address] = spec.reset
        for base in (*TX_BASES, *RX_BASES):
            for off in range(SIDH, D0 + 8):
                r[base + off] = fill & _WMASK[base + off] if base in TX_BASES else fill
        for base in FILTER_BASES:
            for off in range(4):
                r[base + off] = fill & _WMASK[base + off]
        self._set_canctrl(self.assumptions.canctrl_reset)
        self._refresh_txrts()
        self._confinement.reset()
        self._on_error_counters()
        self._update_int()
        if self._link is not None:
            self._link.request()

    # ==== SPI =================================================================================

    def transfer(self, data: bytes) -> bytes:
        """One SPI transaction: chip select falls, ``data`` is clocked in, chip select rises.

        Returns the bytes clocked out on SO, one per byte in (full duplex); those clocked while
        the instruction and address go in are don't-care (:data:`HIGH_Z`).
        """
        n = len(data)
        if n == 0:
            return b""
        self.spi_transfers += 1
        op = data[0]
        self._in_spi = True
        try:
            if op == 0x03:  # READ
                if n < 2:
                    return bytes([HIGH_Z])
                return _HZ2 + self._read_block(data[1], n - 2)
            if op == 0x02:  # WRITE
                if n >= 3:
                    self._write_block(self._checked_address(data[1]), data, 2)
                return _HZ1 * n
            if (op & 0xF9) == 0x90:  # READ RX BUFFER 1001 0nm0
                buf = (op >> 2) & 1
                start = RX_BASES[buf] + (D0 if op & 0x02 else SIDH)
                out = _HZ1 + self._read_block(start, n - 1)
                # chip select rises: the addressed buffer's RXnIF clears (DS Table 12-1)
                self._r[_R_CANINTF] &= ~_RX_FLAGS[buf] & 0xFF
                self._update_int()
                return out
            if (op & 0xF8) == 0x40:  # LOAD TX BUFFER 0100 0abc
                sel = op & 0x07
                if sel > 5:
                    self._warn_once(
                        f"load{sel}", "LOAD TX BUFFER opcode 0x%02X is undefined; ignored", op
                    )
                    return _HZ1 * n
                buf = sel >> 1
                base = TX_BASES[buf]
                if self._r[base] & _TX_TXREQ:
                    self._warn_once(
                        f"pending{buf}",
                        "TXB%d loaded while TXREQ is set (the data sheet says to load only idle "
                        "buffers); the frame already on its way is not changed",
                        buf,
                    )
                start = base + (D0 if sel & 1 else SIDH)
                end = start + n - 1
                if end <= base + D0 + 8:  # stays inside the buffer: plain registers only
                    r = self._r
                    r[start:end] = data[1:]
                    r[base + SIDL] &= _WMASK[base + SIDL]  # unimplemented bits read 0
                    r[base + DLC] &= _WMASK[base + DLC]
                    self._tx_cache[buf] = None
                else:
                    self._write_block(start, data, 1)
                return _HZ1 * n
            if (op & 0xF8) == 0x80:  # RTS 1000 0nnn
                if op & 0x07:
                    self._request_tx_mask(op & 0x07)
                else:
                    self._warn_once("rts0", "RTS with no buffer selected (0x80); ignored")
                return _HZ1 * n
            if op == 0xA0:  # READ STATUS
                return bytes([HIGH_Z]) + bytes([self._read_status()]) * (n - 1)
            if op == 0xB0:  # RX STATUS
                return bytes([HIGH_Z]) + bytes([self._rx_status()]) * (n - 1)
            if op == 0x05:  # BIT MODIFY
                if n >= 4:
                    self._bit_modify(self._checked_address(data[1]), data[2], data[3])
                    if n > 4:
                        self._warn_once(
                            "bm-extra", "BIT MODIFY with %d extra bytes; ignored", n - 4
                        )
                return _HZ1 * n
            if op == 0xC0:  # RESET
                self._in_spi = False
                self.reset()
                return _HZ1 * n
            self._warn_once(f"op{op:02X}", "unknown SPI instruction 0x%02X; ignored", op)
            return _HZ1 * n
        finally:
            self._in_spi = False
            if self.trace_spi and log.isEnabledFor(FRAME_LOG_LEVEL):
                log.log(FRAME_LOG_LEVEL, "%s SPI %s", self.name, data.hex())
            if self._int is not self._int_notified:
                self._flush_int()

    def _checked_address(self, addr: int) -> int:
        if addr > 0x7F:
            self._warn_once(
                f"addr{addr:02X}",
                "register address 0x%02X is beyond the map; taken modulo 0x80",
                addr,
            )
        return addr & 0x7F

    def _read_block(self, addr: int, count: int) -> bytes:
        if addr > 0x7F:
            addr = self._checked_address(addr)
        end = addr + count
        r = self._r
        if end <= 0x80 and (addr & 0x0F) + count <= 0x0E:
            return bytes(r[addr:end])  # the common case: no CANSTAT/CANCTRL mirror in range
        if end > 0x80:
            self._warn_once("wrap", "sequential access ran past 0x7F; the pointer wraps to 0x00")
        out = bytearray(count)
        canstat, canctrl = r[_R_CANSTAT], r[_R_CANCTRL]
        for i in range(count):
            a = (addr + i) & 0x7F
            low = a & 0x0F
            out[i] = canstat if low == 0x0E else canctrl if low == 0x0F else r[a]
        return bytes(out)

    def _write_block(self, addr: int, data: bytes, start: int) -> None:
        r = self._r
        kind = _KIND
        wmask = _WMASK
        for i in range(start, len(data)):
            k = kind[addr]
            if k == _PLAIN:
                r[addr] = data[i] & wmask[addr]
                if 0x30 <= addr < 0x60:
                    self._tx_cache[(addr >> 4) - 3] = None
            else:
                self._write_register(addr, data[i])
            addr = (addr + 1) & 0x7F

    def _bit_modify(self, addr: int, mask: int, value: int) -> None:
        if not _BIT_MODIFIABLE[addr]:
            mask = 0xFF  # DS §12.10: the mask is forced to 0xFF on other registers
        new = (self._r[addr] & ~mask | value & mask) & 0xFF
        if _KIND[addr] == _PLAIN:
            self._r[addr] = new & _WMASK[addr]
            if 0x30 <= addr < 0x60:
                self._tx_cache[(addr >> 4) - 3] = None
        else:
            self._write_register(addr, new)

    def _write_register(self, addr: int, value: int) -> None:
        """A write with side effects or restrictions (the register map says which)."""
        kind = _KIND[addr]
        if kind == _READONLY:
            self._warn_once(f"ro{addr:02X}", "write to read-only %s ignored", name_of(addr))
            return
        if _CONFIG_ONLY[addr] and self._mode is not Mode.CONFIGURATION:
            self._warn_once(
                f"cfg{addr:02X}",
                "write to %s ignored: it is writable only in Configuration mode (DS §10.1); "
                "the chip is in %s mode",
                name_of(addr),
                self._mode.name,
            )
            return
        r = self._r
        wm = _WMASK[addr]
        new = (r[addr] & ~wm | value & wm) & 0xFF
        low = addr & 0x0F
        if low == 0x0F:
            self._write_canctrl(new)
        elif addr < 0x28:  # filters and masks
            r[addr] = new
            self._filters = None
            self._masks = None
            self._accept_cache.clear()
        elif addr in (_R_CNF1, _R_CNF2, _R_CNF3):
            r[addr] = new
            self._bit_time_ns = None
        elif addr == _R_CANINTE:
            r[addr] = new
            self._update_int()
        elif addr == _R_CANINTF:
            rising = new & ~r[addr]
            r[addr] = new
            if rising & _I_WAK and self._mode is Mode.SLEEP:
                self._schedule_wake()  # the MCU may wake the chip by setting WAKIF (Linux hw_wake)
            self._update_int()
        elif addr == _R_EFLG:
            r[addr] = new
        elif addr in (_R_TXB0CTRL, _R_TXB1CTRL, _R_TXB2CTRL):
            self._write_txbctrl((addr >> 4) - 3, new)
        elif addr == _R_RXB0CTRL:
            r[addr] = new & ~_RX_BUKT1 | (_RX_BUKT1 if new & _RX_BUKT else 0)
            self._accept_cache.clear()
            self._check_rxm(new)
        elif addr == _R_RXB1CTRL:
            r[addr] = new
            self._accept_cache.clear()
            self._check_rxm(new)
        elif addr == _R_BFPCTRL:
            r[addr] = new
        elif addr == _R_TXRTSCTRL:
            r[addr] = new
            self._refresh_txrts()
        else:  # pragma: no cover - every hooked register is handled above
            raise AssertionError(f"no write handler for {name_of(addr)}")

    def _check_rxm(self, ctrl: int) -> None:
        rxm = (ctrl >> 5) & 3
        if rxm in (1, 2):
            self._warn_once(
                f"rxm{rxm}",
                "RXM = %d%d is marked reserved in DS rev J; modelled with the older revisions' "
                "meaning (%s identifiers only)",
                rxm >> 1,
                rxm & 1,
                "standard" if rxm == 1 else "extended",
            )

    def _read_status(self) -> int:
        r = self._r
        intf = r[_R_CANINTF]
        return (
            (intf & _I_RX0)
            | (intf & _I_RX1)
            | (0x04 if r[_R_TXB0CTRL] & _TX_TXREQ else 0)
            | (0x08 if intf & _I_TX0 else 0)
            | (0x10 if r[_R_TXB1CTRL] & _TX_TXREQ else 0)
            | (0x20 if intf & _I_TX1 else 0)
            | (0x40 if r[_R_TXB2CTRL] & _TX_TXREQ else 0)
            | (0x80 if intf & _I_TX2 else 0)
        )

    def _rx_status(self) -> int:
        r = self._r
        intf = r[_R_CANINTF]
        full0, full1 = intf & _I_RX0, intf & _I_RX1
        out = (0x40 if full0 else 0) | (0x80 if full1 else 0)
        if not (full0 or full1):
            return out
        base = RX_BASES[0] if full0 else RX_BASES[1]
        ext = r[base + SIDL] & SIDL_EXIDE
        rtr = r[base] & _RX_RXRTR
        out |= (0x10 if ext else 0) | (0x08 if rtr else 0)
        if full0:
            out |= r[_R_RXB0CTRL] & _RX_FILHIT0
        else:
            hit = r[_R_RXB1CTRL] & 0x07
            out |= hit + 6 if hit < 2 else hit  # 110 / 111: RXF0 / RXF1 rolled over into RXB1
        return out

    # ==== control registers ===================================================================

    def _set_canctrl(self, value: int) -> None:
        self._r[_R_CANCTRL] = value  # the mirrors at 0x1F…0x7F are filled in by _read_block

    def _set_opmod(self, mode: Mode) -> None:
        r = self._r
        r[_R_CANSTAT] = (mode << 5) | (r[_R_CANSTAT] & 0x0E)

    def _write_canctrl(self, new: int) -> None:
        old = self._r[_R_CANCTRL]
        self._set_canctrl(new)
        if new & _CC_ABAT and not old & _CC_ABAT:
            self._abort_all()
        reqop = new >> 5
        if reqop != old >> 5 or reqop != self._mode:
            if reqop > Mode.CONFIGURATION:
                self._warn_once(
                    f"reqop{reqop}", "REQOP = %s is not a valid mode; ignored", format(reqop, "03b")
                )
                return
            if self._mode is Mode.SLEEP and reqop != Mode.SLEEP:
                self._warn_once(
                    "sleep-reqop",
                    "REQOP written while asleep: the chip leaves Sleep only on bus activity or "
                    "when the MCU sets CANINTF.WAKIF (DS §10.2); request kept for later",
                )
                return
            self._request_mode(Mode(reqop))

    def _request_mode(self, mode: Mode) -> None:
        if self._in_flight is not None:
            self._pending_mode = mode  # DS §10: the change waits for the frame on the wire
            return
        self._enter_mode(mode)

    def _enter_mode(self, mode: Mode) -> None:
        previous = self._mode
        self._pending_mode = None
        if mode is previous:
            return
        self._mode = mode
        self._set_opmod(mode)
        if mode is Mode.CONFIGURATION:
            self._confinement.reset()  # DS §10.1: entering Configuration mode clears TEC and REC
        if previous is Mode.CONFIGURATION:
            problems = self.bit_timing.violations()
            if problems:
                self._warn_once(
                    "cnf", "CNF1-3 leave the data sheet's bit-timing rules: %s", "; ".join(problems)
                )
        if log.isEnabledFor(logging.DEBUG):
            log.debug("%s: %s -> %s mode", self.name, previous.name, mode.name)
        if mode is Mode.LOOPBACK:
            self._loopback_next()
        if self._link is not None:
            self._link.request()

    def _write_txbctrl(self, n: int, new: int) -> None:
        addr = TX_BASES[n]
        old = self._r[addr]
        if new & _TX_TXREQ and not old & _TX_TXREQ:
            # setting TXREQ clears ABTF, MLOA and TXERR (reference §5.1)
            self._r[addr] = new & ~(_TX_ABTF | _TX_MLOA | _TX_TXERR)
            self._tx_requested(n)
            return
        self._r[addr] = new  # bits 6:4 are read-only: ``new`` carries them over
        if old & _TX_TXREQ and not new & _TX_TXREQ and self._in_flight == n:
            self._abort_in_flight = True  # the frame on the wire finishes; a failure is not retried

    def _request_tx_mask(self, mask: int) -> None:
        # Every buffer one RTS instruction names is requested before any starts, so the chip
        # picks among all of them by TXP, then the higher buffer number (DS §3.2), in Loopback
        # mode as in Normal mode.
        r = self._r
        start = False
        for n in range(3):
            if mask & (1 << n):
                addr = TX_BASES[n]
                if not r[addr] & _TX_TXREQ:
                    r[addr] = (r[addr] & ~(_TX_ABTF | _TX_MLOA | _TX_TXERR)) | _TX_TXREQ
                    start |= self._mark_requested(n)
        if start:
            self._start_tx()

    def _tx_requested(self, n: int) -> None:
        if self._mark_requested(n):
            self._start_tx()

    def _mark_requested(self, n: int) -> bool:
        """Set TXREQ of buffer ``n``; False when a held ABAT aborts it at once."""
        r = self._r
        addr = TX_BASES[n]
        r[addr] |= _TX_TXREQ
        if self.assumptions.abat_is_level_sensitive and r[_R_CANCTRL] & _CC_ABAT:
            r[addr] = r[addr] & ~_TX_TXREQ | _TX_ABTF
            return False
        return True

    def _start_tx(self) -> None:
        """Hand the pending request(s) to the bus, or start the next Loopback frame."""
        if self._mode is Mode.NORMAL:
            if self._link is not None:
                self._link.request()
            else:
                self._warn_once(
                    "nobus",
                    "transmission requested in Normal mode but the chip is attached to no bus; "
                    "it stays pending",
                )
        elif self._mode is Mode.LOOPBACK:
            self._loopback_next()

    def _abort_all(self) -> None:
        r = self._r
        for n, addr in enumerate(TX_BASES):
            if r[addr] & _TX_TXREQ:
                if n == self._in_flight:
                    self._abort_in_flight = True
                else:
                    r[addr] = r[addr] & ~_TX_TXREQ | _TX_ABTF

    def _refresh_txrts(self) -> None:
        r = self._r
        modes = r[_R_TXRTSCTRL] & 0x07
        levels = 0
        for n in range(3):
            if self._txrts_pins[n] and not modes & (1 << n):
                levels |= 0x08 << n
        r[_R_TXRTSCTRL] = modes | levels

    # ==== interrupts ==========================================================================

    def _update_int(self) -> None:
        """The one place that derives INT and CANSTAT.ICOD from CANINTE and CANINTF."""
        r = self._r
        active = r[_R_CANINTE] & r[_R_CANINTF]
        icod = _ICOD[active]
        canstat = r[_R_CANSTAT]
        if (canstat >> 1) & 0x07 != icod:
            r[_R_CANSTAT] = (canstat & 0xE0) | icod << 1
        self._int = active != 0

    def _flush_int(self) -> None:
        if self._in_spi or self._int is self._int_notified:
            return
        level = self._int_notified = self._int
        for listener in self._int_listeners:
            listener(level)

    # ==== error state =========================================================================

    def _on_error_counters(self) -> None:
        c = self._confinement
        r = self._r
        tec, rec = c.tec, c.rec
        r[_R_TEC] = min(tec, 255)
        r[_R_REC] = min(rec, 255)
        bits = 0
        if tec >= 96:
            bits |= _E_TXWAR
        if rec >= 96:
            bits |= _E_RXWAR
        if bits:
            bits |= _E_EWARN
        if tec >= 128:
            bits |= _E_TXEP
        if rec >= 128:
            bits |= _E_RXEP
        if c.bus_off:
            bits |= _E_TXBO
        old = r[_R_EFLG] & 0x3F
        if bits != old:
            r[_R_EFLG] = (r[_R_EFLG] & 0xC0) | bits
            if bits & ~old or self.assumptions.errif_on_leaving_state:
                r[_R_CANINTF] |= _I_ERR
            self._update_int()
            if log.isEnabledFor(logging.DEBUG):
                log.debug("%s: TEC=%d REC=%d %s", self.name, tec, rec, c.state.value)

    # ==== transmit ============================================================================

    def _pick_tx(self) -> int | None:
        """DS §3.2: highest TXP first; on a tie the higher buffer number."""
        r = self._r
        best, best_key = None, -1
        for n in range(3):
            ctrl = r[TX_BASES[n]]
            if ctrl & _TX_TXREQ:
                key = (ctrl & 0x03) << 2 | n
                if key > best_key:
                    best, best_key = n, key
        return best

    def _tx_frame(self, n: int) -> CanFrame:
        frame = self._tx_cache[n]
        if frame is not None:
            return frame
        r = self._r
        base = TX_BASES[n]
        sidh, sidl, dlc_reg = r[base + SIDH], r[base + SIDL], r[base + DLC]
        sid = sidh << 3 | sidl >> 5
        dlc = dlc_reg & 0x0F
        remote = bool(dlc_reg & DLC_RTR)
        extended = bool(sidl & SIDL_EXIDE)
        ident = (
            sid << 18 | (sidl & 0x03) << 16 | r[base + EID8] << 8 | r[base + EID0]
            if extended
            else sid
        )
        # register fields cannot be out of range: build the frame without re-checking
        if remote:
            frame = CanFrame.trusted(ident, b"", extended, True, dlc or None)
        elif dlc > 8:
            frame = CanFrame.trusted(
                ident, bytes(r[base + D0 : base + D0 + 8]), extended, False, dlc
            )
        else:
            frame = CanFrame.trusted(
                ident, bytes(r[base + D0 : base + D0 + dlc]), extended, False, None
            )
        self._tx_cache[n] = frame
        return frame

    def _finish_tx(self, outcome: TxOutcome) -> None:
        n = self._in_flight
        if n is None:
            return  # reset while the frame was on the wire
        self._in_flight = None
        r = self._r
        addr = TX_BASES[n]
        aborting = self._abort_in_flight
        self._abort_in_flight = False
        if outcome is TxOutcome.SUCCESS:
            r[addr] &= ~_TX_TXREQ & 0xFF
            r[_R_CANINTF] |= _TX_FLAGS[n]
        else:
            if outcome is TxOutcome.LOST_ARBITRATION:
                r[addr] |= _TX_MLOA
            else:
                r[addr] |= _TX_TXERR
                r[_R_CANINTF] |= _I_MERR
            one_shot = bool(r[_R_CANCTRL] & _CC_OSM)
            if aborting or one_shot:
                abat = bool(r[_R_CANCTRL] & _CC_ABAT)
                if r[addr] & _TX_TXREQ or abat:
                    set_abtf = abat or (one_shot and self.assumptions.one_shot_failure_sets_abtf)
                    r[addr] = r[addr] & ~_TX_TXREQ | (_TX_ABTF if set_abtf else 0)
        self._update_int()
        if self._pending_mode is not None:
            self._enter_mode(self._pending_mode)

    # ==== loopback ============================================================================

    def _loopback_next(self) -> None:
        if self._mode is not Mode.LOOPBACK or self._in_flight is not None:
            return
        n = self._pick_tx()
        if n is None:
            return
        frame = self._tx_frame(n)
        self._in_flight = n
        bit_ns = self.can_bit_time_ns()
        bits = frame_bits(frame)
        end = self.clock.now_ns + (bits - IFS_BITS) * bit_ns
        self._loopback_task = self.clock.call_at_ns(
            end, lambda: self._loopback_done(frame, IFS_BITS * bit_ns), name=f"{self.name}.loopback"
        )

    def _loopback_done(self, frame: CanFrame, ifs_ns: int) -> None:
        self._loopback_task = None
        self._finish_tx(TxOutcome.SUCCESS)
        self._receive(frame)
        self._flush_int()
        if self._mode is Mode.LOOPBACK and self._pick_tx() is not None:
            self._loopback_task = self.clock.call_at_ns(
                self.clock.now_ns + ifs_ns, self._loopback_next, name=f"{self.name}.loopback"
            )

    # ==== receive =============================================================================

    def _filter_table(self) -> tuple[list[tuple[int, bool]], list[int]]:
        filters, masks = self._filters, self._masks
        if filters is None or masks is None:
            r = self._r

            def id29(base: int) -> int:
                sidl = r[base + 1]
                return (
                    (r[base] << 3 | sidl >> 5) << 18
                    | (sidl & 0x03) << 16
                    | r[base + 2] << 8
                    | r[base + 3]
                )

            filters = [(id29(b), bool(r[b + 1] & SIDL_EXIDE)) for b in FILTER_BASES]
            masks = [id29(b) for b in MASK_BASES]
            self._filters, self._masks = filters, masks
            self._data_filtering = any(m & 0xFFFF for m in masks)
            self._accept_cache.clear()
        return filters, masks

    def _match(self, frame: CanFrame, rxm: int, first: int, last: int, mask: int) -> int | None:
        """Index of the first filter in first..last that accepts ``frame`` (DS §4.5), or None."""
        filters, _ = self._filter_table()
        ident = frame.arbitration_id
        if frame.is_extended:
            if rxm == 1:
                return None
            for i in range(first, last + 1):
                fid, exide = filters[i]
                if (exide or rxm == 2) and not (ident ^ fid) & mask:
                    return i
            return None
        if rxm == 2:
            return None
        cand = ident << 18
        m = mask & 0x1FFC0000
        if rxm == 0:
            data = frame.data
            if len(data) >= 2:
                cand |= data[0] << 8 | data[1]
                m |= mask & 0xFFFF
            elif len(data) == 1:
                cand |= data[0] << 8
                m |= mask & (0xFF00 if self.assumptions.missing_data_bytes_match else 0xFFFF)
            elif not self.assumptions.missing_data_bytes_match:
                m |= mask & 0xFFFF
        for i in range(first, last + 1):
            fid, exide = filters[i]
            if (not exide or rxm == 1) and not (cand ^ fid) & m:
                return i
        return None

    def _acceptance(self, frame: CanFrame) -> tuple[int | None, int | None]:
        """(filter of RXB0 that accepts ``frame``, filter of RXB1 that does), each None when none
        does — DS §4.5 with the RXM modes. Memoised per id (and data bytes 0-1 when data-byte
        filtering is in use): filters can only change in Configuration mode, which clears it."""
        r = self._r
        rxm0 = (r[_R_RXB0CTRL] >> 5) & 3
        rxm1 = (r[_R_RXB1CTRL] >> 5) & 3
        _, masks = self._filter_table()
        key: tuple[object, ...]
        if not frame.is_extended and self._data_filtering:
            key = (frame.arbitration_id, False, frame.is_remote, frame.data[:2])
        else:
            key = (frame.arbitration_id, frame.is_extended, frame.is_remote)
        cache = self._accept_cache
        hits = cache.get(key)
        if hits is None:
            accept_all = self.assumptions.filhit_when_accept_all
            hit0 = accept_all if rxm0 == 3 else self._match(frame, rxm0, 0, 1, masks[0])
            hit1 = 2 + accept_all if rxm1 == 3 else self._match(frame, rxm1, 2, 5, masks[1])
            hits = (hit0, hit1)
            if len(cache) >= 4096:
                cache.clear()
            cache[key] = hits
        return hits

    def _receive(self, frame: CanFrame) -> None:
        """End of a valid frame: MAB → acceptance filtering → RXB0/RXB1 (DS Figure 4-3)."""
        r = self._r
        data = frame.data
        if data:
            self._mab[: len(data)] = data
        hit, hit1 = self._acceptance(frame)
        intf = r[_R_CANINTF]
        if hit is not None:
            if not intf & _I_RX0:
                self._load_rx(0, frame, hit)
            elif r[_R_RXB0CTRL] & _RX_BUKT:
                if not intf & _I_RX1:
                    self._load_rx(1, frame, hit)  # rollover: RXB1's filters are not consulted
                else:
                    self._overflow(_E_RX1OVR)
            else:
                self._overflow(_E_RX0OVR)
        elif hit1 is not None:
            hit = hit1
            if not intf & _I_RX1:
                self._load_rx(1, frame, hit)
            else:
                self._overflow(_E_RX1OVR)
        else:
            return  # no filter took it: nothing changes (the MAB holds its data)
        self._update_int()
        if log.isEnabledFor(FRAME_LOG_LEVEL):
            log.log(FRAME_LOG_LEVEL, "%s RX %s filter %s", self.name, frame, hit)

    def _load_rx(self, n: int, frame: CanFrame, hit: int) -> None:
        r = self._r
        base = RX_BASES[n]
        cached_frame, header = _LAST_RX_HEADER[0]
        if cached_frame is not frame:  # the other receivers of the same frame reuse its image
            header = _rx_header(frame)
            _LAST_RX_HEADER[0] = (frame, header)  # one atomic store of the pair
        r[base + SIDH : base + D0] = header
        r[base + D0 : base + D0 + 8] = self._mab
        rtr = _RX_RXRTR if frame.is_remote else 0
        if n == 0:
            r[base] = (r[base] & 0x66) | rtr | (hit & 1)  # keep RXM, BUKT, BUKT1
        else:
            r[base] = (r[base] & 0x60) | rtr | hit
        r[_R_CANINTF] |= _RX_FLAGS[n]

    def _overflow(self, flag: int) -> None:
        r = self._r
        r[_R_EFLG] |= flag
        r[_R_CANINTF] |= _I_ERR

    # ==== sleep ===============================================================================

    def _schedule_wake(self) -> None:
        if self._wake_task is not None:
            return
        delay = OSC_STARTUP_CYCLES / self.oscillator_hz
        self._wake_task = self.clock.call_later(delay, self._wake, name=f"{self.name}.wake")

    def _wake(self) -> None:
        self._wake_task = None
        if self._mode is not Mode.SLEEP:
            return
        ctrl = self._r[_R_CANCTRL]
        self._set_canctrl((ctrl & 0x1F) | Mode.LISTEN_ONLY << 5)
        self._enter_mode(Mode.LISTEN_ONLY)  # wakes into Listen-Only (reference §5.3)
        self._flush_int()

    # ==== CAN side (firmware_sim.bus.port.CanController) ======================================

    def can_link(self, link: CanLink | None) -> None:
        """Attached to a bus (None: detached)."""
        if self._in_flight is not None and self._mode is not Mode.LOOPBACK:
            self._in_flight = None
            self._abort_in_flight = False
        self._link = link

    def can_mode(self) -> NodeMode:
        """How the chip takes part in bus traffic in its current mode."""
        mode = self._mode
        if mode is Mode.NORMAL:
            return NodeMode.ACTIVE
        if mode is Mode.LISTEN_ONLY:
            return NodeMode.LISTEN
        if mode is Mode.SLEEP:
            return NodeMode.SLEEP
        return NodeMode.OFF

    def can_bit_time_ns(self) -> int:
        """Nominal bit time in ns from CNF1–CNF3 and the oscillator."""
        bt = self._bit_time_ns
        if bt is None:
            bt = self._bit_time_ns = self.bit_timing.bit_time_ns
        return bt

    def can_next_frame(self) -> CanFrame | None:
        """Start of frame: the highest-priority pending buffer's frame (snapshot), or None."""
        if self._mode is not Mode.NORMAL or self._in_flight is not None:
            return None
        n = self._pick_tx()
        if n is None:
            return None
        self._in_flight = n
        frame = self._tx_frame(n)
        if log.isEnabledFor(FRAME_LOG_LEVEL):
            log.log(FRAME_LOG_LEVEL, "%s TX start TXB%d %s", self.name, n, frame)
        return frame

    def can_tx_outcome(self, outcome: TxOutcome) -> None:
        """End of the attempt: TXREQ/TXnIF on success; MLOA or TXERR+MERRF, one-shot and abort
        handling otherwise (DS §3)."""
        n = self._in_flight
        if (
            outcome is TxOutcome.LOST_ARBITRATION
            and n is not None
            and not self._abort_in_flight
            and self._pending_mode is None
            and not self._r[_R_CANCTRL] & _CC_OSM
        ):  # the common case on a busy bus: MLOA, stay pending, no interrupt source changes
            self._in_flight = None
            self._r[TX_BASES[n]] |= _TX_MLOA
            return
        self._finish_tx(outcome)
        self._flush_int()

    def can_tx_pending(self) -> bool:
        """A TX buffer is waiting (TXREQ set) and the chip is in Normal mode."""
        r = self._r
        return self._mode is Mode.NORMAL and bool((r[0x30] | r[0x40] | r[0x50]) & _TX_TXREQ)

    def can_frame_seen(self, frame: CanFrame) -> None:
        """A valid frame from another node (Normal and Listen-Only modes)."""
        if self._mode is Mode.NORMAL or self._mode is Mode.LISTEN_ONLY:
            self._receive(frame)
            self._flush_int()

    def can_rx_error(self) -> None:
        """An error seen while receiving: CANINTF.MERRF."""
        if self._mode in (Mode.NORMAL, Mode.LISTEN_ONLY):
            self._r[_R_CANINTF] |= _I_MERR
            self._update_int()
            self._flush_int()

    def can_bus_activity(self) -> None:
        """Bus activity while asleep: WAKIF and, after the oscillator starts, Listen-Only."""
        if self._mode is not Mode.SLEEP:
            return
        if self.assumptions.wake_requires_wakie and not self._r[_R_CANINTE] & _I_WAK:
            return
        self._r[_R_CANINTF] |= _I_WAK
        self._update_int()
        self._schedule_wake()
        self._flush_int()

    # ==== diagnostics =========================================================================

    def _warn_once(self, key: str, msg: str, *args: object) -> None:
        if key in self._warned:
            return
        self._warned.add(key)
        log.warning("%s: %s", self.name, msg % args if args else msg)

    def __repr__(self) -> str:
        return (
            f"<Mcp2515 {self.name!r} {self._mode.name} TEC={self._confinement.tec} "
            f"REC={self._confinement.rec} INT={'low' if self._int else 'high'}>"
        )
