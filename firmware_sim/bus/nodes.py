"""Controllers the bus package provides itself: a gateway that injects frames, a babbling idiot.

Both implement :class:`~firmware_sim.bus.port.CanController` and take part in arbitration like
any attached chip.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable

from firmware_sim.bus.confinement import FaultConfinement
from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.port import CanLink, NodeMode, TxOutcome

log = logging.getLogger(__name__)


class GatewayNode:
    """A node that sends the frames it is given, in order, and reports what it receives.

    Used by the python-can bridge (frames from an outside bus enter the modelled medium here) and
    by log replay. It is an ideal controller: always error-active and on the medium's bit rate.

    :param on_frame: called with every frame another node sent.
    :param queue_limit: frames waiting to be sent before the oldest is dropped (counted in
        :attr:`overflows`).
    """

    def __init__(
        self,
        name: str = "gateway",
        *,
        on_frame: Callable[[CanFrame], None] | None = None,
        queue_limit: int = 10_000,
    ) -> None:
        self.name = name
        self._confinement = FaultConfinement()
        self._queue: deque[CanFrame] = deque()
        self._limit = queue_limit
        self._on_frame = on_frame
        self._link: CanLink | None = None
        self._in_flight = False
        self.sent = 0
        self.overflows = 0

    @property
    def confinement(self) -> FaultConfinement:
        """Counters (kept for the protocol; a gateway that errs still keeps sending)."""
        return self._confinement

    @property
    def queued(self) -> int:
        """Frames waiting to be sent."""
        return len(self._queue)

    def send(self, frame: CanFrame) -> None:
        """Queue ``frame`` for transmission on the medium."""
        if len(self._queue) >= self._limit:
            self._queue.popleft()
            self.overflows += 1
            log.warning("%s: TX queue full (%d); oldest frame dropped", self.name, self._limit)
        self._queue.append(frame)
        if self._link is not None:
            self._link.request()

    def can_mode(self) -> NodeMode:
        """Always on the bus."""
        return NodeMode.ACTIVE

    def can_bit_time_ns(self) -> int | None:
        """None: the gateway adopts the medium's bit rate."""
        return None

    def can_next_frame(self) -> CanFrame | None:
        """The oldest queued frame."""
        if self._in_flight or not self._queue:
            return None
        self._in_flight = True
        return self._queue[0]

    def can_tx_outcome(self, outcome: TxOutcome) -> None:
        """Drop the frame from the queue once sent; retry otherwise."""
        self._in_flight = False
        if outcome is TxOutcome.SUCCESS and self._queue:
            self._queue.popleft()
            self.sent += 1
        self._confinement.reset()  # an ideal gateway never goes error-passive

    def can_tx_pending(self) -> bool:
        """Frames are queued."""
        return bool(self._queue)

    def can_frame_seen(self, frame: CanFrame) -> None:
        """Report a frame from another node."""
        if self._on_frame is not None:
            self._on_frame(frame)

    def can_rx_error(self) -> None:
        """Nothing to do."""

    def can_bus_activity(self) -> None:
        """Never asleep."""

    def can_link(self, link: CanLink | None) -> None:
        """Remember the medium."""
        self._link = link
        self._in_flight = False


class BabblingNode:
    """A "babbling idiot": a node that sends the same frame back to back, for ever.

    With a low identifier it wins every arbitration and starves every other node; this is the
    fault CAN's error confinement cannot contain, because the frames are valid.
    """

    def __init__(self, frame: CanFrame, name: str = "babbler") -> None:
        self.name = name
        self.frame = frame
        self._confinement = FaultConfinement()
        self._in_flight = False
        self.sent = 0

    @property
    def confinement(self) -> FaultConfinement:
        """Its error counters (it obeys CAN fault confinement like any controller)."""
        return self._confinement

    def can_mode(self) -> NodeMode:
        """On the bus."""
        return NodeMode.ACTIVE

    def can_bit_time_ns(self) -> int | None:
        """Adopts the medium's bit rate."""
        return None

    def can_next_frame(self) -> CanFrame | None:
        """Always the same frame."""
        if self._in_flight:
            return None
        self._in_flight = True
        return self.frame

    def can_tx_outcome(self, outcome: TxOutcome) -> None:
        """Count and go again."""
        self._in_flight = False
        if outcome is TxOutcome.SUCCESS:
            self.sent += 1

    def can_tx_pending(self) -> bool:
        """Always."""
        return True

    def can_frame_seen(self, frame: CanFrame) -> None:
        """Ignores everything."""

    def can_rx_error(self) -> None:
        """Ignores errors."""

    def can_bus_activity(self) -> None:
        """Never asleep."""

    def can_link(self, link: CanLink | None) -> None:
        """Nothing to remember: the medium polls it at every start of frame."""
        self._in_flight = False
