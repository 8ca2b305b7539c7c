"""Fixtures for the platform tests: a virtual clock, boards (MCP2515 + driver) on a medium."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from firmware_sim.bus.medium import CanMedium
from firmware_sim.firmware.drivers import Mcp2515Driver, OperatingMode
from firmware_sim.peripherals import Mcp2515
from firmware_sim.runtime import VirtualClock


@dataclass
class Board:
    """An MCP2515 with its driver, INT wired to the driver's service routine."""

    chip: Mcp2515
    driver: Mcp2515Driver

    @property
    def tec(self) -> int:
        return self.chip.peek(0x1C)

    @property
    def rec(self) -> int:
        return self.chip.peek(0x1D)

    @property
    def eflg(self) -> int:
        return self.chip.peek(0x2D)


def make_board(
    clock: VirtualClock,
    name: str,
    *,
    bitrate: int = 500_000,
    oscillator_hz: int = 16_000_000,
    mode: OperatingMode = OperatingMode.NORMAL,
    isr: bool = True,
    **configure: object,
) -> Board:
    chip = Mcp2515(clock, oscillator_hz, name=name)
    driver = Mcp2515Driver(chip, int_pin=lambda: chip.int_asserted, name=name)
    if isr:
        chip.on_int(lambda asserted: driver.service() if asserted else None)
    driver.configure(bitrate, oscillator_hz=oscillator_hz, mode=mode, **configure)  # type: ignore[arg-type]
    return Board(chip, driver)


@pytest.fixture
def clock() -> VirtualClock:
    return VirtualClock(seed=1)


@pytest.fixture
def medium(clock: VirtualClock) -> CanMedium:
    return CanMedium(clock, bitrate=500_000)
