"""The pico (palm) board driven through its SPI slave only: position control, refusals, faults.

Every test talks to the board as the main board does: one 31-byte full-duplex transfer per
1 ms tick (protocol.spi), the clock advanced between transfers. Figures: joints ±0.1° (spec §1),
palm joints take position commands only (spec §5).
"""

from __future__ import annotations

import math

import pytest

from firmware_sim.assembly.pico_board import PicoBoard
from firmware_sim.firmware.control import ControlMode
from firmware_sim.firmware.pico.firmware import (
    BOOT_TIME_S,
    SPI_WATCHDOG_S,
    ModeRefused,
    PalmJointRequest,
)
from firmware_sim.firmware.pico.protection import JointFault, JointProtection
from firmware_sim.runtime import VirtualClock
from protocol.host.enums import FaultBits, JointMode
from protocol.spi import (
    TRANSFER_SIZE,
    CommandFlags,
    PalmJointCommand,
    PicoCommand,
    PicoState,
    PicoStatus,
    crc8,
    decode_status,
    encode,
)


class Bench:
    """A pico board on a bench, with the main board's side of the SPI link written out."""

    def __init__(self, seed: int = 1) -> None:
        self.clock = VirtualClock(seed)
        self.board = PicoBoard(self.clock, seed=seed)
        self.seq = 0
        self.targets = [0.0, 0.0]
        self.modes = [JointMode.IDLE, JointMode.IDLE]
        self.flags = CommandFlags.NONE
        self.last: PicoStatus | None = None

    def command_bytes(self, flags: CommandFlags | None = None) -> bytes:
        self.seq = (self.seq + 1) & 0xFF
        joints = tuple(PalmJointCommand(self.modes[j], self.targets[j], 0.0, 0.0) for j in (0, 1))
        f = self.flags if flags is None else flags
        return encode(PicoCommand(self.seq, f, (joints[0], joints[1]), 0))

    def move(self, t0: float, t1: float) -> None:
        self.targets = [t0, t1]
        self.modes = [JointMode.POSITION, JointMode.POSITION]
        self.flags = CommandFlags.ENABLE

    def transfer(self, mosi: bytes) -> PicoStatus:
        miso = self.board.spi_transfer(mosi)
        assert len(miso) == len(mosi)
        self.last = decode_status(miso)
        return self.last

    def run(self, seconds: float, flags: CommandFlags | None = None) -> PicoStatus:
        for _ in range(round(seconds * 1000)):
            self.clock.advance(0.001)
            self.transfer(self.command_bytes(flags))
        assert self.last is not None
        return self.last

    def angles_deg(self) -> tuple[float, float]:
        j = self.board.plant.joints
        return math.degrees(j[0].angle_rad), math.degrees(j[1].angle_rad)


def _patched(frame: bytes, offset: int, value: int) -> bytes:
    """A frame with one byte replaced and a *valid* CRC (a well-formed but bad command)."""
    body = bytearray(frame[:30])
    body[offset] = value
    return bytes(body) + bytes([crc8(body)])


@pytest.fixture
def bench() -> Bench:
    b = Bench()
    b.board.power_on()
    return b


def test_unpowered_board_floats_miso_high_and_boots_into_ready() -> None:
    b = Bench()
    assert b.board.spi_transfer(bytes(TRANSFER_SIZE)) == b"\xff" * TRANSFER_SIZE
    b.board.power_on()
    assert b.transfer(b.command_bytes()).state is PicoState.BOOT
    st = b.run(BOOT_TIME_S + 0.005)
    assert st.state is PicoState.READY
    assert st.joints[0].mode is JointMode.IDLE and st.joints[1].mode is JointMode.IDLE
    assert st.temperature_c == (25, 25)


@pytest.mark.parametrize(("t0", "t1"), [(40.0, -60.0), (-85.0, 12.5)])
def test_palm_joints_step_to_0_1_deg_through_spi_frames(bench: Bench, t0: float, t1: float) -> None:
    bench.move(t0, t1)
    bench.run(2.2)
    tail = []
    for _ in range(300):
        tail.append((bench.run(0.001), bench.seq))
    for st, sent in tail:
        assert st.state is PicoState.RUNNING
        assert st.ack_seq == (sent - 1) & 0xFF  # the command before this one was taken
        assert abs(st.joints[0].position_deg - t0) <= 0.1
        assert abs(st.joints[1].position_deg - t1) <= 0.1
    # the true angles: within the Hall sensor's own ±0.1° of the reported ones
    a0, a1 = bench.angles_deg()
    assert abs(a0 - t0) <= 0.2 and abs(a1 - t1) <= 0.2


def test_palm_joint_moves_at_about_70_deg_per_s(bench: Bench) -> None:
    bench.move(60.0, 0.0)
    peak = 0.0
    for _ in range(800):
        peak = max(peak, bench.run(0.001).joints[0].velocity_dps)
    assert 60.0 < peak < 80.0


def test_current_and_force_modes_are_refused_and_nothing_moves(bench: Bench) -> None:
    bench.move(20.0, -20.0)
    bench.run(2.0)
    before = bench.angles_deg()
    accepted = bench.seq  # the last command sent, and taken
    good = bench.command_bytes()
    for mode in (JointMode.CURRENT, JointMode.FORCE, JointMode.VELOCITY):
        bad = _patched(good, 2, int(mode))  # joint 0's mode byte
        st = bench.transfer(bad)
        bench.clock.advance(0.001)
    st = bench.transfer(bench.command_bytes())  # the status that answers the refused ones
    assert bench.board.spi.refused == 3
    assert "position" in bench.board.spi.last_refusal.lower()
    assert st.ack_seq == accepted  # the refused commands were not acknowledged
    assert st.joints[0].mode is JointMode.POSITION
    after = bench.angles_deg()
    assert abs(after[0] - before[0]) < 0.05 and abs(after[1] - before[1]) < 0.05
    # the firmware itself refuses the mode, whatever the caller
    fw = bench.board.firmware
    with pytest.raises(ModeRefused, match="position commands only"):
        fw.command(
            (PalmJointRequest(ControlMode.CURRENT, 0.3), PalmJointRequest(ControlMode.OFF)),
            enable=True,
        )
    assert fw.joint_mode(0) is ControlMode.POSITION


def test_corrupted_frame_is_counted_and_moves_nothing(bench: Bench) -> None:
    bench.move(10.0, 10.0)
    bench.run(1.5)
    before = bench.angles_deg()
    bench.targets = [-70.0, 70.0]
    frame = bytearray(bench.command_bytes())
    frame[3] ^= 0x10  # one flipped bit in joint 0's target
    for _ in range(200):
        bench.clock.advance(0.001)
        bench.transfer(bytes(frame))
    short = bench.command_bytes()[:20]
    assert len(bench.board.spi_transfer(short)) == 20  # full duplex: as many bytes back
    bench.clock.advance(0.001)
    bench.targets = [10.0, 10.0]
    st = bench.transfer(bench.command_bytes())
    assert st.crc_errors == 201 and bench.board.spi.crc_errors == 201
    assert bench.board.spi.accepted > 0
    after = bench.angles_deg()
    assert abs(after[0] - before[0]) < 0.05 and abs(after[1] - before[1]) < 0.05


def test_target_outside_the_palm_range_is_refused(bench: Bench) -> None:
    bench.move(30.0, 0.0)
    bench.run(1.0)
    bench.targets = [120.0, 0.0]  # the wire allows up to 150° (5F); the 3F palm is ±90°
    st = bench.run(0.5)
    assert bench.board.spi.refused > 0 and "outside" in bench.board.spi.last_refusal
    assert abs(st.joints[0].position_deg - 30.0) < 1.0


def test_release_lets_the_bases_coast_and_stop_holds(bench: Bench) -> None:
    bench.move(0.0, 0.0)
    bench.run(0.5)
    bench.board.plant.apply_external_torque(0, 1.0)
    peak = 0.0
    for _ in range(1500):
        bench.run(0.001, flags=CommandFlags.ENABLE | CommandFlags.STOP)
        peak = max(peak, abs(bench.angles_deg()[0]))
    held = bench.angles_deg()[0]
    assert peak < 3.0 and abs(held) < 0.3  # STOP holds against 1 N·m
    st = bench.run(0.3, flags=CommandFlags.NONE)
    assert st.state is PicoState.READY and st.joints[0].mode is JointMode.IDLE
    assert bench.angles_deg()[0] > held + 5.0  # back-drivable spur drive, motor off


def test_spi_watchdog_holds_the_joints(bench: Bench) -> None:
    bench.move(25.0, -25.0)
    bench.run(1.5)
    bench.board.plant.apply_external_torque(1, -0.8)
    bench.clock.advance(SPI_WATCHDOG_S + 0.2)  # the main board goes silent
    fw = bench.board.firmware
    assert fw.faults & FaultBits.COMM_TIMEOUT
    assert abs(bench.angles_deg()[1] + 25.0) < 3.0
    st = bench.run(0.01)
    assert not st.faults & FaultBits.COMM_TIMEOUT


def test_over_temperature_trips_one_joint_until_cleared(bench: Bench) -> None:
    bench.move(15.0, -15.0)
    bench.run(1.0)
    bench.board.plant.heat_motor(0, 6.0)  # 6 W extra: heads for 145 °C, τ = 20 s
    for _ in range(250):
        st = bench.run(0.1)
        if st.faults & FaultBits.OVERTEMP_J0:
            break
    assert st.faults & FaultBits.OVERTEMP_J0 and not st.faults & FaultBits.OVERTEMP_J1
    assert st.state is PicoState.FAULT
    assert st.temperature_c[0] >= 85
    st = bench.run(0.1)
    assert st.joints[0].mode is JointMode.IDLE and st.joints[1].mode is JointMode.POSITION
    assert abs(st.joints[1].position_deg + 15.0) < 0.2
    # a clear while still hot is refused by the protection; after cooling it is taken
    st = bench.run(0.01, flags=CommandFlags.ENABLE | CommandFlags.CLEAR_FAULTS)
    assert st.faults & FaultBits.OVERTEMP_J0
    bench.board.plant.heat_motor(0, 0.0)
    bench.clock.advance(40.0)  # cooling (SPI silent: the watchdog holds joint 1)
    st = bench.run(0.01, flags=CommandFlags.ENABLE | CommandFlags.CLEAR_FAULTS)
    st = bench.run(1.5)
    assert not st.faults & FaultBits.OVERTEMP_J0 and st.state is PicoState.RUNNING
    assert abs(st.joints[0].position_deg - 15.0) <= 0.15


def test_over_current_trip_needs_20_samples_above_1_5_times_the_limit() -> None:
    prot = JointProtection()
    for _ in range(19):
        assert prot.check(1.1, 0.7, 30.0) is JointFault.NONE
    assert prot.check(1.1, 0.7, 30.0) is JointFault.OVER_CURRENT
    assert prot.faults is JointFault.OVER_CURRENT
    assert prot.clear(30.0) is JointFault.NONE
    for _ in range(50):  # a transient that drops out resets the count
        prot.check(1.1, 0.7, 30.0) if _ % 10 else prot.check(0.1, 0.7, 30.0)
    assert prot.faults is JointFault.NONE


def test_power_cycle_forgets_targets(bench: Bench) -> None:
    bench.move(30.0, 30.0)
    bench.run(1.0)
    bench.board.power_off()
    assert bench.board.spi_transfer(bench.command_bytes()) == b"\xff" * TRANSFER_SIZE
    bench.board.power_on()
    st = bench.run(0.05, flags=CommandFlags.NONE)
    assert st.state is PicoState.READY and st.crc_errors == 0
    assert st.joints[0].mode is JointMode.IDLE
