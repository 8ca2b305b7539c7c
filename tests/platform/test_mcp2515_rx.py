"""MCP2515 model: acceptance filters and masks, data-byte filtering, rollover, FILHIT, overflow
(DS §4, Figure 4-3), and the loopback frame timing the bit rate implies."""

import pytest

from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.timing import frame_bits
from firmware_sim.peripherals import Mcp2515
from firmware_sim.peripherals.mcp2515 import Eflg, Int, Reg
from firmware_sim.runtime import VirtualClock
from tests.platform.spi_helpers import Spi, decode_ext_id, decode_std

CONFIG, LOOPBACK = 0b100, 0b010
RXB0CTRL, RXB1CTRL = 0x60, 0x70


def std_filter(can_id: int, data: int = 0) -> list[int]:
    """SIDH, SIDL, EID8, EID0 of a standard-frame filter (EXIDE = 0)."""
    return [can_id >> 3, (can_id & 7) << 5, data >> 8, data & 0xFF]


def ext_filter(can_id: int) -> list[int]:
    return [
        can_id >> 21,
        ((can_id >> 18) & 7) << 5 | 0x08 | (can_id >> 16) & 3,
        (can_id >> 8) & 0xFF,
        can_id & 0xFF,
    ]


def mask(sid_mask: int, eid_mask: int = 0) -> list[int]:
    """A mask with SID bits ``sid_mask`` (11 bits) and EID bits ``eid_mask`` (18 bits)."""
    return [
        sid_mask >> 3,
        (sid_mask & 7) << 5 | (eid_mask >> 16) & 3,
        (eid_mask >> 8) & 0xFF,
        eid_mask & 0xFF,
    ]


class Bench:
    """One chip in loopback at 1 Mbit/s (16 MHz): send a frame through its own filters."""

    def __init__(self) -> None:
        self.clock = VirtualClock()
        self.chip = Mcp2515(self.clock)
        self.spi = Spi(self.chip)
        self.spi.set_bit_timing(0x00, 0xD0, 0x82)

    def start(self) -> None:
        self.spi.mode(LOOPBACK)

    def send(self, frame: CanFrame) -> None:
        if frame.is_extended:
            self.spi.load_ext(0, frame.arbitration_id, frame.data)
        else:
            self.spi.load_std(
                0, frame.arbitration_id, frame.data, rtr=frame.is_remote, dlc=frame.wire_dlc
            )
        self.spi.rts(0b001)
        self.clock.advance(0.0005)

    def flags(self) -> int:
        return self.spi.read1(Reg.CANINTF)


def test_standard_id_filter_and_mask() -> None:
    b = Bench()
    b.spi.write(0x00, *std_filter(0x120), *std_filter(0x345))  # RXF0, RXF1
    b.spi.write(0x20, *mask(0x7F0))  # RXM0: low nibble don't-care
    b.spi.write(0x24, *mask(0x7FF, 0x3FFFF))  # RXM1: everything must match
    b.spi.write(0x08, *std_filter(0x7FF))  # RXF2 .. RXF5 all unmatchable for our ids
    b.spi.write(0x10, *std_filter(0x7FF), *std_filter(0x7FF), *std_filter(0x7FF))
    b.start()
    for can_id, accepted, hit in ((0x12F, True, 0), (0x130, False, None), (0x34A, True, 1)):
        b.send(CanFrame(can_id, b"\x00\x00"))
        if accepted:
            assert b.flags() & Int.RX0, hex(can_id)
            assert b.spi.read1(RXB0CTRL) & 0x01 == hit  # FILHIT0
            assert decode_std(b.spi.read_rx(0))[0] == can_id
        else:
            assert not b.flags() & (Int.RX0 | Int.RX1), hex(can_id)


def test_standard_filters_reject_extended_frames_and_vice_versa() -> None:
    b = Bench()
    b.spi.write(0x00, *std_filter(0x100), *ext_filter(0x100 << 18))
    b.spi.write(0x20, *mask(0x7FF))  # the 11 SID bits only
    b.spi.write(0x24, *mask(0x7FF, 0x3FFFF))
    for base in (0x08, 0x10, 0x14, 0x18):
        b.spi.write(base, *std_filter(0x7FF))
    b.start()
    b.send(CanFrame(0x100 << 18 | 0x1234, b"", is_extended=True))  # same SID bits, extended
    assert b.spi.read1(RXB0CTRL) & 1 == 1  # only RXF1 (EXIDE = 1) accepts it
    assert decode_ext_id(b.spi.read_rx(0)) == 0x100 << 18 | 0x1234
    b.send(CanFrame(0x100, b""))
    assert b.spi.read1(RXB0CTRL) & 1 == 0  # standard: RXF0


def test_extended_filter_compares_all_29_bits() -> None:
    b = Bench()
    b.spi.write(0x00, *ext_filter(0x1ABCDE0), *ext_filter(0x1ABCDE0))
    b.spi.write(0x20, *mask(0x7FF, 0x3FFF0))  # low nibble don't-care
    b.spi.write(0x24, *mask(0x7FF, 0x3FFFF))
    for base in (0x08, 0x10, 0x14, 0x18):
        b.spi.write(base, *ext_filter(0x1FFFFFFF))
    b.start()
    b.send(CanFrame(0x1ABCDEF, b"\x01", is_extended=True))
    assert b.flags() & Int.RX0
    b.spi.read_rx(0)
    b.send(CanFrame(0x1ABCDFF, b"\x01", is_extended=True))  # bit 4 differs
    assert not b.flags() & (Int.RX0 | Int.RX1)
    b.send(CanFrame(0x0ABCDEF, b"\x01", is_extended=True))  # bit 28 (SID10) differs
    assert not b.flags() & (Int.RX0 | Int.RX1)


def test_data_byte_filtering_of_standard_frames() -> None:
    # RXM = 00: for standard data frames the mask/filter EID15..0 bits are compared with data
    # bytes 0 and 1 (DS §4.5, DeviceNet-style filtering).
    b = Bench()
    b.spi.write(0x00, *std_filter(0x200, data=0xA55A), *std_filter(0x200, data=0xA55A))
    b.spi.write(0x20, *mask(0x7FF, 0xFF00))  # SID and data byte 0 only
    b.spi.write(0x24, *mask(0x7FF, 0x3FFFF))
    for base in (0x08, 0x10, 0x14, 0x18):
        b.spi.write(base, *std_filter(0x7FF))
    b.start()
    b.send(CanFrame(0x200, b"\xa5\x00\x01"))  # byte 0 matches, byte 1 is masked out
    assert b.flags() & Int.RX0
    b.spi.read_rx(0)
    b.send(CanFrame(0x200, b"\xa4\x5a"))  # byte 0 differs
    assert not b.flags() & Int.RX0
    # assumption: absent data bytes count as matching (Mcp2515Assumptions.missing_data_bytes_match)
    b.send(CanFrame(0x200, b""))
    assert b.flags() & Int.RX0


def test_rollover_from_rxb0_to_rxb1_reports_filhit_and_ignores_rxb1_filters() -> None:
    b = Bench()
    b.spi.write(0x00, *std_filter(0x010), *std_filter(0x020))
    b.spi.write(0x20, *mask(0x7FF))
    b.spi.write(0x24, *mask(0x7FF))
    for base in (0x08, 0x10, 0x14, 0x18):
        b.spi.write(base, *std_filter(0x7FF))  # RXB1's own filters accept nothing we send
    b.spi.write(RXB0CTRL, 0x04)  # BUKT
    assert b.spi.read1(RXB0CTRL) & 0x06 == 0x06  # BUKT1 mirrors BUKT
    b.start()
    b.send(CanFrame(0x010, b"\x01"))
    b.send(CanFrame(0x020, b"\x02"))  # RXB0 full: rolls over
    assert b.flags() & (Int.RX0 | Int.RX1) == Int.RX0 | Int.RX1
    assert b.spi.read1(RXB1CTRL) & 0x07 == 0b001  # FILHIT: RXF1 (only reachable by rollover)
    assert b.spi.rx_status() & 0x07 == 0b000  # RX STATUS describes RXB0 while both are full
    b.spi.read_rx(0)
    assert b.spi.rx_status() & 0x07 == 0b111  # "RXF1, rolled over into RXB1"
    assert decode_std(b.spi.read_rx(1)) == (0x020, b"\x02")


def test_overflow_flags_and_error_interrupt() -> None:
    b = Bench()
    b.spi.write(RXB0CTRL, 0x60)  # accept all, no rollover
    b.spi.write(RXB1CTRL, 0x60)
    b.spi.write(Reg.CANINTE, Int.ERR)
    b.start()
    b.send(CanFrame(0x001, b"\x01"))
    b.send(CanFrame(0x002, b"\x02"))  # RXB0 full and BUKT = 0: lost, RX0OVR (RXB1 not tried)
    assert b.spi.read1(Reg.EFLG) & Eflg.RX0OVR
    assert not b.flags() & Int.RX1
    assert b.chip.int_asserted and b.flags() & Int.ERR
    assert decode_std(b.spi.read_rx(0)) == (0x001, b"\x01")  # the old frame is kept
    b.spi.modify(Reg.EFLG, 0xC0, 0)  # the MCU clears the overflow flag
    assert b.spi.read1(Reg.EFLG) == 0
    # both buffers full with rollover: RX1OVR
    b.spi.modify(RXB0CTRL, 0x04, 0x04)
    for can_id in (0x003, 0x004, 0x005):
        b.send(CanFrame(can_id, b""))
    assert b.spi.read1(Reg.EFLG) & Eflg.RX1OVR


def test_rxb1_filters_report_their_number() -> None:
    b = Bench()
    b.spi.write(0x00, *std_filter(0x7FF), *std_filter(0x7FF))
    b.spi.write(0x08, *std_filter(0x300))  # RXF2
    b.spi.write(0x10, *std_filter(0x301), *std_filter(0x302), *std_filter(0x303))  # RXF3..5
    b.spi.write(0x20, *mask(0x7FF))
    b.spi.write(0x24, *mask(0x7FF))
    b.start()
    for can_id, hit in ((0x300, 2), (0x301, 3), (0x302, 4), (0x303, 5)):
        b.send(CanFrame(can_id, b""))
        assert b.flags() & Int.RX1
        assert b.spi.read1(RXB1CTRL) & 0x07 == hit
        assert b.spi.rx_status() & 0x07 == hit
        b.spi.read_rx(1)


def test_remote_frames_set_rxrtr_srr_and_rx_status_type() -> None:
    b = Bench()
    b.spi.write(RXB0CTRL, 0x60)
    b.start()
    b.send(CanFrame(0x123, is_remote=True, dlc=4))
    raw = b.spi.read(0x61, 5)
    assert raw[1] & 0x10  # SIDL.SRR for a standard remote frame
    assert raw[4] & 0x0F == 4
    assert b.spi.read1(RXB0CTRL) & 0x08  # RXRTR
    assert (b.spi.rx_status() >> 3) & 0b11 == 0b01  # standard remote


@pytest.mark.parametrize(
    ("cnf", "bit_s"),
    [((0x03, 0xF0, 0x86), 8e-6), ((0x00, 0xF0, 0x86), 2e-6), ((0x00, 0xD0, 0x82), 1e-6)],
)
def test_loopback_frame_arrives_after_its_duration(cnf: tuple[int, int, int], bit_s: float) -> None:
    clock = VirtualClock()
    chip = Mcp2515(clock)  # attached to no bus: loopback works on its own
    spi = Spi(chip)
    spi.set_bit_timing(*cnf)
    spi.write(RXB0CTRL, 0x60)
    spi.mode(LOOPBACK)
    frame = CanFrame(0x123, bytes(range(8)))
    bits = frame_bits(frame)  # exact: 111 nominal + stuff bits
    assert 111 <= bits <= 135
    spi.load_std(0, 0x123, bytes(range(8)))
    spi.rts(1)
    eof = (bits - 3) * bit_s  # the frame is valid at the end of EOF (before intermission)
    clock.advance(eof - 1e-9)
    assert not spi.read1(Reg.CANINTF) & Int.RX0
    clock.advance(2e-9)
    assert spi.read1(Reg.CANINTF) & (Int.RX0 | Int.TX0) == Int.RX0 | Int.TX0
    assert decode_std(spi.read_rx(0)) == (0x123, bytes(range(8)))


@pytest.mark.parametrize(
    ("priorities", "order"),
    [((0, 0, 0), (2, 1, 0)), ((3, 0, 1), (0, 2, 1)), ((1, 1, 2), (2, 1, 0))],
)
def test_one_rts_for_several_buffers_sends_by_txp_then_higher_buffer_in_loopback(
    priorities: tuple[int, int, int], order: tuple[int, int, int]
) -> None:
    """DS §3.2: among the buffers one RTS instruction requests, the highest TXP goes first, on a
    tie the higher buffer number (as in Normal mode), not the lowest buffer at once."""
    b = Bench()
    b.spi.write(RXB0CTRL, 0x60)  # receive anything
    b.spi.write(RXB1CTRL, 0x60)
    b.start()
    for n, txp in enumerate(priorities):
        b.spi.load_std(n, 0x100 + n, bytes([n]))
        b.spi.write(0x30 + 0x10 * n, txp)  # TXBnCTRL.TXP
    b.spi.rts(0b111)
    seen = []
    for _ in range(3):
        before = b.spi.read1(Reg.CANINTF)
        while b.spi.read1(Reg.CANINTF) == before:
            b.clock.advance(1e-6)
        flags = b.spi.read1(Reg.CANINTF)
        sent = [n for n, bit in enumerate((Int.TX0, Int.TX1, Int.TX2)) if flags & bit]
        new = [n for n in sent if n not in seen]
        assert len(new) == 1
        seen.append(new[0])
        rx = 0 if flags & Int.RX0 else 1
        assert decode_std(b.spi.read_rx(rx)) == (0x100 + new[0], bytes([new[0]]))
        b.spi.write(Reg.CANINTF, flags & ~(Int.RX0 | Int.RX1))  # keep the TX flags, free the RX
    assert tuple(seen) == order
