"""Emulated on-chip NOR flash and an atomic record store on top of it (the finger board's NVM).

:class:`EmulatedFlash` behaves like the MCU's internal flash: erased bytes read ``0xFF``; erase
works
on whole sectors; programming can only clear bits (``old & new``), so writing over data that was not
erased corrupts it, as on the real part. It outlives the board's power cycles (the assembly keeps
the
object; ``path`` also keeps it in a file between processes). Fault injection:
:meth:`cut_power_after`
makes the operation in progress stop after a number of byte operations and raise
:class:`FlashPowerLoss`, leaving a half-programmed or half-erased sector, exactly what a power cut
leaves.

:class:`FlashRecordStore` keeps one record (a byte string) in two banks of sectors, A and B. A
commit
erases the bank that does *not* hold the newest valid copy, programs the payload, then the header's
sequence number, length and CRC-32, and last its magic word. A bank is valid only with its magic,
a length that fits and a matching CRC, so at any instant of a power cut the store reads back either
the old record or the new one, never a mixture.
"""

from __future__ import annotations

import logging
import os
import struct
import zlib
from pathlib import Path

from mypy_extensions import mypyc_attr

log = logging.getLogger(__name__)

ERASED = 0xFF


@mypyc_attr(native_class=False)
class FlashError(RuntimeError):
    """Bad use of the flash (address out of range, unaligned erase)."""


@mypyc_attr(native_class=False)
class FlashPowerLoss(RuntimeError):
    """The supply was cut while a flash operation was in progress (fault injection)."""


class EmulatedFlash:
    """``sector_count`` sectors of ``sector_size`` bytes of NOR flash."""

    def __init__(
        self, *, sector_size: int = 2048, sector_count: int = 8, path: str | Path | None = None
    ) -> None:
        self.sector_size = sector_size
        self.sector_count = sector_count
        self.size = sector_size * sector_count
        self._path = Path(path) if path is not None else None
        self._data = bytearray([ERASED]) * self.size
        if self._path is not None and self._path.exists():
            raw = self._path.read_bytes()
            if len(raw) != self.size:
                raise FlashError(
                    f"flash image {self._path} has {len(raw)} bytes, expected {self.size}"
                )
            self._data[:] = raw
        self.erase_counts = [0] * sector_count
        self._budget: int | None = None

    # -- fault injection ------------------------------------------------------------------------
    def cut_power_after(self, byte_operations: int | None) -> None:
        """Let only ``byte_operations`` more bytes be programmed or erased, then raise
        FlashPowerLoss.

        ``None`` removes the limit.
        """
        self._budget = byte_operations

    def _spend(self, n: int) -> int:
        """How many of ``n`` byte operations may happen before the cut (all of them if no cut)."""
        if self._budget is None:
            return n
        allowed = min(n, self._budget)
        self._budget -= allowed
        return allowed

    def _power_lost(self, what: str) -> FlashPowerLoss:
        self._budget = None
        self._save()
        return FlashPowerLoss(f"power lost during {what}")

    # -- operations -----------------------------------------------------------------------------
    def _check_range(self, address: int, length: int) -> None:
        if address < 0 or length < 0 or address + length > self.size:
            raise FlashError(f"flash access {address:#x}+{length} outside 0…{self.size:#x}")

    def read(self, address: int, length: int) -> bytes:
        """``length`` bytes from ``address``."""
        self._check_range(address, length)
        return bytes(self._data[address : address + length])

    def erase_sector(self, sector: int) -> None:
        """Set every byte of ``sector`` to 0xFF."""
        if not 0 <= sector < self.sector_count:
            raise FlashError(f"sector {sector} does not exist (0…{self.sector_count - 1})")
        start = sector * self.sector_size
        n = self._spend(self.sector_size)
        self._data[start : start + n] = bytes([ERASED]) * n
        if n < self.sector_size:
            raise self._power_lost(f"erase of sector {sector}")
        self.erase_counts[sector] += 1
        self._save()

    def program(self, address: int, data: bytes) -> None:
        """Program ``data`` at ``address`` (bits can only go from 1 to 0)."""
        self._check_range(address, len(data))
        n = self._spend(len(data))
        buf = self._data
        for k in range(n):
            buf[address + k] &= data[k]
        if n < len(data):
            raise self._power_lost(f"programming {len(data)} bytes at {address:#x}")
        self._save()

    def _save(self) -> None:
        if self._path is not None:
            tmp = self._path.with_suffix(self._path.suffix + ".tmp")
            tmp.write_bytes(self._data)
            os.replace(tmp, self._path)


_HEADER = struct.Struct("<4sIII")  # magic, sequence, length, crc32
_MAGIC = b"DHNV"


class FlashRecordStore:
    """One atomically replaced record in two banks (``bank_a``, ``bank_b``: tuples of sector
    numbers)."""

    def __init__(
        self, flash: EmulatedFlash, bank_a: tuple[int, ...], bank_b: tuple[int, ...], name: str
    ) -> None:
        if set(bank_a) & set(bank_b):
            raise ValueError("the two banks of a record store must not share sectors")
        for bank in (bank_a, bank_b):
            if list(bank) != list(range(bank[0], bank[0] + len(bank))):
                raise ValueError(f"bank {bank} must be consecutive sectors")
        self.flash = flash
        self.banks = (bank_a, bank_b)
        self.name = name
        self.capacity = len(bank_a) * flash.sector_size - _HEADER.size
        if self.capacity != len(bank_b) * flash.sector_size - _HEADER.size:
            raise ValueError("the two banks must have the same size")

    def _bank_address(self, bank: int) -> int:
        return self.banks[bank][0] * self.flash.sector_size

    def _read_bank(self, bank: int) -> tuple[int, bytes] | None:
        base = self._bank_address(bank)
        magic, seq, length, crc = _HEADER.unpack(self.flash.read(base, _HEADER.size))
        if magic != _MAGIC or length > self.capacity:
            return None
        payload = self.flash.read(base + _HEADER.size, length)
        if zlib.crc32(payload) != crc:
            log.warning("%s: bank %s has a bad CRC; ignored", self.name, "AB"[bank])
            return None
        return seq, payload

    def _newest(self) -> tuple[int, int, bytes] | None:
        best: tuple[int, int, bytes] | None = None
        for bank in (0, 1):
            got = self._read_bank(bank)
            if got is not None and (best is None or got[0] > best[1]):
                best = (bank, got[0], got[1])
        return best

    def load(self) -> bytes | None:
        """The newest valid record, or None if neither bank holds one."""
        newest = self._newest()
        return None if newest is None else newest[2]

    @property
    def sequence(self) -> int:
        """Sequence number of the newest valid record (0 if none)."""
        newest = self._newest()
        return 0 if newest is None else newest[1]

    @property
    def active_sector(self) -> int:
        """First sector of the bank holding the newest valid record (bank A's if none)."""
        newest = self._newest()
        return self.banks[0 if newest is None else newest[0]][0]

    def commit(self, payload: bytes) -> int:
        """Replace the record with ``payload``; returns the new sequence number.

        Raises :class:`FlashPowerLoss` (from the flash) if the supply is cut meanwhile; the old
        record then stays the valid one.
        """
        if len(payload) > self.capacity:
            raise FlashError(
                f"{self.name}: record of {len(payload)} bytes exceeds the bank's {self.capacity}"
            )
        newest = self._newest()
        target = 0 if newest is None else 1 - newest[0]
        seq = 1 if newest is None else newest[1] + 1
        for sector in self.banks[target]:
            self.flash.erase_sector(sector)
        base = self._bank_address(target)
        self.flash.program(base + _HEADER.size, payload)
        header = _HEADER.pack(_MAGIC, seq, len(payload), zlib.crc32(payload))
        self.flash.program(base + 4, header[4:])
        self.flash.program(base, header[:4])
        return seq

    def erase(self) -> None:
        """Erase both banks (the record is gone)."""
        for bank in self.banks:
            for sector in bank:
                self.flash.erase_sector(sector)
