"""Bus statistics: frames, bits, load, errors, arbitration, per node."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class NodeStatistics:
    """What one attached node did on the bus."""

    tx_frames: int = 0
    """Frames it sent successfully."""
    rx_frames: int = 0
    """Valid frames delivered to it (before its own acceptance filtering)."""
    tx_errors: int = 0
    """Attempts of its own that ended in an error frame."""
    rx_errors: int = 0
    """Errors it detected while receiving."""
    arbitration_lost: int = 0
    tx_bits: int = 0
    """Bits of its successful frames (stuffing and intermission included)."""
    dropped: int = 0
    """Frames a drop fault kept from it."""


@dataclass
class BusStatistics:
    """Totals for the shared wire since :meth:`reset` (or since the medium was made).

    ``bits`` and ``busy_ns`` count everything that occupied the wire — frames and error frames —
    and give :meth:`load`.
    """

    started_ns: int = 0
    frames: int = 0
    error_frames: int = 0
    bits: int = 0
    busy_ns: int = 0
    arbitration_losses: int = 0
    corrupted: int = 0
    dropped: int = 0
    per_node: dict[str, NodeStatistics] = field(default_factory=dict)

    def load(self, now_ns: int) -> float:
        """Fraction of the time since :attr:`started_ns` the wire was busy (0..1)."""
        elapsed = now_ns - self.started_ns
        return self.busy_ns / elapsed if elapsed > 0 else 0.0

    def reset(self, now_ns: int) -> None:
        """Start counting afresh at ``now_ns`` (per-node counts too)."""
        self.started_ns = now_ns
        self.frames = self.error_frames = self.bits = self.busy_ns = 0
        self.arbitration_losses = self.corrupted = self.dropped = 0
        for name in self.per_node:
            self.per_node[name] = NodeStatistics()

    def as_dict(self) -> dict[str, object]:
        """Plain data (for JSON reports)."""
        return asdict(self)
