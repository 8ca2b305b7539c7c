"""Virtual time: runs as fast as the CPU allows, fully deterministic for a given seed."""

from __future__ import annotations

import heapq

from mypy_extensions import mypyc_attr

from firmware_sim.runtime.clock import NS_PER_S, Clock, seconds_to_ns


@mypyc_attr(native_class=False)
class ClockReentryError(RuntimeError):
    """``advance``/``run_until`` was called from inside a callback the clock is running."""


class VirtualClock(Clock):
    """Simulated time that moves only when told to, jumping from one scheduled call to the next.

    :param seed: seed of :attr:`rng` and of every :meth:`child_rng` stream.

    ``advance(seconds)`` runs every call due up to ``now + seconds`` in time order (ties: lower
    priority value, then creation order), setting :attr:`now` to each call's due time while it
    runs, and leaves ``now`` at the target. Work that a callback schedules inside the window runs
    in the same ``advance``.

    >>> clock = VirtualClock()
    >>> ticks = []
    >>> _ = clock.call_every(0.001, lambda: ticks.append(clock.now), name="sampler")
    >>> clock.advance(1.0)
    >>> len(ticks), ticks[-1]
    (1001, 1.0)
    """

    def __init__(self, seed: int = 0) -> None:
        super().__init__(seed)
        self._now_ns = 0
        self._running = False

    @property
    def now_ns(self) -> int:
        """Current simulated time in integer nanoseconds."""
        return self._now_ns

    @property
    def now(self) -> float:
        """Current simulated time in seconds (read tens of thousands of times per simulated
        second: one property instead of two)."""
        return self._now_ns / NS_PER_S

    def advance(self, seconds: float) -> None:
        """Run every scheduled call due up to ``now + seconds`` and move ``now`` there.

        :raises ValueError: for a negative ``seconds``.
        :raises ClockReentryError: when called from inside one of this clock's callbacks.
        """
        if seconds < 0:
            raise ValueError(f"cannot advance a clock by a negative time ({seconds} s)")
        self.run_until_ns(self._now_ns + seconds_to_ns(seconds))

    def advance_ns(self, ns: int) -> None:
        """:meth:`advance` by an integer number of nanoseconds."""
        if ns < 0:
            raise ValueError(f"cannot advance a clock by a negative time ({ns} ns)")
        self.run_until_ns(self._now_ns + ns)

    def run_until(self, t: float) -> None:
        """Run every scheduled call due up to clock time ``t`` (seconds) and set ``now = t``.

        :raises ValueError: when ``t`` lies in the past.
        """
        self.run_until_ns(seconds_to_ns(t))

    def run_until_ns(self, target_ns: int) -> None:
        """:meth:`run_until` with the target in integer nanoseconds."""
        if target_ns < self._now_ns:
            raise ValueError(
                f"cannot run a clock backwards: now is {self._now_ns} ns, target {target_ns} ns"
            )
        if self._running:
            raise ClockReentryError(
                "VirtualClock.advance/run_until called from inside a scheduled callback; "
                "schedule the follow-up work with call_later instead"
            )
        self._running = True
        heap = self._heap
        heappop, heapreplace = heapq.heappop, heapq.heapreplace
        try:
            while heap:
                entry = heap[0]
                due = entry[0]
                if due > target_ns:
                    break
                task = entry[3]
                if task.cancelled:
                    heappop(heap)
                    continue
                period = task.period_ns
                if period is None:
                    heappop(heap)
                    task.next_due_ns = None
                else:
                    # _reschedule inlined, with one heapreplace (one sift) instead of a pop and a
                    # push: about a dozen periodic tasks fall due every simulated millisecond.
                    # The heap's order is total (due, priority, seq), so what runs next is the
                    # same whatever the heap's layout.
                    tick = task.tick + 1
                    task.tick = tick
                    nxt = task.phase_ns + tick * period
                    task.next_due_ns = nxt
                    heapreplace(heap, (nxt, entry[1], entry[2], task))
                self._now_ns = due
                task.runs += 1
                task.callback()
            self._now_ns = target_ns
        finally:
            self._running = False

    def run_pending(self) -> None:
        """Run what is due at the current instant (callbacks scheduled with zero delay)."""
        self.run_until_ns(self._now_ns)
