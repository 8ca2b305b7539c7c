"""The main board's CAN port: its MCP2515 driver behind :class:`~.can_master.CanPort`.

The main board firmware takes the chip's INT line as its interrupt: on each tick, while INT is
asserted, it runs the driver's service routine (which empties the RX buffers, books finished
transmissions and reads TEC/REC on an error interrupt), then hands the frames to the CAN master.
TX goes through :meth:`Mcp2515Driver.send` (three buffers, order kept per priority); a full set
of buffers leaves the frame in the CAN master's queue.
"""

from __future__ import annotations

from collections.abc import Callable

from firmware_sim.bus.frame import CanFrame
from firmware_sim.firmware.drivers.mcp2515 import ErrorState, Mcp2515Driver
from protocol.host import CanErrorState

_STATES = {
    ErrorState.ERROR_ACTIVE: CanErrorState.ERROR_ACTIVE,
    ErrorState.ERROR_WARNING: CanErrorState.ERROR_WARNING,
    ErrorState.ERROR_PASSIVE: CanErrorState.ERROR_PASSIVE,
    ErrorState.BUS_OFF: CanErrorState.BUS_OFF,
}


class Mcp2515Port:
    """:class:`~.can_master.CanPort` over an :class:`Mcp2515Driver`.

    :param driver: the configured driver.
    :param int_pin: reads the chip's INT line (True while asserted).
    """

    def __init__(self, driver: Mcp2515Driver, int_pin: Callable[[], bool]) -> None:
        self.driver = driver
        self._int_pin = int_pin

    def send(self, arbitration_id: int, data: bytes) -> bool:
        """Load a free TX buffer (False when none is free)."""
        return self.driver.send(CanFrame(arbitration_id, data))

    def receive(self) -> list[tuple[int, bytes]]:
        """Service the chip if INT is asserted and return every frame the driver holds."""
        driver = self.driver
        if self._int_pin():
            driver.service()
        out: list[tuple[int, bytes]] = []
        while True:
            frame = driver.receive(poll=False)
            if frame is None:
                return out
            if not frame.is_remote and not frame.is_extended:
                out.append((frame.arbitration_id, frame.data))

    @property
    def tec(self) -> int:
        """Transmit error counter (as of the last error interrupt)."""
        return self.driver.last_status.tec

    @property
    def rec(self) -> int:
        """Receive error counter (as of the last error interrupt)."""
        return self.driver.last_status.rec

    @property
    def error_state(self) -> CanErrorState:
        """The controller's error state (as of the last error interrupt)."""
        return _STATES[self.driver.last_status.state]
