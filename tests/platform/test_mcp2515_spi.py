"""MCP2515 model: SPI instructions, register map, reset values, modes, INT pin (DS §7, §10–12)."""

import logging

import pytest

from firmware_sim.peripherals import Mcp2515
from firmware_sim.peripherals.mcp2515 import Int, Mode, Reg
from firmware_sim.runtime import VirtualClock
from tests.platform.spi_helpers import Spi, decode_std

CONFIG, NORMAL, SLEEP, LOOPBACK, LISTEN = 0b100, 0b000, 0b001, 0b010, 0b011


@pytest.fixture
def chip() -> Mcp2515:
    return Mcp2515(VirtualClock(), oscillator_hz=16_000_000, name="u1")


@pytest.fixture
def spi(chip: Mcp2515) -> Spi:
    return Spi(chip)


def advance(chip: Mcp2515, seconds: float) -> None:
    clock = chip.clock
    assert isinstance(clock, VirtualClock)
    clock.advance(seconds)


def loopback(spi: Spi) -> None:
    spi.set_bit_timing(0x00, 0xD0, 0x82)  # 16 MHz, 1 Mbit/s (autowp table)
    spi.write(0x60, 0x60)  # RXB0: accept all
    spi.write(0x70, 0x60)
    spi.mode(LOOPBACK)


def test_reset_values_and_mirrors(spi: Spi) -> None:
    # DS rev J: CANSTAT = 0x80 (Configuration), CANCTRL = 0x87, mirrored at every 0x?E / 0x?F
    regs = spi.read(0x00, 0x80)
    for high in range(8):
        assert regs[high << 4 | 0x0E] == 0x80
        assert regs[high << 4 | 0x0F] == 0x87
    assert regs[0x1C] == 0 and regs[0x1D] == 0  # TEC, REC
    assert regs[0x2B] == 0 and regs[0x2C] == 0 and regs[0x2D] == 0  # CANINTE/F, EFLG
    assert regs[0x30] == regs[0x40] == regs[0x50] == 0  # TXBnCTRL
    assert regs[0x60] == regs[0x70] == 0  # RXBnCTRL


def test_read_auto_increments_through_a_buffer_into_canstat_canctrl(spi: Spi) -> None:
    # reading RXB0D6..D7 runs on into the CANSTAT/CANCTRL mirrors at 0x6E/0x6F and then RXB1CTRL
    out = spi.read(0x6C, 5)
    assert out[2:4] == bytes([0x80, 0x87])
    assert out[4] == 0x00


def test_write_is_sequential_and_skips_read_only_registers(spi: Spi) -> None:
    spi.write(0x31, 0x12, 0x34, 0x56, 0x78, 0x08)  # TXB0SIDH..DLC
    assert spi.read(0x31, 5) == bytes([0x12, 0x34 & 0xEB, 0x56, 0x78, 0x08])
    spi.write(Reg.TEC, 0x55)  # read-only
    assert spi.read1(Reg.TEC) == 0
    spi.write(0x0E, 0x00)  # CANSTAT is read-only
    assert spi.read1(0x0E) == 0x80


def test_a_write_any_canctrl_mirror_reaches_the_one_register(spi: Spi) -> None:
    spi.write(0x5F, 0x80 | 0x08)  # CANCTRL via its 0x5F mirror: Configuration + OSM
    assert spi.read1(0x0F) == 0x88
    assert spi.read1(0x2F) == 0x88


def test_bit_modify_masks_only_on_bit_modifiable_registers(spi: Spi) -> None:
    spi.write(Reg.CANINTE, 0xF0)
    spi.modify(Reg.CANINTE, 0x0F, 0x05)
    assert spi.read1(Reg.CANINTE) == 0xF5
    # TXB0SIDH is not bit-modifiable: the mask is forced to 0xFF (DS §12.10)
    spi.write(0x31, 0xF0)
    spi.modify(0x31, 0x01, 0xAA)
    assert spi.read1(0x31) == 0xAA


def test_incomplete_instructions_change_nothing(chip: Mcp2515, spi: Spi) -> None:
    chip.transfer(bytes([0x02, Reg.CANINTE]))  # WRITE without data
    chip.transfer(bytes([0x05, Reg.CANINTE, 0xFF]))  # BIT MODIFY without data byte
    assert spi.read1(Reg.CANINTE) == 0
    assert chip.transfer(b"") == b""


def test_configuration_only_registers_ignore_writes_in_other_modes(
    spi: Spi, caplog: pytest.LogCaptureFixture
) -> None:
    spi.set_bit_timing(0x03, 0xF0, 0x86)
    spi.write(0x00, 0x24, 0x60)  # RXF0
    spi.write(0x20, 0xFF, 0xE0)  # RXM0
    spi.mode(NORMAL)
    assert spi.opmod() == NORMAL
    with caplog.at_level(logging.WARNING):
        spi.write(0x2A, 0x00)  # CNF1
        spi.write(0x00, 0x00)  # RXF0SIDH
        spi.write(0x20, 0x00)  # RXM0SIDH
        spi.write(0x0D, 0x07)  # TXRTSCTRL
    assert spi.read(0x28, 3) == bytes([0x86, 0xF0, 0x03])
    assert spi.read1(0x00) == 0x24
    assert spi.read1(0x20) == 0xFF
    assert spi.read1(0x0D) & 0x07 == 0
    assert "only in Configuration mode" in caplog.text
    spi.mode(CONFIG)
    spi.write(0x2A, 0x00)
    assert spi.read1(0x2A) == 0x00


def test_mode_requests_and_invalid_reqop(spi: Spi, caplog: pytest.LogCaptureFixture) -> None:
    for mode in (NORMAL, LISTEN, LOOPBACK, CONFIG):
        spi.mode(mode)
        assert spi.opmod() == mode
    with caplog.at_level(logging.WARNING):
        spi.mode(0b110)
    assert spi.opmod() == CONFIG
    assert "not a valid mode" in caplog.text


def test_reset_instruction_restores_defaults(spi: Spi) -> None:
    spi.write(Reg.CANINTE, 0xFF)
    spi.mode(NORMAL)
    spi.reset()
    assert spi.read1(Reg.CANINTE) == 0
    assert spi.opmod() == CONFIG
    assert spi.read1(0x0F) == 0x87


def test_read_status_and_rx_status_bits(chip: Mcp2515, spi: Spi) -> None:
    loopback(spi)
    spi.modify(0x60, 0x04, 0x04)  # BUKT: the second frame rolls over into RXB1
    spi.load_std(0, 0x123, b"\x01")
    spi.load_ext(1, 0x1ABCDEF, b"\x02")
    spi.mode(CONFIG)  # hold them while we look at TXREQ
    spi.rts(0b011)
    assert spi.status() == 0x04 | 0x10  # TXREQ0, TXREQ1
    spi.mode(LOOPBACK)
    advance(chip, 0.01)
    st = spi.status()
    assert st & 0x03 == 0x03  # RX0IF, RX1IF
    assert st & (0x08 | 0x20) == 0x08 | 0x20  # TX0IF, TX1IF
    assert st & (0x04 | 0x10) == 0
    # RX STATUS reports RXB0 while both hold a frame: first sent was TXB1 (higher buffer number)
    rxs = spi.rx_status()
    assert rxs >> 6 == 0b11
    assert (rxs >> 3) & 0b11 == 0b10  # extended data frame in RXB0
    spi.read_rx(0)
    rxs = spi.rx_status()
    assert rxs >> 6 == 0b10 and (rxs >> 3) & 0b11 == 0b00  # standard data frame left in RXB1
    assert rxs & 0b111 == 0b110  # RXF0 rolled over into RXB1 (filters off: RXF0 reported)


def test_read_rx_buffer_clears_only_its_flag_at_chip_select_high(chip: Mcp2515, spi: Spi) -> None:
    loopback(spi)
    spi.modify(0x60, 0x04, 0x04)  # BUKT: let the second frame roll over
    spi.load_std(0, 0x100, b"\xaa\xbb")
    spi.rts(0b001)
    advance(chip, 0.001)
    spi.load_std(0, 0x101, b"\xcc")
    spi.rts(0b001)
    advance(chip, 0.001)
    assert spi.read1(Reg.CANINTF) & 0x03 == 0x03
    # READ RX BUFFER 0x92 starts at RXB0D0
    assert chip.transfer(bytes([0x92, 0, 0]))[1:] == b"\xaa\xbb"
    assert spi.read1(Reg.CANINTF) & 0x03 == 0x02  # RX0IF cleared, RX1IF kept
    assert decode_std(spi.read_rx(1)) == (0x101, b"\xcc")
    assert spi.read1(Reg.CANINTF) & 0x03 == 0


def test_load_tx_buffer_variants_point_at_sidh_or_d0(chip: Mcp2515, spi: Spi) -> None:
    chip.transfer(bytes([0x42, 0x24, 0x60, 0, 0, 2, 9, 9]))  # TXB1 from SIDH
    chip.transfer(bytes([0x43, 0x11, 0x22]))  # TXB1 from D0
    assert spi.read(0x41, 7) == bytes([0x24, 0x60, 0, 0, 2, 0x11, 0x22])
    chip.transfer(bytes([0x45, 0x77]))
    assert spi.read1(0x56) == 0x77


def test_undefined_and_unmodelled_accesses_warn_once(
    chip: Mcp2515, spi: Spi, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.WARNING):
        chip.transfer(bytes([0x47, 1, 2]))
        chip.transfer(bytes([0x47, 1, 2]))
        chip.transfer(bytes([0xFE, 0]))
        chip.transfer(bytes([0x80]))
        spi.read(0xFF, 1)
    text = caplog.text
    assert text.count("undefined") == 1
    assert "unknown SPI instruction 0xFE" in text
    assert "RTS with no buffer" in text
    assert "beyond the map" in text


def test_int_pin_follows_caninte_and_canintf_and_icod(chip: Mcp2515, spi: Spi) -> None:
    edges: list[bool] = []
    chip.on_int(edges.append)
    spi.write(Reg.CANINTF, Int.RX1 | Int.TX0)  # the MCU may set flags itself (DS §7)
    assert not chip.int_asserted  # not enabled
    spi.write(Reg.CANINTE, Int.RX1)
    assert chip.int_asserted
    assert (spi.read1(0x0E) >> 1) & 7 == 0b111  # ICOD RXB1
    spi.modify(Reg.CANINTE, Int.TX0, Int.TX0)
    assert (spi.read1(0x0E) >> 1) & 7 == 0b011  # TXB0 ranks above RXB1
    spi.modify(Reg.CANINTF, Int.RX1 | Int.TX0, 0)
    assert not chip.int_asserted
    assert (spi.read1(0x0E) >> 1) & 7 == 0
    assert edges == [True, False]


def test_int_listener_never_runs_inside_a_transfer(chip: Mcp2515, spi: Spi) -> None:
    seen: list[int] = []

    def isr(asserted: bool) -> None:
        if asserted:  # an ISR that talks to the chip from the interrupt
            seen.append(spi.read1(Reg.CANINTF))
            spi.modify(Reg.CANINTF, 0xFF, 0)

    chip.on_int(isr)
    spi.write(Reg.CANINTE, 0xFF)
    spi.write(Reg.CANINTF, Int.ERR)
    assert seen == [Int.ERR]
    assert not chip.int_asserted


def test_tx_priority_order_txp_then_buffer_number(chip: Mcp2515, spi: Spi) -> None:
    loopback(spi)
    spi.mode(CONFIG)  # load all three, then release them together
    spi.write(0x60, 0x64)  # RXB0 accept all + rollover
    for n, can_id in enumerate((0x010, 0x020, 0x030)):
        spi.load_std(n, can_id)
    spi.modify(0x30, 0x03, 0x01)  # TXB0: TXP 1
    spi.modify(0x40, 0x03, 0x00)  # TXB1: TXP 0
    spi.modify(0x50, 0x03, 0x01)  # TXB2: TXP 1
    spi.rts(0b111)
    order: list[int] = []
    spi.mode(LOOPBACK)
    for _ in range(20):
        advance(chip, 0.00002)
        flags = spi.read1(Reg.CANINTF)
        for n in (0, 1):
            if flags & (1 << n):
                order.append(decode_std(spi.read_rx(n))[0])
    # TXP 1 first, ties broken by the higher buffer number: TXB2, TXB0, then TXB1 (TXP 0)
    assert order == [0x030, 0x010, 0x020]


def test_sleep_wakes_on_wakif_written_by_the_mcu_into_listen_only(chip: Mcp2515, spi: Spi) -> None:
    spi.mode(SLEEP)
    assert spi.opmod() == SLEEP
    spi.write(Reg.CANINTE, Int.WAK)
    spi.modify(Reg.CANINTF, Int.WAK, Int.WAK)
    assert chip.int_asserted
    advance(chip, 128 / 16e6 / 2)
    assert spi.opmod() == SLEEP  # oscillator start-up: 128 OSC1 cycles
    advance(chip, 128 / 16e6)
    assert spi.opmod() == LISTEN
    assert chip.mode is Mode.LISTEN_ONLY


def test_pins_txrts_and_rxbf(chip: Mcp2515, spi: Spi) -> None:
    loopback(spi)
    spi.mode(CONFIG)
    spi.write(0x0D, 0x01)  # TXRTSCTRL: TX0RTS pin requests TXB0
    spi.write(0x0C, 0x05)  # BFPCTRL: RX0BF enabled as buffer-full interrupt
    spi.load_std(0, 0x55, b"\x01")
    spi.mode(LOOPBACK)
    assert chip.rxbf_pin(0) is True
    assert chip.rxbf_pin(1) is None
    chip.set_txrts_pin(0, False)  # falling edge
    advance(chip, 0.001)
    assert spi.read1(Reg.CANINTF) & Int.RX0
    assert chip.rxbf_pin(0) is False
    spi.read_rx(0)
    assert chip.rxbf_pin(0) is True
