"""Time for the simulator: a virtual or real-time :class:`Clock` and its scheduler.

Firmware, plant and bus code never call :func:`time.time` or :func:`time.sleep`; they are handed a
clock and schedule their work on it:

* :class:`VirtualClock` — deterministic simulated time (``advance``, ``run_until``);
* :class:`RealTimeClock` — the same schedule paced to the wall clock (``run``, ``run_forever``,
  ``stop``, ``call_soon_threadsafe``), with tick lateness in :class:`LatenessStats`.
"""

from firmware_sim.runtime.clock import NS_PER_S, Clock, Task, seconds_to_ns
from firmware_sim.runtime.lateness import LatenessStats, LatenessSummary
from firmware_sim.runtime.realtime import RealTimeClock
from firmware_sim.runtime.virtual import ClockReentryError, VirtualClock

__all__ = [
    "NS_PER_S",
    "Clock",
    "ClockReentryError",
    "LatenessStats",
    "LatenessSummary",
    "RealTimeClock",
    "Task",
    "VirtualClock",
    "seconds_to_ns",
]
