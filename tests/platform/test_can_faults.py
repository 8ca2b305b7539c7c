"""Fault confinement under injected faults (CAN 2.0 rules, reflected in each MCP2515's TEC, REC and
EFLG): corruption, error-warning → error-passive → bus-off → recovery, stuck-dominant, disconnect,
drop, babbling idiot, a node on the wrong bit rate."""

import can
import pytest

from firmware_sim.bus.confinement import ErrorState, FaultConfinement
from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.medium import CanMedium, CorruptionKind
from firmware_sim.bus.nodes import GatewayNode
from firmware_sim.bus.timing import frame_bits
from firmware_sim.firmware.drivers import ErrorState as DriverErrorState
from firmware_sim.peripherals.mcp2515 import Eflg
from firmware_sim.runtime import VirtualClock
from tests.platform.conftest import Board, make_board

BIT_S = 2e-6  # 500 kbit/s


def pair(clock: VirtualClock, medium: CanMedium) -> tuple[Board, Board]:
    a, b = make_board(clock, "a"), make_board(clock, "b")
    medium.attach(a.chip)
    medium.attach(b.chip)
    return a, b


def test_counter_rules_in_isolation() -> None:
    c = FaultConfinement()
    for _ in range(12):
        c.transmit_error()
    assert c.tec == 96 and c.tx_warning and c.state is ErrorState.ERROR_ACTIVE
    for _ in range(4):
        c.transmit_error()
    assert c.tec == 128 and c.state is ErrorState.ERROR_PASSIVE
    c.transmit_error(ack_error=True)  # exception 3a
    assert c.tec == 128
    c.transmit_success()
    assert c.tec == 127 and c.state is ErrorState.ERROR_ACTIVE
    for _ in range(17):
        c.transmit_error()
    assert c.tec == 263 and c.state is ErrorState.BUS_OFF
    c.recover_from_bus_off()
    assert (c.tec, c.rec, c.state) == (0, 0, ErrorState.ERROR_ACTIVE)
    for _ in range(130):
        c.receive_error()
    assert c.rec == 130 and c.passive
    c.receive_success()
    assert c.rec == 127  # rule 8: back into 119..127


def test_a_corrupted_frame_is_an_error_frame_and_a_retry(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a, b = pair(clock, medium)
    errors: list[can.Message] = []
    medium.add_listener(lambda m: errors.append(m) if m.is_error_frame else None, error_frames=True)
    fault = medium.faults.corrupt(0x123)
    a.driver.send(CanFrame(0x123, b"\xde\xad"))
    clock.advance(0.01)
    assert fault.hits == 1 and not fault.active
    # the receiver never sees a wrong frame: it gets exactly one, the good retransmission
    assert b.driver.receive() == CanFrame(0x123, b"\xde\xad")
    assert b.driver.receive() is None
    assert medium.stats.error_frames == 1 and medium.stats.frames == 1
    # TEC +8 then -1 on the retry; REC +1 then -1
    assert (a.tec, b.rec) == (7, 0)
    assert a.driver.stats.bus_errors == 1  # MERRF at the transmitter
    assert len(errors) == 1 and errors[0].arbitration_id & 0x008  # CAN_ERR_PROT
    assert errors[0].data[3] == 0x08  # CRC sequence


def test_counters_step_through_warning_passive_bus_off_and_recovery(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a, b = pair(clock, medium)
    fault = medium.faults.corrupt(0x100, count=None)  # every attempt of this frame is destroyed
    a.driver.send(CanFrame(0x100, b"\x55" * 8))
    history: list[tuple[int, int, int]] = []
    while not a.eflg & Eflg.TXBO:
        clock.advance(20 * BIT_S)
        history.append((a.tec, a.eflg, b.rec))
    tecs = sorted({t for t, _e, _r in history if t})
    assert tecs[:3] == [8, 16, 24]
    # error-warning at TEC >= 96 (EWARN + TXWAR), error-passive at >= 128 (TXEP), bus-off past 255
    warn = next(e for t, e, _r in history if t == 96)
    assert warn & (Eflg.EWARN | Eflg.TXWAR) == Eflg.EWARN | Eflg.TXWAR and not warn & Eflg.TXEP
    passive = next(e for t, e, _r in history if t == 128)
    assert passive & Eflg.TXEP and not passive & Eflg.TXBO
    assert a.tec == 255  # the 8-bit register saturates while the counter is past 255
    assert fault.hits == 32  # 32 × 8 = 256
    assert b.rec == 32  # the receiver counted one error per destroyed attempt
    assert a.driver.status().state is DriverErrorState.BUS_OFF
    assert a.driver.stats.error_interrupts > 0
    # bus-off: the node is silent; its frame stays pending
    t_off = clock.now
    clock.advance(0.001)
    assert medium.stats.error_frames == 32
    # recovery: 128 occurrences of 11 recessive bits = 1408 bit times = 2.816 ms at 500 kbit/s
    fault.cancel()
    clock.run_until(t_off + 1408 * BIT_S - 30 * BIT_S)
    assert a.eflg & Eflg.TXBO
    clock.run_until(t_off + 1408 * BIT_S + 30 * BIT_S)
    assert not a.eflg & Eflg.TXBO
    assert a.tec == 0  # restarted at 0
    clock.advance(0.01)
    assert b.driver.receive() == CanFrame(0x100, b"\x55" * 8)  # the pending frame goes out
    assert a.driver.status().state is DriverErrorState.ERROR_ACTIVE
    assert (a.tec, a.rec) == (0, 0)


def test_bus_off_recovery_needs_recessive_bits_not_just_time(
    clock: VirtualClock, medium: CanMedium
) -> None:
    # With other traffic on the bus, each frame tail gives one 11-recessive-bit sequence: recovery
    # then takes 128 frames, not 1408 idle bit times.
    a, b = pair(clock, medium)
    source = GatewayNode("source")
    medium.attach(source)
    fault = medium.faults.corrupt(0x100, count=None)
    a.driver.send(CanFrame(0x100))
    while not a.eflg & Eflg.TXBO:
        clock.advance(20 * BIT_S)
    fault.cancel()
    for k in range(1000):  # back-to-back traffic from now on
        source.send(CanFrame(0x200, k.to_bytes(8, "little")))
    while a.eflg & Eflg.TXBO:
        clock.advance(10 * BIT_S)
        while b.driver.receive():
            pass
    assert 127 <= source.sent <= 129


def test_crc_corruption_seen_by_passive_receivers_only_is_an_ack_error(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a, b = pair(clock, medium)
    b.chip.confinement.rec = 130  # an error-passive receiver (set up directly for the test)
    b.chip.confinement.receive_error(0)
    medium.faults.corrupt(0x7, kind=CorruptionKind.CRC)
    a.driver.send(CanFrame(0x7))
    clock.advance(0.01)
    assert medium.stats.error_frames == 1
    assert a.tec == 7  # +8 (no dominant ACK, the error-active transmitter counts it) - 1


def test_bit_error_corruption(clock: VirtualClock, medium: CanMedium) -> None:
    a, b = pair(clock, medium)
    medium.faults.corrupt(kind=CorruptionKind.BIT)
    a.driver.send(CanFrame(0x321, b"\x01\x02\x03"))
    clock.advance(0.01)
    assert (a.tec, b.rec) == (7, 0)
    assert b.driver.receive() == CanFrame(0x321, b"\x01\x02\x03")


def test_stuck_dominant_bus_drives_the_transmitter_bus_off_and_receivers_passive(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a, b = pair(clock, medium)
    c = make_board(clock, "c")
    medium.attach(c.chip)
    a.driver.send(CanFrame(0x100, bytes(8)))
    clock.advance(40 * BIT_S)  # in the middle of the frame
    stuck = medium.faults.stick_dominant()
    clock.advance(300 * BIT_S)
    # rule 6: +8 per 8 dominant bits after the flag; 32 steps put the transmitter past 255
    assert a.eflg & Eflg.TXBO
    assert b.rec >= 128 and c.rec >= 128
    assert b.eflg & Eflg.RXEP
    assert not b.eflg & Eflg.TXBO
    clock.advance(0.01)
    assert medium.stats.frames == 0  # nothing gets through a stuck bus
    assert a.eflg & Eflg.TXBO  # no recovery while the wire stays dominant
    stuck.cancel()
    t_release = clock.now
    clock.run_until(t_release + (11 + 1408 + 40) * BIT_S)
    assert not a.eflg & Eflg.TXBO
    clock.advance(0.01)
    assert b.driver.receive() == CanFrame(0x100, bytes(8))
    # each successful reception brings a passive receiver back to 127 (rule 8)
    assert b.rec <= 127 and not b.eflg & Eflg.RXEP


def test_stuck_dominant_for_a_duration_releases_by_itself(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a, b = pair(clock, medium)
    medium.faults.stick_dominant(duration_s=0.001)
    a.driver.send(CanFrame(0x55, b"\x01"))
    clock.advance(0.0009)
    assert medium.stats.frames == 0
    clock.advance(0.002)
    assert b.driver.receive() == CanFrame(0x55, b"\x01")


def test_disconnected_node_sees_ack_errors_and_the_rest_carry_on(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a, b = pair(clock, medium)
    c = make_board(clock, "c")
    medium.attach(c.chip)
    medium.faults.disconnect("a")
    assert not medium.node("a").connected
    a.driver.send(CanFrame(0x10, b"\x01"))
    b.driver.send(CanFrame(0x20, b"\x02"))
    clock.advance(0.05)
    assert a.tec == 128  # alone on its stub: ACK errors up to error-passive, then it stops counting
    assert c.driver.receive() == CanFrame(0x20, b"\x02")
    assert c.driver.receive() is None
    assert a.driver.receive() is None  # it cannot hear the others either
    assert medium.stats.error_frames == 0  # the shared wire never saw a's attempts
    medium.faults.reconnect("a")
    clock.advance(0.01)
    assert c.driver.receive() == CanFrame(0x10, b"\x01")
    assert a.tec == 127


def test_drop_keeps_a_frame_from_chosen_receivers(clock: VirtualClock, medium: CanMedium) -> None:
    a, b = pair(clock, medium)
    c = make_board(clock, "c")
    medium.attach(c.chip)
    handle = medium.faults.drop(lambda f: f.data == b"\x02", receivers=["b"])
    for k in (1, 2, 3):
        a.driver.send(CanFrame(0x10, bytes([k])))
        clock.advance(0.001)
    assert [f.data for f in iter(b.driver.receive, None)] == [b"\x01", b"\x03"]
    assert [f.data for f in iter(c.driver.receive, None)] == [b"\x01", b"\x02", b"\x03"]
    assert handle.hits == 1 and medium.stats.dropped == 1
    assert medium.stats.per_node["a"].tx_frames == 3  # the sender saw success every time


def test_babbling_idiot_starves_higher_ids(clock: VirtualClock, medium: CanMedium) -> None:
    a, b = pair(clock, medium)
    babble = medium.faults.babble(0x001, b"\xff" * 8)
    a.driver.send(CanFrame(0x100, b"\x01"))
    clock.advance(0.05)
    assert medium.stats.per_node["a"].tx_frames == 0
    assert (
        medium.stats.per_node["babbler"].tx_frames
        > 0.05 / (frame_bits(CanFrame(1, b"\xff" * 8)) * BIT_S) - 2
    )
    assert medium.load == pytest.approx(1.0, abs=0.01)
    babble.cancel()
    clock.advance(0.01)
    assert medium.stats.per_node["a"].tx_frames == 1
    frames = list(iter(b.driver.receive, None))
    assert frames[-1] == CanFrame(0x100, b"\x01")


def test_node_on_the_wrong_bit_rate_disturbs_the_bus_until_it_goes_passive(
    clock: VirtualClock, medium: CanMedium
) -> None:
    a, b = pair(clock, medium)
    wrong = make_board(clock, "wrong", bitrate=250_000)
    medium.attach(wrong.chip)
    for k in range(3):
        a.driver.send(CanFrame(0x10 + k, b"\x01"))
    clock.advance(0.05)
    # each destroyed frame: the wrong node REC +1 (+8 for the others' flags); at REC >= 128 it is
    # error-passive, its flags are recessive, and frames get through
    assert wrong.rec >= 128 and wrong.eflg & Eflg.RXEP
    assert medium.stats.error_frames == 15  # 15 × 9 = 135 ≥ 128
    assert [f.arbitration_id for f in iter(b.driver.receive, None)] == [0x10, 0x11, 0x12]
    assert wrong.driver.receive() is None


def test_entering_configuration_mode_clears_the_counters(
    clock: VirtualClock, medium: CanMedium
) -> None:
    lone = make_board(clock, "lone")
    medium.attach(lone.chip)
    lone.driver.send(CanFrame(0x1))
    clock.advance(0.02)
    assert lone.tec == 128
    from firmware_sim.firmware.drivers import OperatingMode

    # the change waits for the attempt on the wire to end (DS §10)
    lone.driver.set_mode(OperatingMode.CONFIGURATION)
    clock.advance(0.001)
    assert lone.driver.current_mode() is OperatingMode.CONFIGURATION
    assert (lone.tec, lone.rec, lone.eflg & 0x3F) == (0, 0, 0)
