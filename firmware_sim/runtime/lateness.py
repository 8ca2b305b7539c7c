"""Lateness statistics of a real-time clock: how long after its deadline each tick started."""

from __future__ import annotations

from array import array
from dataclasses import dataclass
from typing import Any

NS_PER_S = 1_000_000_000

LATE_TICK_S = 0.0005
"""A tick that starts later than this after its deadline counts as late (``late_ticks``), s.
An assumption: half of the boards' 1 ms period, the p99 bound the real-time clock aims at."""
LATE_TICK_NS = round(LATE_TICK_S * NS_PER_S)


@dataclass(frozen=True)
class LatenessSummary:
    """A snapshot of :class:`LatenessStats`, in seconds."""

    count: int
    p50: float
    p99: float
    max: float
    missed_ticks: int
    slipped_s: float = 0.0
    late_ticks: int = 0


class LatenessStats:
    """Lateness of ticks (start time minus deadline), in seconds.

    ``p50`` and ``p99`` are computed over the most recent ``window`` samples (default 65,536,
    about a minute of a 1 kHz task) so that memory stays bounded in a long run; ``max`` and
    ``count`` cover every sample. ``missed_ticks`` counts missed deadlines: periodic ticks that
    started more than a whole period late (they still ran, in order). ``slipped_ns`` is the time
    the whole simulation slipped against the wall clock to stay within its allowed lag.
    ``late_ticks`` counts ticks that started more than :data:`LATE_TICK_S` late. The largest
    lateness since the last :meth:`take_window_max` is kept too (a per-test figure).

    The window is a ring of 64-bit integers allocated whole at construction (512 KiB for the
    default), so the memory it takes is flat from the first tick: a window of Python ints filling
    up grew a real-time hand's memory by about 0.5 MiB/s for its first minute (17 such stats, one
    per periodic task), which long runs' memory checks could not tell from a leak.
    """

    def __init__(self, window: int = 65_536) -> None:
        if window <= 0:
            raise ValueError(f"window must be positive, got {window}")
        # a ring of the latest samples in a machine-int array: percentiles read it in place
        # (numpy.frombuffer), so asking for them holds the GIL for well under a millisecond
        self._window = window
        self._ring = array("q", bytes(8 * window))
        self._next = 0
        self._filled = 0
        self.count = 0
        self._max_ns = 0
        self.missed_ticks = 0
        self.slipped_ns = 0
        self.late_ticks = 0
        self._window_max_ns = 0

    def record_ns(self, lateness_ns: int) -> None:
        """Add one sample (negative values, i.e. early starts, count as 0)."""
        lateness_ns = max(lateness_ns, 0)
        i = self._next
        self._ring[i] = lateness_ns
        i += 1
        if i == self._window:
            i = 0
        self._next = i
        if self._filled < self._window:
            self._filled += 1
        self.count += 1
        if lateness_ns > self._window_max_ns:
            self._window_max_ns = lateness_ns
            self._max_ns = max(self._max_ns, lateness_ns)
        if lateness_ns > LATE_TICK_NS:
            self.late_ticks += 1

    def take_window_max(self) -> float:
        """The largest lateness (s) since the previous call (or the start); starts a new window."""
        out, self._window_max_ns = self._window_max_ns, 0
        return out / NS_PER_S

    def _array(self) -> Any:
        import numpy as np

        return np.frombuffer(self._ring, dtype=np.int64)[: self._filled]

    def _percentile(self, q: float) -> float:
        if not self._filled:
            return 0.0
        import numpy as np

        return float(np.percentile(self._array(), q)) / NS_PER_S

    @property
    def p50(self) -> float:
        """Median lateness in seconds (0.0 with no samples)."""
        return self._percentile(50.0)

    @property
    def p99(self) -> float:
        """99th-percentile lateness in seconds (0.0 with no samples)."""
        return self._percentile(99.0)

    @property
    def max(self) -> float:
        """Largest lateness seen, in seconds."""
        return self._max_ns / NS_PER_S

    def summary(self) -> LatenessSummary:
        """All figures at once (one percentile pass)."""
        if self._filled:
            import numpy as np

            arr = self._array()
            p50, p99 = (float(v) / NS_PER_S for v in np.percentile(arr, [50.0, 99.0]))
        else:
            p50 = p99 = 0.0
        return LatenessSummary(
            self.count,
            p50,
            p99,
            self.max,
            self.missed_ticks,
            self.slipped_ns / NS_PER_S,
            self.late_ticks,
        )

    def reset(self) -> None:
        """Forget every sample."""
        self._next = 0
        self._filled = 0
        self.count = 0
        self._max_ns = 0
        self.missed_ticks = 0
        self.slipped_ns = 0
        self.late_ticks = 0
        self._window_max_ns = 0

    def __repr__(self) -> str:
        s = self.summary()
        return (
            f"<LatenessStats n={s.count} p50={s.p50 * 1e3:.3f} ms p99={s.p99 * 1e3:.3f} ms "
            f"max={s.max * 1e3:.3f} ms late={s.late_ticks} missed={s.missed_ticks} "
            f"slipped={s.slipped_s * 1e3:.1f} ms>"
        )
