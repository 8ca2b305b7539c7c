"""The Bus page's server side: the internal CAN traffic, decoded with the project's DBC.

The host link carries no CAN frames, so the studio sees the bus only where the target exposes it:
a *bus source* feeds :meth:`BusMonitor.on_message` with every frame (python-can
:class:`can.Message` objects, error frames included) and, optionally, reports each node's error
state. Today the in-process emulator of ``python -m tools.studio --in-process`` is such a source;
for ``dorahand-sim`` in its own process and for the real hand there is none yet, and the page
says "not available for this target".

:meth:`BusMonitor.on_message` runs on the source's thread (the emulator's clock thread) and only
counts (no decoding there); :meth:`snapshot` decodes the latest frame of each message kind with
cantools and the project's DBC (:func:`protocol.can.dbc.build_database`) and gives the bus load
per message kind over the last :data:`WINDOW_S` of *bus* time (the frames' own timestamps, so an
emulator running slower than real time still shows the load its bus carries; unstuffed frame
lengths, interframe space included: :func:`protocol.can.busload.frame_bits`).
"""

from __future__ import annotations

import collections
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from protocol.can.busload import frame_bits

__all__ = ["WINDOW_S", "BusMonitor"]

WINDOW_S = 1.0
"""Rates and loads are taken over at least this long of bus time, s."""

RECENT = 30
"""Latest frames kept for the page's frame list."""


@dataclass
class _Kind:
    count: int = 0
    bits: int = 0
    dlc: int = 0
    extended: bool = False
    data: bytes = b""
    timestamp: float = 0.0


class BusMonitor:
    """Counts a CAN bus's frames per arbitration id and decodes them on demand.

    :param bitrate: the bus's bit rate, bit/s (for the load).
    :param nodes: returns each node's ``{"name", "state", "tec", "rec"}`` (None: not known).
    :param source: what the page says the frames come from.
    """

    def __init__(
        self,
        bitrate: int,
        *,
        nodes: Callable[[], list[dict[str, Any]]] | None = None,
        source: str = "",
    ) -> None:
        if bitrate <= 0:
            raise ValueError(f"bit rate must be positive, got {bitrate!r}")
        self.bitrate = bitrate
        self.source = source
        self._nodes = nodes
        self._lock = threading.Lock()
        self._kinds: dict[int, _Kind] = {}
        self._recent: collections.deque[tuple[float, int, bytes]] = collections.deque(maxlen=RECENT)
        self.error_frames = 0
        self.frames = 0
        self._db: Any = None
        self._now = 0.0
        """The latest frame's timestamp, s (bus time)."""
        self._window: tuple[float | None, dict[int, tuple[int, int]], int] = (None, {}, 0)
        self._rates: dict[int, tuple[float, float]] = {}
        self._error_rate = 0.0

    def on_message(self, msg: Any) -> None:
        """Count one frame (a :class:`can.Message`); cheap, for the source's thread."""
        with self._lock:
            self._now = max(self._now, float(msg.timestamp))
            if msg.is_error_frame:
                self.error_frames += 1
                return
            dlc = min(8, len(msg.data))
            kind = self._kinds.get(msg.arbitration_id)
            if kind is None:
                kind = self._kinds[msg.arbitration_id] = _Kind(dlc=dlc, extended=msg.is_extended_id)
            kind.count += 1
            kind.bits += frame_bits(dlc, worst_case=False, extended=msg.is_extended_id)
            kind.dlc = dlc
            kind.data = bytes(msg.data)
            kind.timestamp = float(msg.timestamp)
            self.frames += 1
            self._recent.append((float(msg.timestamp), msg.arbitration_id, bytes(msg.data)))

    def _database(self) -> Any:  # cantools is imported only when the page asks
        if self._db is None:
            from protocol.can.dbc import build_database

            self._db = build_database()
        return self._db

    def _decode(self, arbitration_id: int, data: bytes) -> tuple[str, dict[str, Any] | str]:
        from cantools.database.errors import DecodeError

        db = self._database()
        try:
            message = db.get_message_by_frame_id(arbitration_id)
        except KeyError:
            return f"0x{arbitration_id:03X}", "not in the DBC"
        try:
            signals = message.decode(data, decode_choices=False)
        except (DecodeError, ValueError, KeyError, IndexError) as exc:  # a bad payload
            return message.name, f"undecodable: {exc}"
        return message.name, {
            k: (float(v) if isinstance(v, int | float) else str(v)) for k, v in signals.items()
        }

    def _update_rates(self) -> None:
        t0, counts0, errors0 = self._window
        with self._lock:
            now = self._now
            counts = {i: (k.count, k.bits) for i, k in self._kinds.items()}
            errors = self.error_frames
        if t0 is None:
            self._window = (now, counts, errors)
            return
        elapsed = now - t0
        if elapsed < WINDOW_S:
            return
        self._rates = {}
        for i, (c, b) in counts.items():
            c0, b0 = counts0.get(i, (0, 0))
            self._rates[i] = ((c - c0) / elapsed, (b - b0) / elapsed)
        self._error_rate = (errors - errors0) / elapsed
        self._window = (now, counts, errors)

    def snapshot(self) -> dict[str, Any]:
        """What the page shows: per message kind (name, id, count, rate, load, latest decoded
        signals), the total load, error frames, each node's error state, the latest frames."""
        self._update_rates()
        with self._lock:
            kinds = {i: _Kind(**vars(k)) for i, k in self._kinds.items()}
            recent = list(self._recent)
            frames, errors = self.frames, self.error_frames
        messages = []
        total_bits = 0.0
        for arbitration_id in sorted(kinds):
            k = kinds[arbitration_id]
            rate, bits = self._rates.get(arbitration_id, (0.0, 0.0))
            total_bits += bits
            name, signals = self._decode(arbitration_id, k.data)
            messages.append(
                {
                    "id": arbitration_id,
                    "name": name,
                    "count": k.count,
                    "rate_hz": rate,
                    "load_pct": 100.0 * bits / self.bitrate,
                    "dlc": k.dlc,
                    "data": k.data.hex(" "),
                    "signals": signals,
                }
            )
        frames_out = []
        for ts, arbitration_id, data in recent[-RECENT:]:
            name, signals = self._decode(arbitration_id, data)
            frames_out.append(
                {
                    "t": ts,
                    "id": arbitration_id,
                    "name": name,
                    "data": data.hex(" "),
                    "signals": signals,
                }
            )
        nodes = self._nodes() if self._nodes is not None else None
        return {
            "available": True,
            "source": self.source,
            "bitrate": self.bitrate,
            "frames": frames,
            "error_frames": errors,
            "error_frames_per_s": self._error_rate,
            "load_pct": 100.0 * total_bits / self.bitrate,
            "messages": messages,
            "nodes": nodes,
            "recent": frames_out,
        }
