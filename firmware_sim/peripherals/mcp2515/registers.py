"""The MCP2515 register map as data: addresses, bit fields, reset values and access rules.

Source: Microchip MCP2515 data sheet DS20001801J, Table 11-1 and the register descriptions, as
collected (with confidence tags) in mcp2515-and-can.md §2–3. One physical CANSTAT appears at every
``0x?E`` and one CANCTRL at every ``0x?F``.

Each :class:`RegisterSpec` says what a write may change (``write_mask``), whether the register only
accepts writes in Configuration mode, whether BIT MODIFY applies a real mask to it (on every other
register the data sheet forces the mask to 0xFF), and whether the model gives a write a side effect
(``hooked``). :data:`REGISTERS` has one entry per implemented address 0x00–0x7F.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, IntFlag


class Reg(IntEnum):
    """Register addresses (DS Table 11-1)."""

    RXF0SIDH = 0x00
    RXF1SIDH = 0x04
    RXF2SIDH = 0x08
    BFPCTRL = 0x0C
    TXRTSCTRL = 0x0D
    CANSTAT = 0x0E
    CANCTRL = 0x0F
    RXF3SIDH = 0x10
    RXF4SIDH = 0x14
    RXF5SIDH = 0x18
    TEC = 0x1C
    REC = 0x1D
    RXM0SIDH = 0x20
    RXM1SIDH = 0x24
    CNF3 = 0x28
    CNF2 = 0x29
    CNF1 = 0x2A
    CANINTE = 0x2B
    CANINTF = 0x2C
    EFLG = 0x2D
    TXB0CTRL = 0x30
    TXB1CTRL = 0x40
    TXB2CTRL = 0x50
    RXB0CTRL = 0x60
    RXB1CTRL = 0x70


FILTER_BASES = (0x00, 0x04, 0x08, 0x10, 0x14, 0x18)
"""RXF0…RXF5: SIDH, SIDL, EID8, EID0 each."""
MASK_BASES = (0x20, 0x24)
"""RXM0, RXM1."""
TX_BASES = (0x30, 0x40, 0x50)
RX_BASES = (0x60, 0x70)

# Offsets inside a TX/RX buffer block.
CTRL, SIDH, SIDL, EID8, EID0, DLC, D0 = 0, 1, 2, 3, 4, 5, 6


class Instruction(IntEnum):
    """SPI instruction opcodes (DS Table 12-1)."""

    WRITE = 0x02
    READ = 0x03
    BIT_MODIFY = 0x05
    LOAD_TX_BUFFER = 0x40  # 0x40..0x45
    RTS = 0x80  # 0x81..0x87
    READ_RX_BUFFER = 0x90  # 0x90, 0x92, 0x94, 0x96
    READ_STATUS = 0xA0
    RX_STATUS = 0xB0
    RESET = 0xC0


class Mode(IntEnum):
    """REQOP / OPMOD codes (CANCTRL[7:5], CANSTAT[7:5])."""

    NORMAL = 0b000
    SLEEP = 0b001
    LOOPBACK = 0b010
    LISTEN_ONLY = 0b011
    CONFIGURATION = 0b100


class CanCtrl(IntFlag):
    """CANCTRL bits below REQOP."""

    ABAT = 0x10
    OSM = 0x08
    CLKEN = 0x04
    CLKPRE1 = 0x02
    CLKPRE0 = 0x01


class Int(IntFlag):
    """CANINTE / CANINTF bits."""

    RX0 = 0x01
    RX1 = 0x02
    TX0 = 0x04
    TX1 = 0x08
    TX2 = 0x10
    ERR = 0x20
    WAK = 0x40
    MERR = 0x80


class Eflg(IntFlag):
    """EFLG bits."""

    EWARN = 0x01
    RXWAR = 0x02
    TXWAR = 0x04
    RXEP = 0x08
    TXEP = 0x10
    TXBO = 0x20
    RX0OVR = 0x40
    RX1OVR = 0x80


class TxCtrl(IntFlag):
    """TXBnCTRL bits."""

    TXP0 = 0x01
    TXP1 = 0x02
    TXREQ = 0x08
    TXERR = 0x10
    MLOA = 0x20
    ABTF = 0x40


class RxCtrl(IntFlag):
    """RXBnCTRL bits (FILHIT0 / BUKT / BUKT1 on RXB0, FILHIT2:0 on RXB1)."""

    FILHIT0 = 0x01
    BUKT1 = 0x02
    BUKT = 0x04
    RXRTR = 0x08
    RXM0 = 0x20
    RXM1 = 0x40


SIDL_EXIDE = 0x08
"""TXBnSIDL / RXFnSIDL: extended identifier; RXBnSIDL: IDE."""
SIDL_SRR = 0x10
"""RXBnSIDL: standard remote request."""
DLC_RTR = 0x40
"""TXBnDLC: remote frame; RXBnDLC: extended remote request."""


@dataclass(frozen=True)
class RegisterSpec:
    """One register as the model implements it.

    ``write_mask``: bits a WRITE may change (others are read-only or unimplemented).
    ``config_only``: writes are ignored (with a warning) outside Configuration mode (DS §10.1).
    ``bit_modify``: BIT MODIFY uses the given mask (else it is forced to 0xFF, DS §12.10).
    ``hooked``: a write has side effects the model implements in code.
    """

    address: int
    name: str
    reset: int = 0x00
    write_mask: int = 0xFF
    config_only: bool = False
    bit_modify: bool = False
    hooked: bool = False


def _build() -> tuple[RegisterSpec, ...]:
    regs: dict[int, RegisterSpec] = {}

    def add(spec: RegisterSpec) -> None:
        assert spec.address not in regs, spec
        regs[spec.address] = spec

    for n, base in enumerate(FILTER_BASES):
        add(RegisterSpec(base, f"RXF{n}SIDH", config_only=True, hooked=True))
        add(RegisterSpec(base + 1, f"RXF{n}SIDL", write_mask=0xEB, config_only=True, hooked=True))
        add(RegisterSpec(base + 2, f"RXF{n}EID8", config_only=True, hooked=True))
        add(RegisterSpec(base + 3, f"RXF{n}EID0", config_only=True, hooked=True))
    for n, base in enumerate(MASK_BASES):
        add(RegisterSpec(base, f"RXM{n}SIDH", config_only=True, hooked=True))
        add(RegisterSpec(base + 1, f"RXM{n}SIDL", write_mask=0xE3, config_only=True, hooked=True))
        add(RegisterSpec(base + 2, f"RXM{n}EID8", config_only=True, hooked=True))
        add(RegisterSpec(base + 3, f"RXM{n}EID0", config_only=True, hooked=True))
    add(RegisterSpec(Reg.BFPCTRL, "BFPCTRL", write_mask=0x3F, bit_modify=True, hooked=True))
    add(
        RegisterSpec(
            Reg.TXRTSCTRL,
            "TXRTSCTRL",
            reset=0x38,  # B2RTS..B0RTS read the pins, pulled up (assumption, reference §3.4)
            write_mask=0x07,
            config_only=True,
            bit_modify=True,
            hooked=True,
        )
    )
    for high in range(8):
        add(RegisterSpec(high << 4 | 0x0E, "CANSTAT", reset=0x80, write_mask=0x00))
        add(RegisterSpec(high << 4 | 0x0F, "CANCTRL", reset=0x87, bit_modify=True, hooked=True))
    add(RegisterSpec(Reg.TEC, "TEC", write_mask=0x00))
    add(RegisterSpec(Reg.REC, "REC", write_mask=0x00))
    add(
        RegisterSpec(
            Reg.CNF3, "CNF3", write_mask=0xC7, config_only=True, bit_modify=True, hooked=True
        )
    )
    add(RegisterSpec(Reg.CNF2, "CNF2", config_only=True, bit_modify=True, hooked=True))
    add(RegisterSpec(Reg.CNF1, "CNF1", config_only=True, bit_modify=True, hooked=True))
    add(RegisterSpec(Reg.CANINTE, "CANINTE", bit_modify=True, hooked=True))
    add(RegisterSpec(Reg.CANINTF, "CANINTF", bit_modify=True, hooked=True))
    add(RegisterSpec(Reg.EFLG, "EFLG", write_mask=0xC0, bit_modify=True, hooked=True))
    for n, base in enumerate(TX_BASES):
        add(RegisterSpec(base, f"TXB{n}CTRL", write_mask=0x0B, bit_modify=True, hooked=True))
        add(RegisterSpec(base + SIDH, f"TXB{n}SIDH"))
        add(RegisterSpec(base + SIDL, f"TXB{n}SIDL", write_mask=0xEB))
        add(RegisterSpec(base + EID8, f"TXB{n}EID8"))
        add(RegisterSpec(base + EID0, f"TXB{n}EID0"))
        add(RegisterSpec(base + DLC, f"TXB{n}DLC", write_mask=0x4F))
        for d in range(8):
            add(RegisterSpec(base + D0 + d, f"TXB{n}D{d}"))
    add(RegisterSpec(Reg.RXB0CTRL, "RXB0CTRL", write_mask=0x64, bit_modify=True, hooked=True))
    add(RegisterSpec(Reg.RXB1CTRL, "RXB1CTRL", write_mask=0x60, bit_modify=True, hooked=True))
    for n, base in enumerate(RX_BASES):
        for off, name in (
            (SIDH, "SIDH"),
            (SIDL, "SIDL"),
            (EID8, "EID8"),
            (EID0, "EID0"),
            (DLC, "DLC"),
        ):
            add(RegisterSpec(base + off, f"RXB{n}{name}", write_mask=0x00))
        for d in range(8):
            add(RegisterSpec(base + D0 + d, f"RXB{n}D{d}", write_mask=0x00))
    assert sorted(regs) == list(range(0x80)), sorted(set(range(0x80)) - set(regs))
    return tuple(regs[a] for a in range(0x80))


REGISTERS: tuple[RegisterSpec, ...] = _build()
"""One :class:`RegisterSpec` per address 0x00–0x7F."""

NAMES: tuple[str, ...] = tuple(spec.name for spec in REGISTERS)


def name_of(address: int) -> str:
    """Register name at ``address`` (e.g. ``0x2C`` → ``"CANINTF"``)."""
    return NAMES[address & 0x7F]
