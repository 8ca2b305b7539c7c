"""CRC-8/SAE-J1850, table-driven: the check byte of every SPI transfer between main board and pico.

Parameters: polynomial 0x1D, initial value 0xFF, no reflection, final XOR 0xFF; check value 0x4B
for ``b"123456789"`` (the CRC catalogue's CRC-8/SAE-J1850). Why this one: x⁸+x⁴+x³+x²+1 is a
primitive polynomial (period 255), so every 1- and 2-bit error is caught in codewords of up to
255 bits, and a 31-byte transfer is 248 bits (the tests check every 2-bit error exhaustively).
CRC-8/AUTOSAR (0x2F) was the first choice and fails that test: its period is 127, so two flipped
bits 127 apart pass. The non-zero initial value and final XOR mean that a bus stuck at all-zeros
or all-ones (MISO floating or shorted) is never taken for a valid transfer.
"""

from __future__ import annotations

POLY = 0x1D
INIT = 0xFF
XOR_OUT = 0xFF


def _table() -> tuple[int, ...]:
    out = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        out.append(crc)
    return tuple(out)


TABLE = _table()


def crc8(data: bytes | bytearray | memoryview) -> int:
    """CRC-8/SAE-J1850 of ``data``."""
    crc = INIT
    table = TABLE
    for b in bytes(data):
        crc = table[crc ^ b]
    return crc ^ XOR_OUT
