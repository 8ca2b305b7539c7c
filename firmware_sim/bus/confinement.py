"""CAN 2.0 fault confinement: the transmit/receive error counters and the error state they imply.

Rules (Bosch CAN 2.0 / ISO 11898-1, as summarised in mcp2515-and-can.md §6.2), by number:

1. a receiver that detects an error: REC += 1;
2. a receiver that sees a dominant bit right after its own error flag: REC += 8;
3. a transmitter that sends an error flag: TEC += 8, except (a) an error-passive transmitter that
   detects an ACK error and sees no dominant bit during its passive flag;
6. 14 consecutive dominant bits after an active error flag (8 after a passive one) and every 8
   further dominant bits: every transmitter TEC += 8, every receiver REC += 8;
7. a successful transmission: TEC −= 1 (not below 0);
8. a successful reception: REC −= 1 if 1 ≤ REC ≤ 127; a REC above 127 drops to a value in 119…127
   (:data:`REC_AFTER_PASSIVE_RECEPTION`);
9. error-passive while TEC ≥ 128 or REC ≥ 128; bus-off when TEC > 255; error-active again when both
   are ≤ 127;
10. bus-off ends after 128 × 11 consecutive recessive bits; both counters restart at 0.

A controller model owns one :class:`FaultConfinement` and mirrors it into its registers (the
MCP2515's TEC, REC and EFLG) from the ``on_change`` callback; the medium applies the rules.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum

WARNING_LIMIT = 96
"""Error-warning level (a controller feature, MCP2515 EFLG.EWARN), not a CAN state."""
PASSIVE_LIMIT = 128
BUS_OFF_LIMIT = 256
REC_AFTER_PASSIVE_RECEPTION = 127
"""Rule 8 leaves the value in 119…127 to the implementation; 127 is an assumption (the
MCP2515 data sheet does not say which)."""
REC_SATURATION = 255
"""REC is an 8-bit register; the model stops it at 255 (assumption: the MCP2515 data sheet is silent
on capping, reference §6.2)."""


class ErrorState(Enum):
    """The CAN error state of a node."""

    ERROR_ACTIVE = "error-active"
    ERROR_PASSIVE = "error-passive"
    BUS_OFF = "bus-off"


class FaultConfinement:
    """TEC, REC and the CAN error state of one node.

    :param on_change: called with no arguments after any counter or state change.
    """

    __slots__ = ("_on_change", "rec", "state", "tec")

    def __init__(self, on_change: Callable[[], None] | None = None) -> None:
        self.tec = 0
        self.rec = 0
        self.state = ErrorState.ERROR_ACTIVE
        self._on_change = on_change

    # ---- derived ------------------------------------------------------------------------------

    @property
    def passive(self) -> bool:
        """True while error-passive (not bus-off)."""
        return self.state is ErrorState.ERROR_PASSIVE

    @property
    def bus_off(self) -> bool:
        """True while bus-off."""
        return self.state is ErrorState.BUS_OFF

    @property
    def tx_warning(self) -> bool:
        """TEC ≥ 96."""
        return self.tec >= WARNING_LIMIT

    @property
    def rx_warning(self) -> bool:
        """REC ≥ 96."""
        return self.rec >= WARNING_LIMIT

    def _settle(self) -> None:
        if self.state is not ErrorState.BUS_OFF:
            if self.tec >= BUS_OFF_LIMIT:
                self.state = ErrorState.BUS_OFF
            elif self.tec >= PASSIVE_LIMIT or self.rec >= PASSIVE_LIMIT:
                self.state = ErrorState.ERROR_PASSIVE
            else:
                self.state = ErrorState.ERROR_ACTIVE
        if self._on_change is not None:
            self._on_change()

    # ---- the rules ----------------------------------------------------------------------------

    def transmit_success(self) -> None:
        """Rule 7."""
        if self.tec:
            self.tec -= 1
            self._settle()

    def receive_success(self) -> None:
        """Rule 8."""
        if self.rec == 0:
            return
        if self.rec > 127:
            self.rec = REC_AFTER_PASSIVE_RECEPTION
        else:
            self.rec -= 1
        self._settle()

    def transmit_error(self, *, ack_error: bool = False) -> None:
        """Rule 3: the node sent an error flag as transmitter (TEC += 8, with exception 3a)."""
        if self.state is ErrorState.BUS_OFF:
            return
        if ack_error and self.state is ErrorState.ERROR_PASSIVE:
            return  # exception 3a: passive transmitter, ACK error, no dominant bit seen
        self.tec += 8
        self._settle()

    def receive_error(self, amount: int = 1) -> None:
        """Rule 1 (``amount`` 1) or rules 2/5/6 (``amount`` 8) for a receiver."""
        if self.state is ErrorState.BUS_OFF:
            return
        new = min(self.rec + amount, REC_SATURATION)
        if new != self.rec:
            self.rec = new
            self._settle()

    def dominant_bits_error(self, *, transmitter: bool) -> None:
        """Rule 6: eight more dominant bits after an error flag."""
        if transmitter:
            self.transmit_error()
        else:
            self.receive_error(8)

    def recover_from_bus_off(self) -> None:
        """Rule 10: 128 × 11 recessive bits seen while bus-off; both counters restart at 0."""
        if self.state is not ErrorState.BUS_OFF:
            return
        self.tec = 0
        self.rec = 0
        self.state = ErrorState.ERROR_ACTIVE
        self._settle()

    def reset(self) -> None:
        """Both counters to 0, error-active (a controller reset or, on the MCP2515, entering
        Configuration mode)."""
        changed = self.tec or self.rec or self.state is not ErrorState.ERROR_ACTIVE
        self.tec = 0
        self.rec = 0
        self.state = ErrorState.ERROR_ACTIVE
        if changed and self._on_change is not None:
            self._on_change()

    def __repr__(self) -> str:
        return f"<FaultConfinement TEC={self.tec} REC={self.rec} {self.state.value}>"
