"""The pico board behind the main board's SPI master (firmware_sim.firmware.main.pico_master).

The master runs one transfer per 1 ms tick; these tests check that the two ends of protocol.spi
agree: targets reach the palm joints, eq. 3.4 on the master's side recovers a palm contact, and
a pico that loses power is seen as absent within the master's timeout and comes back.
"""

from __future__ import annotations

import pytest

from firmware_sim.assembly.pico_board import PicoBoard
from firmware_sim.firmware.main.pico_master import PICO_TIMEOUT_S, PicoMaster
from firmware_sim.runtime import VirtualClock
from protocol.host import JointMode


@pytest.fixture
def link() -> tuple[VirtualClock, PicoBoard, PicoMaster]:
    clock = VirtualClock(7)
    pico = PicoBoard(clock, seed=7)
    master = PicoMaster(clock, pico.spi_transfer)
    pico.power_on()
    master.start()
    clock.advance(0.05)
    return clock, pico, master


def test_master_moves_the_palm_joints_and_reads_the_palm_module(
    link: tuple[VirtualClock, PicoBoard, PicoMaster],
) -> None:
    clock, pico, master = link
    assert master.present
    master.position(0, 35.0)
    master.position(1, -50.0)
    clock.advance(2.5)
    state = master.state()
    assert state is not None
    assert state.joints[0].mode is JointMode.POSITION
    assert abs(state.joints[0].position_deg - 35.0) <= 0.1
    assert abs(state.joints[1].position_deg + 50.0) <= 0.1
    assert master.link_errors == 0 and pico.spi.crc_errors == 0 and pico.spi.refused == 0
    pico.plant.apply_contact(0.006, -0.009, 14.0)
    clock.advance(0.01)
    state = master.state()
    assert state is not None
    assert state.force_mn == pytest.approx(14_000.0, rel=0.05)
    assert state.contact_y_mm == pytest.approx(6.0, abs=1.0)
    assert state.contact_z_mm == pytest.approx(-9.0, abs=1.0)


def test_unpowered_pico_is_absent_and_returns(
    link: tuple[VirtualClock, PicoBoard, PicoMaster],
) -> None:
    clock, pico, master = link
    pico.power_off()
    clock.advance(PICO_TIMEOUT_S + 0.005)
    assert not master.present and master.state() is None
    pico.power_on()
    clock.advance(0.05)
    assert master.present
    state = master.state()
    assert state is not None and state.joints[0].mode is JointMode.IDLE


def test_close_then_power_on_puts_the_board_back_on_the_clock() -> None:
    clock = VirtualClock(2)
    pico = PicoBoard(clock, seed=2)
    pico.power_on()
    clock.advance(0.05)
    pico.close()
    n = pico.firmware.samples
    clock.advance(0.05)
    assert pico.firmware.samples == n
    pico.power_on()
    clock.advance(0.05)
    assert pico.firmware.samples >= 49
