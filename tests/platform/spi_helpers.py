"""Raw SPI helpers for the MCP2515 model tests: instruction bytes as in DS Table 12-1."""

from __future__ import annotations

from firmware_sim.peripherals import Mcp2515

READ, WRITE, BIT_MODIFY, RESET = 0x03, 0x02, 0x05, 0xC0
READ_STATUS, RX_STATUS = 0xA0, 0xB0


class Spi:
    """Instruction-level access to one chip (what a test bench's logic analyser would script)."""

    def __init__(self, chip: Mcp2515) -> None:
        self.chip = chip

    def read(self, addr: int, n: int = 1) -> bytes:
        return self.chip.transfer(bytes([READ, addr]) + bytes(n))[2:]

    def read1(self, addr: int) -> int:
        return self.read(addr, 1)[0]

    def write(self, addr: int, *values: int) -> None:
        self.chip.transfer(bytes([WRITE, addr, *values]))

    def modify(self, addr: int, mask: int, value: int) -> None:
        self.chip.transfer(bytes([BIT_MODIFY, addr, mask, value]))

    def reset(self) -> None:
        self.chip.transfer(bytes([RESET]))

    def status(self) -> int:
        return self.chip.transfer(bytes([READ_STATUS, 0]))[1]

    def rx_status(self) -> int:
        return self.chip.transfer(bytes([RX_STATUS, 0]))[1]

    def rts(self, mask: int) -> None:
        self.chip.transfer(bytes([0x80 | mask]))

    def load_tx(
        self, n: int, sidh: int, sidl: int, eid8: int, eid0: int, dlc: int, data: bytes = b""
    ) -> None:
        self.chip.transfer(bytes([0x40 + 2 * n, sidh, sidl, eid8, eid0, dlc]) + data)

    def load_std(
        self, n: int, can_id: int, data: bytes = b"", *, rtr: bool = False, dlc: int | None = None
    ) -> None:
        dlc = len(data) if dlc is None else dlc
        self.load_tx(n, can_id >> 3, (can_id & 7) << 5, 0, 0, (0x40 if rtr else 0) | dlc, data)

    def load_ext(self, n: int, can_id: int, data: bytes = b"") -> None:
        self.load_tx(
            n,
            can_id >> 21,
            ((can_id >> 18) & 7) << 5 | 0x08 | (can_id >> 16) & 3,
            (can_id >> 8) & 0xFF,
            can_id & 0xFF,
            len(data),
            data,
        )

    def read_rx(self, n: int) -> bytes:
        """READ RX BUFFER from SIDH: 13 bytes (clears RXnIF at CS high)."""
        return self.chip.transfer(bytes([0x90 | n << 2]) + bytes(13))[1:]

    def mode(self, reqop: int) -> None:
        """Request a mode (REQOP bits) keeping the rest of CANCTRL."""
        self.modify(0x0F, 0xE0, reqop << 5)

    def opmod(self) -> int:
        return self.read1(0x0E) >> 5

    def set_bit_timing(self, cnf1: int, cnf2: int, cnf3: int) -> None:
        self.write(0x28, cnf3, cnf2, cnf1)


def decode_std(raw: bytes) -> tuple[int, bytes]:
    """(id, data) of a standard frame from 13 RX buffer bytes."""
    ident = raw[0] << 3 | raw[1] >> 5
    n = min(raw[4] & 0x0F, 8)
    return ident, bytes(raw[5 : 5 + n])


def decode_ext_id(raw: bytes) -> int:
    return (raw[0] << 3 | raw[1] >> 5) << 18 | (raw[1] & 3) << 16 | raw[2] << 8 | raw[3]
