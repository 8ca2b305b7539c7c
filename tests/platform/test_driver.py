"""The board-side MCP2515 driver: SPI-only bring-up, FIFO order per priority, full buffers,
filters through the driver, the ISR, status, and a property test of the frame path."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.medium import CanMedium
from firmware_sim.firmware.drivers import (
    AcceptanceFilter,
    AcceptanceMask,
    ChipNotResponding,
    ErrorState,
    Mcp2515Driver,
    OperatingMode,
)
from firmware_sim.peripherals import Mcp2515
from firmware_sim.runtime import VirtualClock
from tests.platform.conftest import make_board


class CountingSpi:
    """Records every chip-select frame the driver issues (the driver talks only through this)."""

    def __init__(self, chip: Mcp2515) -> None:
        self.chip = chip
        self.frames: list[bytes] = []

    def transfer(self, data: bytes) -> bytes:
        self.frames.append(bytes(data))
        return self.chip.transfer(data)


def test_send_is_load_tx_buffer_then_a_separate_rts() -> None:
    clock = VirtualClock()
    chip = Mcp2515(clock)
    spi = CountingSpi(chip)
    driver = Mcp2515Driver(spi)
    driver.configure(500_000, mode=OperatingMode.LOOPBACK)
    spi.frames.clear()
    assert driver.send(CanFrame(0x123, b"\xab"))
    assert spi.frames == [bytes([0x44, 0x24, 0x60, 0, 0, 1, 0xAB]), bytes([0x84])]  # TXB2, RTS


def test_frames_of_one_priority_leave_in_order_and_higher_priority_overtakes() -> None:
    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=500_000)
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    babble = medium.faults.babble(0x000)  # hold the wire so everything queues first
    assert a.driver.send(CanFrame(0x300, b"\x01"))
    assert a.driver.send(CanFrame(0x200, b"\x02"))  # lower id, same priority: must still be 2nd
    assert a.driver.send(CanFrame(0x400, b"\x03"), priority=3)
    assert not a.driver.send(CanFrame(0x100, b"\x04"))  # every suitable buffer is busy
    assert a.driver.stats.tx_refused == 1
    babble.cancel()
    clock.advance(0.01)
    got = [f for f in iter(b.driver.receive, None) if f.arbitration_id != 0]
    assert [f.data for f in got] == [b"\x03", b"\x01", b"\x02"]
    assert a.driver.send(CanFrame(0x100, b"\x04"))  # free again (seen through READ STATUS)


def test_filters_and_masks_through_the_driver() -> None:
    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=500_000)
    sender = make_board(clock, "tx")
    finger = make_board(
        clock,
        "finger2",
        # RXF0-1 sit behind mask 0 (RXB0), RXF2-5 behind mask 1 (RXB1): DS §4.5
        filters=[
            AcceptanceFilter.standard(0x120),
            AcceptanceFilter.standard(0x120),
            AcceptanceFilter.extended(0x18DA0000),
        ],
        masks=[AcceptanceMask.standard(0x7F0), AcceptanceMask.extended(0x1FFF0000)],
    )
    medium.attach(sender.chip)
    medium.attach(finger.chip)
    for frame in (
        CanFrame(0x123, b"\x01"),  # matches RXF0 (low nibble masked)
        CanFrame(0x133, b"\x02"),  # no
        CanFrame(0x18DA00F1, b"\x03", is_extended=True),  # RXF2
        CanFrame(0x18DB00F1, b"\x04", is_extended=True),  # no
    ):
        sender.driver.send(frame)
        clock.advance(0.001)
    assert [f.data for f in iter(finger.driver.receive, None)] == [b"\x01", b"\x03"]


def test_isr_empties_both_buffers_and_counts_overflows() -> None:
    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=500_000)
    sender = make_board(clock, "tx")
    slow = make_board(clock, "slow", isr=False)  # firmware that does not take the interrupt
    medium.attach(sender.chip)
    medium.attach(slow.chip)
    for k in range(3):
        sender.driver.send(CanFrame(0x10, bytes([k])))
        clock.advance(0.0005)
    assert slow.chip.int_asserted
    slow.driver.service()
    assert not slow.chip.int_asserted
    assert [f.data for f in iter(lambda: slow.driver.receive(poll=False), None)] == [
        b"\x00",
        b"\x01",
    ]
    assert slow.driver.stats.rx_chip_overflows == 1  # the third frame found both buffers full
    assert slow.driver.status().rx_overflow is False  # the ISR cleared RXnOVR


def test_status_reports_the_error_state() -> None:
    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=500_000)
    lone = make_board(clock, "lone")
    medium.attach(lone.chip)
    assert lone.driver.status().state is ErrorState.ERROR_ACTIVE
    lone.driver.send(CanFrame(0x1))
    clock.advance(0.005)
    st_ = lone.driver.status()
    assert st_.tec >= 96 and st_.state in (ErrorState.ERROR_WARNING, ErrorState.ERROR_PASSIVE)
    clock.advance(0.05)
    assert lone.driver.status().state is ErrorState.ERROR_PASSIVE
    assert lone.driver.last_status.state is ErrorState.ERROR_PASSIVE  # from the error interrupt


def test_a_missing_chip_is_reported() -> None:
    class FloatingMiso:
        def transfer(self, data: bytes) -> bytes:
            return b"\xff" * len(data)

    with pytest.raises(ChipNotResponding, match=r"is the chip there|Configuration mode"):
        Mcp2515Driver(FloatingMiso()).configure(500_000)


def test_bad_arguments() -> None:
    driver = Mcp2515Driver(Mcp2515(VirtualClock()))
    with pytest.raises(ValueError, match="six acceptance filters"):
        driver.configure(
            500_000, filters=[AcceptanceFilter.standard(1)] * 7, masks=[AcceptanceMask.standard()]
        )
    with pytest.raises(ValueError, match="at least one mask"):
        driver.configure(500_000, filters=[AcceptanceFilter.standard(1)])
    with pytest.raises(ValueError, match="priority"):
        driver.send(CanFrame(1), priority=4)


frame_strategy = st.builds(
    lambda ext, ident, data, rtr, dlc: CanFrame(
        ident & (0x1FFFFFFF if ext else 0x7FF),
        b"" if rtr else data,
        ext,
        rtr,
        dlc if rtr else None,
    ),
    st.booleans(),
    st.integers(0, 0x1FFFFFFF),
    st.binary(max_size=8),
    st.booleans(),
    st.integers(0, 8),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(frame_strategy, min_size=1, max_size=3))
def test_any_frame_survives_driver_chip_chip_driver(frames: list[CanFrame]) -> None:
    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=1_000_000)
    a = make_board(clock, "a", bitrate=1_000_000)
    b = make_board(clock, "b", bitrate=1_000_000)
    medium.attach(a.chip)
    medium.attach(b.chip)
    for frame in frames:
        assert a.driver.send(frame)
        clock.advance(0.0003)
    assert list(iter(b.driver.receive, None)) == frames


@pytest.mark.parametrize("tx_interrupts", [False, True])
def test_a_queued_burst_survives_bus_errors_with_no_buffer_loaded_while_pending(
    tx_interrupts: bool, caplog: pytest.LogCaptureFixture
) -> None:
    """A firmware TX queue of 20 frames fed through the three TX buffers, with CRC errors (error
    frames, MERR interrupts) in the middle: every frame arrives once, in order, and the driver
    never loads a buffer whose TXREQ is set (the chip would keep the old frame: one lost)."""
    clock = VirtualClock(seed=1)
    medium = CanMedium(clock, bitrate=500_000)
    a = make_board(clock, "a", tx_interrupts=tx_interrupts)
    b = make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    medium.faults.corrupt(lambda f: f.data[0] in (2, 7, 8), sender="a", count=3)
    queue = [CanFrame(0x120, bytes([k])) for k in range(20)]
    caplog.set_level("WARNING", logger="firmware_sim.peripherals.mcp2515")
    for _ in range(400):
        while queue and a.driver.send(queue[0]):
            queue.pop(0)
        clock.advance(0.0001)
    assert not queue
    got = [f.data[0] for f in iter(b.driver.receive, None)]
    assert got == list(range(20))
    assert not [r for r in caplog.records if "TXREQ" in r.getMessage()]
    assert a.driver.tx_pending() == 0
    assert a.driver.stats.tx_done == a.driver.stats.tx_queued == 20
