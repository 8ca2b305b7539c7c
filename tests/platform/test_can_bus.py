"""The modelled CAN medium: arbitration, frame timing and bus load against the formulas, listeners,
listen-only, sleep wake-up, one-shot and abort on a real bus."""

import can
import pytest

from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.medium import CanMedium
from firmware_sim.bus.nodes import GatewayNode
from firmware_sim.bus.timing import (
    Stuffing,
    arbitration_key,
    frame_bits,
    nominal_frame_bits,
    worst_case_frame_bits,
)
from firmware_sim.firmware.drivers import OperatingMode
from firmware_sim.peripherals.mcp2515 import Int, TxCtrl
from firmware_sim.runtime import VirtualClock
from tests.platform.conftest import make_board
from tests.platform.spi_helpers import Spi


def test_simultaneous_senders_win_in_id_order_and_losers_see_mloa(
    clock: VirtualClock, medium: CanMedium
) -> None:
    boards = [make_board(clock, f"n{i}") for i in range(4)]
    for b in boards:
        medium.attach(b.chip)
    seen: list[can.Message] = []
    medium.add_listener(seen.append)
    spis = [Spi(b.chip) for b in boards]
    ids = [0x345, 0x123, 0x7FF, 0x124]
    for spi, can_id in zip(spis, ids, strict=True):
        spi.load_std(0, can_id, b"\x00")
    for spi in spis:  # all four requests fall in the same instant
        spi.rts(0b001)
    clock.advance(0.0001)  # inside the first frame: the losers already know
    mloa = [bool(s.read1(0x30) & TxCtrl.MLOA) for s in spis]
    assert mloa == [True, False, True, True]
    clock.advance(0.01)
    assert [m.arbitration_id for m in seen] == sorted(ids)
    assert medium.stats.arbitration_losses == 3 + 2 + 1
    assert medium.stats.per_node["n2"].arbitration_lost == 3


def test_arbitration_key_orders_as_the_wire_does() -> None:
    std = CanFrame(0x100)
    rtr = CanFrame(0x100, is_remote=True)
    ext = CanFrame(0x100 << 18, is_extended=True)
    assert arbitration_key(std) < arbitration_key(rtr)  # data beats remote, same id
    assert arbitration_key(std) < arbitration_key(ext)  # standard beats extended, same base id
    assert arbitration_key(CanFrame(0x0FF << 18 | 0x3FFFF, is_extended=True)) < arbitration_key(std)
    assert arbitration_key(ext) < arbitration_key(CanFrame(0x100 << 18 | 1, is_extended=True))


@pytest.mark.parametrize("n", [0, 1, 4, 8])
def test_frame_bit_lengths_against_the_formula(n: int) -> None:
    assert nominal_frame_bits(n, extended=False) == 47 + 8 * n
    assert nominal_frame_bits(n, extended=True) == 67 + 8 * n
    assert worst_case_frame_bits(n, extended=False) == 55 + 10 * n
    assert worst_case_frame_bits(n, extended=True) == 80 + 10 * n
    for data in (bytes(n), b"\xff" * n, bytes(range(n)), b"\x55" * n):
        for ext in (False, True):
            f = CanFrame(0x15A if not ext else 0x15A5A5A, data, ext)
            bits = frame_bits(f)
            assert (
                nominal_frame_bits(n, extended=ext)
                <= bits
                <= worst_case_frame_bits(n, extended=ext)
            )


def test_frame_duration_on_the_wire_and_bus_load(clock: VirtualClock, medium: CanMedium) -> None:
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    stamps: list[float] = []
    medium.add_listener(lambda m: stamps.append(m.timestamp))
    frame = CanFrame(0x123, bytes(range(8)))
    bits = frame_bits(frame)
    t0 = clock.now
    assert a.driver.send(frame)
    clock.advance(0.01)
    # delivered at the end of EOF: (bits - 3 intermission bits) × 2 µs at 500 kbit/s
    assert stamps == [pytest.approx(t0 + (bits - 3) * 2e-6)]
    medium.reset_stats()
    # 200 frames/s of this frame for 1 s: load = 200 · bits / 500 000
    for _k in range(200):
        a.driver.send(frame)
        clock.advance(0.005)
    assert medium.stats.frames == 200
    assert medium.stats.bits == 200 * bits
    assert medium.load == pytest.approx(200 * bits / 500_000, rel=1e-9)


def test_worst_case_stuffing_mode_gives_the_table_figures(clock: VirtualClock) -> None:
    # reference §7.3: SFF, 8 bytes, worst-case stuffing = 135 bits; at 1 Mbit/s back to back
    medium = CanMedium(clock, bitrate=1_000_000, stuffing=Stuffing.WORST)
    source = GatewayNode("source")  # an ideal node that keeps the wire saturated
    medium.attach(source)
    b = make_board(clock, "b", bitrate=1_000_000)
    medium.attach(b.chip)
    for k in range(1000):
        source.send(CanFrame(0x100, k.to_bytes(8, "little")))
    clock.advance(0.1)
    assert medium.load == pytest.approx(1.0, abs=0.002)  # the 741st frame is still on the wire
    assert medium.stats.frames == 740  # ⌊0.1 s · 1e6 / 135⌋: 7407 frames/s
    assert medium.stats.bits == 740 * 135
    assert b.driver.stats.rx_frames == 740


def test_per_node_statistics(clock: VirtualClock, medium: CanMedium) -> None:
    boards = [make_board(clock, f"n{i}") for i in range(3)]
    for b in boards:
        medium.attach(b.chip)
    boards[0].driver.send(CanFrame(0x10, b"\x01"))
    boards[1].driver.send(CanFrame(0x11, b"\x02"))
    clock.advance(0.01)
    st = medium.stats.per_node
    assert (st["n0"].tx_frames, st["n0"].rx_frames) == (1, 1)
    assert (st["n1"].tx_frames, st["n1"].rx_frames) == (1, 1)
    assert (st["n2"].tx_frames, st["n2"].rx_frames) == (0, 2)
    assert st["n0"].tx_bits == frame_bits(CanFrame(0x10, b"\x01"))
    assert boards[2].driver.receive() == CanFrame(0x10, b"\x01")
    assert boards[2].driver.receive() == CanFrame(0x11, b"\x02")


def test_listen_only_receives_never_acks_and_never_sends(
    clock: VirtualClock, medium: CanMedium
) -> None:
    sender = make_board(clock, "tx")
    spy = make_board(clock, "spy", mode=OperatingMode.LISTEN_ONLY)
    medium.attach(sender.chip)
    medium.attach(spy.chip)
    sender.driver.send(CanFrame(0x42, b"hi"))
    clock.advance(
        0.0002
    )  # one attempt: about 75 bits (frame cut at the ACK delimiter + error frame)
    # nobody acknowledges: the sender sees ACK errors; its active error flag spoils the frame
    assert sender.tec == 8
    assert spy.driver.receive() is None
    assert spy.driver.stats.bus_errors == 1  # MERRF: it saw the error
    clock.advance(0.05)
    assert sender.tec == 128  # error-passive, and there it stays (ACK error exception)
    # a passive transmitter's error flag is recessive, so the listener now sees valid frames
    assert spy.driver.receive() == CanFrame(0x42, b"hi")
    # the listener's own transmissions never leave
    assert spy.driver.send(CanFrame(0x43))
    clock.advance(0.01)
    assert medium.stats.per_node["spy"].tx_frames == 0
    assert spy.tec == 0 and spy.rec == 0


def test_one_shot_failure_aborts_without_retry(clock: VirtualClock, medium: CanMedium) -> None:
    lone = make_board(clock, "lone", one_shot=True)
    medium.attach(lone.chip)
    spi = Spi(lone.chip)
    lone.driver.send(CanFrame(0x100, b"\x01"))
    clock.advance(0.01)
    ctrl = spi.read1(0x50)  # the driver used TXB2 first
    assert not ctrl & TxCtrl.TXREQ
    assert ctrl & TxCtrl.ABTF and ctrl & TxCtrl.TXERR
    assert not spi.read1(0x2C) & Int.TX2
    assert lone.tec == 8  # exactly one attempt
    assert medium.stats.error_frames == 1


def test_without_one_shot_a_lone_node_retries_until_error_passive(
    clock: VirtualClock, medium: CanMedium
) -> None:
    lone = make_board(clock, "lone")
    medium.attach(lone.chip)
    lone.driver.send(CanFrame(0x100, b"\x01"))
    clock.advance(0.05)
    assert lone.tec == 128
    assert lone.eflg & 0x10  # TXEP
    assert not lone.eflg & 0x20  # never bus-off
    assert lone.driver.tx_pending() == 1


def test_abort_all_pending_sets_abtf(clock: VirtualClock, medium: CanMedium) -> None:
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    babble = medium.faults.babble(0x000)  # keeps the wire busy: nothing of ours gets out
    for k in range(3):
        assert a.driver.send(CanFrame(0x200 + k))
    clock.advance(0.001)
    a.driver.abort_all()
    spi = Spi(a.chip)
    for base in (0x30, 0x40, 0x50):
        ctrl = spi.read1(base)
        assert not ctrl & TxCtrl.TXREQ and ctrl & TxCtrl.ABTF
    babble.cancel()
    clock.advance(0.01)
    assert medium.stats.per_node["a"].tx_frames == 0
    assert b.driver.receive() is not None  # only the babbler's frames


def test_bus_activity_wakes_a_sleeping_chip_into_listen_only(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a = make_board(clock, "a")
    sleeper = make_board(clock, "s")
    third = make_board(clock, "c")
    for b in (a, sleeper, third):
        medium.attach(b.chip)
    spi = Spi(sleeper.chip)
    spi.modify(0x2B, Int.WAK, Int.WAK)
    assert sleeper.driver.set_mode(OperatingMode.SLEEP)
    a.driver.send(CanFrame(0x10, b"\x01"))
    clock.advance(0.01)
    assert sleeper.driver.current_mode() is OperatingMode.LISTEN_ONLY
    assert sleeper.driver.stats.interrupts_serviced >= 1  # the WAKIF interrupt (its ISR cleared it)
    assert sleeper.driver.receive() is None  # the frame that woke it is lost
    a.driver.send(CanFrame(0x11, b"\x02"))
    clock.advance(0.01)
    assert sleeper.driver.receive() == CanFrame(0x11, b"\x02")


def test_listeners_get_python_can_messages(clock: VirtualClock, medium: CanMedium) -> None:
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    reader = can.BufferedReader()
    remove = medium.add_listener(reader)
    a.driver.send(CanFrame(0x1ABCDEF, b"\x01\x02", is_extended=True))
    clock.advance(0.01)
    msg = reader.get_message(0)
    assert msg is not None
    assert (msg.arbitration_id, msg.is_extended_id, bytes(msg.data)) == (
        0x1ABCDEF,
        True,
        b"\x01\x02",
    )
    assert msg.channel == "can0"
    remove()
    a.driver.send(CanFrame(0x10))
    clock.advance(0.01)
    assert reader.get_message(0) is None


def test_duplicate_node_names_are_refused(clock: VirtualClock, medium: CanMedium) -> None:
    medium.attach(make_board(clock, "x").chip)
    with pytest.raises(ValueError, match="already attached"):
        medium.attach(make_board(clock, "x").chip)
    with pytest.raises(KeyError, match="attached: x"):
        medium.node("y")
