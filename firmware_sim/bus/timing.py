"""How many bits a classical CAN frame occupies on the wire, and so how long it lasts.

Frame layout (CAN 2.0, reference mcp2515-and-can.md §7.1), counted with the 3-bit intermission:

* standard data frame: 47 + 8n bits before stuffing; stuffing covers SOF … CRC, 34 + 8n bits;
* extended data frame: 67 + 8n bits; stuffed region 54 + 8n bits;
* a remote frame is a data frame with n = 0 whatever its DLC.

Worst-case stuffing adds ⌊(g + 8n − 1) / 4⌋ bits (g = 34 or 54): 55 + 10n (standard) and
80 + 10n (extended) bits in all (can-utils ``canframelen.h``, after Davis et al. 2007).

:func:`frame_bits` counts the *exact* number of stuff bits of a given frame: it builds the bit
stream SOF … data, appends the CRC-15 (polynomial 0x4599, initial value 0) and runs the bit-stuffing
rule over it (after five equal bits a complementary bit is inserted, and that stuff bit begins the
next run). This is what the modelled medium uses for each frame's duration. Both steps are table
driven (one table for the CRC, one for the stuffing state machine), so a frame costs about a dozen
table look-ups; results are cached because a robot hand's traffic repeats itself."""

from __future__ import annotations

from enum import Enum
from functools import lru_cache

from firmware_sim.bus.frame import MAX_DATA, CanFrame

IFS_BITS = 3
"""Intermission between frames."""
TAIL_BITS = 13
"""Bits after the stuffed region: CRC delimiter, ACK slot, ACK delimiter, 7 EOF, 3 intermission."""
EOF_TAIL_BITS = 10
"""EOF (7) + intermission (3): the part of a frame after a receiver may take it as valid."""
ERROR_FLAG_BITS = 6
ERROR_DELIMITER_BITS = 8
SUSPEND_TRANSMISSION_BITS = 8
"""Extra wait of an error-passive node after its own transmission (CAN 2.0 §8, "suspend")."""
BUS_OFF_RECOVERY_SEQUENCES = 128
"""Bus-off ends after 128 occurrences of 11 consecutive recessive bits (CAN 2.0 rule 10)."""
RECESSIVE_SEQUENCE_BITS = 11

CRC15_POLY = 0x4599


class Stuffing(Enum):
    """How :func:`frame_bits` counts stuff bits."""

    EXACT = "exact"
    """Count the stuff bits this particular frame gets (CRC included)."""
    WORST = "worst"
    """Assume the worst case for its length: ⌊(g + 8n − 1) / 4⌋."""
    NONE = "none"
    """No stuff bits (the lower bound)."""


def data_bytes_on_wire(frame: CanFrame) -> int:
    """Number of data bytes the frame transmits (0 for a remote frame)."""
    return 0 if frame.is_remote else min(len(frame.data), MAX_DATA)


def nominal_frame_bits(n_data: int, *, extended: bool) -> int:
    """Bits of a frame with ``n_data`` data bytes without any stuff bit, intermission included."""
    _check_n(n_data)
    return (67 if extended else 47) + 8 * n_data


def worst_case_frame_bits(n_data: int, *, extended: bool) -> int:
    """Bits of a frame with ``n_data`` data bytes with worst-case stuffing, intermission included.

    55 + 10n for a standard frame, 80 + 10n for an extended one (reference §7.1–7.2).
    """
    _check_n(n_data)
    g = 54 if extended else 34
    return nominal_frame_bits(n_data, extended=extended) + (g + 8 * n_data - 1) // 4


def _check_n(n_data: int) -> None:
    if not 0 <= n_data <= MAX_DATA:
        raise ValueError(f"a classical CAN frame has 0..8 data bytes, got {n_data}")


# ---- exact stuffing ------------------------------------------------------------------------------


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 7
        for _ in range(8):
            crc <<= 1
            if crc & 0x8000:
                crc ^= CRC15_POLY
        table.append(crc & 0x7FFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc15(value: int, nbits: int) -> int:
    """CAN CRC-15 of the ``nbits``-bit stream ``value`` (most significant bit first).

    With the register starting at 0, leading zero bits leave it at 0, so the stream is read as
    whole bytes from a zero-padded start: one table step per byte.
    """
    crc = 0
    table = _CRC_TABLE
    for shift in range(((nbits + 7) & ~7) - 8, -1, -8):
        crc = ((crc << 8) & 0x7FFF) ^ table[((crc >> 7) ^ (value >> shift)) & 0xFF]
    return crc


# Stuffing state: 2*(run-1) + last_bit for run 1..5 (a run of 5 is stuffed at once, so it never
# persists). _STUFF_TABLE[state][byte] = new_state << 4 | stuff_bits_inserted.
def _stuff_step(state: int, bit: int) -> tuple[int, int]:
    last, run = state & 1, (state >> 1) + 1
    run = run + 1 if bit == last else 1
    if run == 5:
        return 2 * 0 + (bit ^ 1), 1  # complementary stuff bit starts a run of 1
    return 2 * (run - 1) + bit, 0


def _stuff_table() -> tuple[tuple[int, ...], ...]:
    rows = []
    for state in range(8):  # runs 1..4 of either bit
        row = []
        for byte in range(256):
            s, stuffed = state, 0
            for i in range(7, -1, -1):
                s, k = _stuff_step(s, (byte >> i) & 1)
                stuffed += k
            row.append(s << 4 | stuffed)
        rows.append(tuple(row))
    return tuple(rows)


_STUFF_TABLE = _stuff_table()


def _lead_tables() -> tuple[tuple[int, ...], ...]:
    # _LEAD[k][chunk]: the k bits after a first bit 0 (SOF), from state "a run of one 0".
    out = []
    for k in range(8):
        row = []
        for chunk in range(1 << k):
            s, stuffed = 0, 0
            for i in range(k - 1, -1, -1):
                s, n = _stuff_step(s, (chunk >> i) & 1)
                stuffed += n
            row.append(s << 4 | stuffed)
        out.append(tuple(row))
    return tuple(out)


_LEAD = _lead_tables()


def count_stuff_bits(value: int, nbits: int) -> int:
    """Stuff bits the CAN rule inserts into the ``nbits``-bit stream ``value`` (MSB first)."""
    if nbits <= 0:
        return 0
    rest = nbits - 1
    lead = rest % 8
    if (value >> (nbits - 1)) & 1 == 0:  # starts with 0 (SOF): the leading bits in one look-up
        entry = _LEAD[lead][(value >> (rest - lead)) & ((1 << lead) - 1)]
        state, stuffed = entry >> 4, entry & 0xF
    else:
        state, stuffed = 1, 0
        for i in range(rest - 1, rest - 1 - lead, -1):
            state, k = _stuff_step(state, (value >> i) & 1)
            stuffed += k
    table = _STUFF_TABLE
    for shift in range(rest - lead - 8, -1, -8):
        entry = table[state][(value >> shift) & 0xFF]
        state = entry >> 4
        stuffed += entry & 0xF
    return stuffed


def frame_bit_stream(frame: CanFrame) -> tuple[int, int]:
    """The frame's bits from SOF to the end of its data field, as ``(value, nbits)``, MSB first."""
    ident = frame.arbitration_id
    rtr = 1 if frame.is_remote else 0
    dlc = frame.wire_dlc
    if frame.is_extended:
        # SOF, ID28..18, SRR=1, IDE=1, ID17..0, RTR, r1, r0, DLC
        v = ((ident >> 18) << 2 | 0b11) << 18 | (ident & 0x3FFFF)
        v = ((v << 1 | rtr) << 2) << 4 | dlc
        nbits = 1 + 11 + 2 + 18 + 1 + 2 + 4
    else:
        # SOF, ID10..0, RTR, IDE=0, r0, DLC
        v = ((ident << 1 | rtr) << 2) << 4 | dlc
        nbits = 1 + 11 + 1 + 2 + 4
    if not frame.is_remote and frame.data:
        v = v << (8 * len(frame.data)) | int.from_bytes(frame.data, "big")
        nbits += 8 * len(frame.data)
    return v, nbits


@lru_cache(maxsize=16384)
def _stuffed_region_bits(value: int, nbits: int) -> int:
    crc = crc15(value, nbits)
    stream = value << 15 | crc
    return nbits + 15 + count_stuff_bits(stream, nbits + 15)


def stuffed_region_bits(frame: CanFrame) -> int:
    """Bits from SOF to the end of the CRC sequence, stuff bits included (exact)."""
    value, nbits = frame_bit_stream(frame)
    return _stuffed_region_bits(value, nbits)


def frame_bits(frame: CanFrame, stuffing: Stuffing = Stuffing.EXACT) -> int:
    """Bits the frame occupies on the wire, intermission included.

    :param stuffing: exact count for this frame (default), worst case, or none.
    """
    if stuffing is Stuffing.EXACT:
        return stuffed_region_bits(frame) + TAIL_BITS
    n = data_bytes_on_wire(frame)
    if stuffing is Stuffing.WORST:
        return worst_case_frame_bits(n, extended=frame.is_extended)
    return nominal_frame_bits(n, extended=frame.is_extended)


def bit_time_ns(bitrate: float) -> int:
    """Nominal bit time in integer nanoseconds for ``bitrate`` bit/s (rounded)."""
    if bitrate <= 0:
        raise ValueError(f"bit rate must be positive, got {bitrate}")
    return round(1e9 / bitrate)


def frame_duration_s(frame: CanFrame, bitrate: float, stuffing: Stuffing = Stuffing.EXACT) -> float:
    """Seconds the frame occupies a bus at ``bitrate`` bit/s, intermission included."""
    return frame_bits(frame, stuffing) / bitrate


def bus_load(frames_per_s: float, bits_per_frame: float, bitrate: float) -> float:
    """Fraction of the bus a periodic stream takes: frames/s · bits / bitrate (reference §7.3)."""
    return frames_per_s * bits_per_frame / bitrate


def arbitration_key(frame: CanFrame) -> int:
    """A number that orders frames as bus arbitration does: the lower key wins.

    The arbitration field compared bit by bit, dominant (0) first: ID10…ID0, RTR (standard) or
    SRR (extended, recessive), IDE, then for extended frames ID17…ID0 and RTR (reference §7.4). So a
    lower id wins, a data frame beats a remote frame with the same id, and a standard frame beats
    an extended one with the same 11 base bits.
    """
    rtr = 1 if frame.is_remote else 0
    ident = frame.arbitration_id
    if frame.is_extended:
        return (ident >> 18) << 21 | 1 << 20 | 1 << 19 | (ident & 0x3FFFF) << 1 | rtr
    return (ident << 2 | rtr << 1) << 19
