"""The CAN side of a controller: what a medium (or a python-can link) and a controller exchange.

A controller model (the MCP2515 in :mod:`firmware_sim.peripherals.mcp2515`, the medium's own
babbling and gateway nodes) implements :class:`CanController`. Whatever it is attached to — the
modelled :class:`~firmware_sim.bus.medium.CanMedium` or a
:class:`~firmware_sim.bus.pycan.PythonCanLink` straight onto a python-can bus — hands it a
:class:`CanLink` through :meth:`CanController.can_link`, and the controller calls
:meth:`CanLink.request` whenever it has something new to send (or its mode or bit rate changed).

The medium pulls the frame to transmit at each start of frame
(:meth:`CanController.can_next_frame`), so a controller's internal priority choice happens at the
right moment, as on silicon."""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from firmware_sim.bus.confinement import FaultConfinement
    from firmware_sim.bus.frame import CanFrame


class NodeMode(Enum):
    """How a controller takes part in bus traffic right now."""

    OFF = "off"
    """Not on the wire: Configuration or Loopback mode (TXCAN recessive, RXCAN ignored)."""
    SLEEP = "sleep"
    """Not on the wire, but bus activity may wake it (MCP2515 Sleep mode)."""
    LISTEN = "listen"
    """Receives every valid frame, never acknowledges, never transmits, never flags errors."""
    ACTIVE = "active"
    """Normal operation: transmits, receives, acknowledges, flags errors."""


class TxOutcome(Enum):
    """What became of a transmission attempt."""

    SUCCESS = "success"
    """Sent and acknowledged without error up to the end of EOF."""
    LOST_ARBITRATION = "lost-arbitration"
    """Another node won arbitration; the controller became a receiver (MCP2515: MLOA)."""
    ERROR = "error"
    """An error frame ended the attempt (bit, stuff, form, CRC or ACK error; MCP2515: TXERR)."""


class CanLink(Protocol):
    """What a controller may ask of the bus it is attached to."""

    def request(self) -> None:
        """The controller has a new pending transmission, or its mode or bit rate changed.

        A controller must call this after *every* change of :meth:`CanController.can_mode` or
        :meth:`CanController.can_bit_time_ns`: the medium reads both only then.
        """


class CanController(Protocol):
    """The CAN side of a controller, as a medium drives it. All times come from the bus's clock."""

    @property
    def confinement(self) -> FaultConfinement:
        """The node's error counters (the medium applies the CAN fault-confinement rules)."""
        ...

    def can_mode(self) -> NodeMode:
        """How the controller takes part in traffic now."""
        ...

    def can_bit_time_ns(self) -> int | None:
        """The controller's nominal bit time in ns (from its bit-timing registers), or None when its
        bit timing is not set up."""
        ...

    def can_next_frame(self) -> CanFrame | None:
        """At a start of frame: the frame the controller begins to send now, or None.

        The controller snapshots the frame and considers it in flight until
        :meth:`can_tx_outcome` is called.
        """
        ...

    def can_tx_outcome(self, outcome: TxOutcome) -> None:
        """The end of the attempt started by the last :meth:`can_next_frame`."""
        ...

    def can_tx_pending(self) -> bool:
        """True while the controller has a frame waiting to be sent (asked after each attempt)."""
        ...

    def can_frame_seen(self, frame: CanFrame) -> None:
        """A frame another node sent arrived without error (end of frame)."""
        ...

    def can_rx_error(self) -> None:
        """The controller detected an error while receiving (MCP2515: MERRF)."""
        ...

    def can_bus_activity(self) -> None:
        """A start of frame on the bus while the controller is in :attr:`NodeMode.SLEEP`."""
        ...

    def can_link(self, link: CanLink | None) -> None:
        """Attached to ``link`` (None: detached)."""
        ...


class CanWire(Protocol):
    """What a board needs of the bus it plugs into: the modelled
    :class:`~firmware_sim.bus.medium.CanMedium` or a python-can channel
    (:class:`~firmware_sim.assembly.hand.PythonCanWire`)."""

    @property
    def bitrate(self) -> int:
        """The bus's nominal bit rate in bit/s."""
        ...

    def attach(self, controller: CanController, *, name: str) -> object:
        """Connect ``controller`` to the bus as node ``name`` (what it returns is the bus's own)."""
        ...

    def detach(self, name: str) -> None:
        """Disconnect node ``name``."""
        ...
