"""Bit timing from CNF1–CNF3 (DS §5) for 8 and 16 MHz crystals, the driver's CNF choice, and frame
timing helpers checked against independent implementations (hypothesis)."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.timing import (
    count_stuff_bits,
    crc15,
    frame_bit_stream,
    frame_bits,
    nominal_frame_bits,
    worst_case_frame_bits,
)
from firmware_sim.firmware.drivers import (
    BitTimingError,
    Mcp2515Driver,
    OperatingMode,
    compute_bit_timing,
)
from firmware_sim.peripherals import Mcp2515
from firmware_sim.peripherals.mcp2515 import Mcp2515BitTiming
from firmware_sim.runtime import VirtualClock
from tests.platform.spi_helpers import Spi

# (oscillator, bit rate, CNF1, CNF2, CNF3, TQ per bit, sample point) — reference §4.2 tables
TABLE = [
    (8_000_000, 125_000, 0x01, 0xB1, 0x85, 16, 0.625),
    (8_000_000, 125_000, 0x81, 0xE5, 0x83, 16, 0.75),
    (8_000_000, 250_000, 0x00, 0xB1, 0x85, 16, 0.625),
    (8_000_000, 250_000, 0x80, 0xE5, 0x83, 16, 0.75),
    (8_000_000, 500_000, 0x00, 0x90, 0x82, 8, 0.625),
    (8_000_000, 500_000, 0x00, 0xD1, 0x81, 8, 0.75),
    (8_000_000, 1_000_000, 0x00, 0x80, 0x80, 4, 0.75),
    (16_000_000, 125_000, 0x03, 0xF0, 0x86, 16, 0.5625),
    (16_000_000, 125_000, 0x43, 0xE5, 0x83, 16, 0.75),
    (16_000_000, 250_000, 0x41, 0xF1, 0x85, 16, 0.625),
    (16_000_000, 250_000, 0x41, 0xE5, 0x83, 16, 0.75),
    (16_000_000, 500_000, 0x00, 0xF0, 0x86, 16, 0.5625),
    (16_000_000, 500_000, 0x40, 0xE5, 0x83, 16, 0.75),
    (16_000_000, 1_000_000, 0x00, 0xD0, 0x82, 8, 0.625),
    (16_000_000, 1_000_000, 0x00, 0xCA, 0x81, 8, 0.75),
]


@pytest.mark.parametrize(("osc", "rate", "cnf1", "cnf2", "cnf3", "tq", "sp"), TABLE)
def test_cnf_values_give_the_table_bit_rates(
    osc: int, rate: int, cnf1: int, cnf2: int, cnf3: int, tq: int, sp: float
) -> None:
    bt = Mcp2515BitTiming.from_registers(cnf1, cnf2, cnf3, osc)
    assert bt.bitrate == rate
    assert bt.tq_per_bit == tq
    assert bt.sample_point == pytest.approx(sp)
    assert bt.bit_time_ns == 1_000_000_000 // rate
    # the 8 MHz / 1 Mbit/s entries need 4 TQ: below the chip's legal minimum (PS2 = 1 < 2)
    assert bool(bt.violations()) == (osc == 8_000_000 and rate == 1_000_000)


def test_the_chip_times_frames_from_what_firmware_wrote() -> None:
    chip = Mcp2515(VirtualClock(), oscillator_hz=8_000_000)
    spi = Spi(chip)
    spi.set_bit_timing(0x01, 0xB1, 0x85)  # 8 MHz, 125 kbit/s
    assert chip.can_bit_time_ns() == 8_000
    spi.set_bit_timing(0x00, 0x90, 0x82)  # 500 kbit/s
    assert chip.can_bit_time_ns() == 2_000


@pytest.mark.parametrize("osc", [8_000_000, 16_000_000])
@pytest.mark.parametrize("rate", [125_000, 250_000, 500_000, 1_000_000])
def test_driver_chooses_legal_cnf_values(osc: int, rate: int) -> None:
    if osc == 8_000_000 and rate == 1_000_000:
        with pytest.raises(BitTimingError, match="1000000 bit/s"):
            compute_bit_timing(rate, osc)
        return
    choice = compute_bit_timing(rate, osc)
    assert choice.bitrate == rate
    assert choice.sample_point == pytest.approx(0.75, abs=0.07)
    decoded = Mcp2515BitTiming.from_registers(choice.cnf1, choice.cnf2, choice.cnf3, osc)
    assert decoded.bitrate == rate
    assert decoded.violations() == []
    # and the driver writes them through SPI, reads them back and the chip agrees
    chip = Mcp2515(VirtualClock(), oscillator_hz=osc)
    driver = Mcp2515Driver(chip)
    driver.configure(rate, oscillator_hz=osc, mode=OperatingMode.LOOPBACK)
    assert chip.bit_timing.bitrate == rate
    assert driver.current_mode() is OperatingMode.LOOPBACK


def test_driver_accepts_an_explicit_vendor_table_entry() -> None:
    chip = Mcp2515(VirtualClock(), oscillator_hz=8_000_000)
    Mcp2515Driver(chip).configure(1_000_000, oscillator_hz=8_000_000, cnf=(0x00, 0x80, 0x80))
    assert chip.bit_timing.bitrate == 1_000_000
    assert chip.bit_timing.violations()


def test_bus_load_formula_matches_the_protocol_budget() -> None:
    # protocol.can.busload keeps its own copy of the formula for the bus-load budget: the two must
    # agree (reference §7.2), and the exact count of any frame must lie between them
    from protocol.can import busload

    for n in range(9):
        for ext in (False, True):
            assert busload.frame_bits(n, worst_case=True, extended=ext) == worst_case_frame_bits(
                n, extended=ext
            )
            assert busload.frame_bits(n, worst_case=False, extended=ext) == nominal_frame_bits(
                n, extended=ext
            )


# ---- independent reference implementations --------------------------------------------------


def _bits(value: int, nbits: int) -> list[int]:
    return [(value >> i) & 1 for i in range(nbits - 1, -1, -1)]


def _crc15_bitwise(bits: list[int]) -> int:
    crc = 0
    for b in bits:
        nxt = b ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if nxt:
            crc ^= 0x4599
    return crc


def _stuff_naive(bits: list[int]) -> list[int]:
    out: list[int] = []
    run_bit, run = -1, 0
    for b in bits:
        out.append(b)
        run = run + 1 if b == run_bit else 1
        run_bit = b
        if run == 5:
            out.append(1 - b)
            run_bit, run = 1 - b, 1
    return out


frames = st.builds(
    lambda ext, ident, data, rtr: CanFrame(
        ident & (0x1FFFFFFF if ext else 0x7FF), b"" if rtr else data, ext, rtr
    ),
    st.booleans(),
    st.integers(0, 0x1FFFFFFF),
    st.binary(max_size=8),
    st.booleans(),
)


@settings(max_examples=300, deadline=None)
@given(frames)
def test_exact_stuffing_matches_a_bit_by_bit_reference(frame: CanFrame) -> None:
    value, nbits = frame_bit_stream(frame)
    bits = _bits(value, nbits)
    crc = _crc15_bitwise(bits)
    assert crc15(value, nbits) == crc
    stream = bits + _bits(crc, 15)
    stuffed = _stuff_naive(stream)
    assert count_stuff_bits(value << 15 | crc, nbits + 15) == len(stuffed) - len(stream)
    assert frame_bits(frame) == len(stuffed) + 13
    # the stuffed stream never holds six equal bits in a row (else receivers flag a stuff error)
    text = "".join(map(str, stuffed))
    assert "000000" not in text and "111111" not in text


def test_crc15_check_value() -> None:
    assert crc15(int.from_bytes(b"123456789", "big"), 72) == 0x059E  # CRC-15/CAN check value
