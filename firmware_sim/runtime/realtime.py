"""Real time: the virtual clock's schedule paced to the wall clock, with tick lateness measured."""

from __future__ import annotations

import threading
import time
from collections import deque

from firmware_sim.runtime.clock import Callback, Clock, Task, seconds_to_ns
from firmware_sim.runtime.lateness import LatenessStats
from firmware_sim.runtime.virtual import ClockReentryError

DEFAULT_SPIN_S = 0.0002
"""Busy-wait for the last 0.2 ms before each deadline (see :class:`RealTimeClock`).

Measured on the project's 2-vCPU machine for a 1 kHz task: a plain timed wait (``Condition.wait`` /
``time.sleep``) starts ticks about 0.1 ms late at the median and 0.2–0.5 ms at p99; sleeping until
0.2 ms before the deadline and spinning the rest brings p99 to about 0.05 ms at the cost of about
20 % of one core. An assumption tuned for this machine; pass ``spin_s=0`` to never spin.
"""


class RealTimeClock(Clock):
    """The scheduler of :class:`~firmware_sim.runtime.clock.Clock`, paced to the wall clock.

    :param seed: seed of :attr:`rng` and of every :meth:`child_rng` stream.
    :param spin_s: how long before a deadline the loop stops sleeping and busy-waits
        (seconds; see :data:`DEFAULT_SPIN_S`).

    Time runs only while :meth:`run` (or :meth:`run_forever`) executes on some thread, and it is
    measured with :func:`time.perf_counter_ns`: between runs the clock stands still, so a setup
    phase or a pause in a test does not turn into a burst of late ticks. Each periodic tick's
    lateness (start minus deadline) goes into :attr:`lateness` and the task's own
    :attr:`Task.lateness`; a periodic task that falls more than a whole period behind skips the
    ticks it missed (counted as ``missed_ticks``) and carries on on its grid.

    Thread safety: :meth:`call_soon_threadsafe`, :meth:`stop` and the ``call_*`` methods may be
    called from any thread; every callback runs on the thread inside :meth:`run`. An exception
    raised by a callback ends :meth:`run` and propagates to its caller (the schedule stays intact,
    so ``run`` may be called again).
    """

    def __init__(self, seed: int = 0, *, spin_s: float = DEFAULT_SPIN_S) -> None:
        super().__init__(seed)
        if spin_s < 0:
            raise ValueError(f"spin_s must not be negative, got {spin_s}")
        self._spin_ns = seconds_to_ns(spin_s)
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._dirty = False
        self._stop_requested = False
        self._soon: deque[Callback] = deque()
        self._running = False
        self._frozen_ns = 0
        self._offset_ns = 0
        self.lateness = LatenessStats()

    @property
    def now_ns(self) -> int:
        """Nanoseconds of clock time: wall time elapsed inside :meth:`run` calls so far."""
        if self._running:
            return time.perf_counter_ns() - self._offset_ns
        return self._frozen_ns

    @property
    def running(self) -> bool:
        """True while :meth:`run` executes."""
        return self._running

    # ---- thread-safe entry points -------------------------------------------------------------

    def call_soon_threadsafe(self, callback: Callback) -> None:
        """Run ``callback()`` on the clock's thread as soon as possible (FIFO among such calls).

        Safe to call from any thread (e.g. a TCP server thread handing a received command to the
        firmware). Calls made while the clock is not running run when :meth:`run` next starts.
        """
        with self._lock:
            self._soon.append(callback)
            self._dirty = True
            self._wake.notify()

    def stop(self) -> None:
        """Ask :meth:`run` to return after the callback it is running (thread-safe).

        A stop requested while the clock is not running makes the next :meth:`run` return at once.
        """
        with self._lock:
            self._stop_requested = True
            self._dirty = True
            self._wake.notify()

    def _schedule(self, task: Task) -> None:
        if task.period_ns is not None and task.lateness is None:
            task.lateness = LatenessStats()
        with self._lock:
            super()._schedule(task)
            self._dirty = True
            self._wake.notify()

    def _reschedule(self, task: Task) -> None:
        # Called with self._lock held (from _pop_due). Skip ticks already missed entirely.
        if task.period_ns is None:
            task.next_due_ns = None
            return
        task.tick += 1
        due = task.phase_ns + task.tick * task.period_ns
        now = self.now_ns
        if due <= now:
            caught_up = (now - task.phase_ns) // task.period_ns + 1
            missed = caught_up - task.tick
            task.tick = caught_up
            due = task.phase_ns + caught_up * task.period_ns
            self.lateness.missed_ticks += missed
            if task.lateness is not None:
                task.lateness.missed_ticks += missed
        task.next_due_ns = due
        Clock._schedule(self, task)

    # ---- the loop -----------------------------------------------------------------------------

    def run_forever(self) -> None:
        """Run until :meth:`stop` is called (from a callback or another thread)."""
        self.run(None)

    def run(self, duration_s: float | None = None) -> None:
        """Run scheduled work in real time for ``duration_s`` s of clock time, or until stopped.

        :param duration_s: how long to run (None: until :meth:`stop`).
        :raises ClockReentryError: when the clock is already running.
        """
        if duration_s is not None and duration_s < 0:
            raise ValueError(f"duration must not be negative, got {duration_s} s")
        with self._lock:
            if self._running:
                raise ClockReentryError("RealTimeClock.run called while it is already running")
            self._offset_ns = time.perf_counter_ns() - self._frozen_ns
            self._running = True
        end_ns = None if duration_s is None else self._frozen_ns + seconds_to_ns(duration_s)
        try:
            self._loop(end_ns)
        finally:
            with self._lock:
                self._frozen_ns = time.perf_counter_ns() - self._offset_ns
                self._running = False

    def _loop(self, end_ns: int | None) -> None:
        lock = self._lock
        while True:
            with lock:
                if self._stop_requested:
                    self._stop_requested = False
                    return
                soon = list(self._soon)
                self._soon.clear()
            if soon:
                for cb in soon:
                    cb()
                continue
            now = self.now_ns
            if end_ns is not None and now >= end_ns:
                return
            with lock:
                nxt = self.next_due_ns()
            target = nxt
            if end_ns is not None and (target is None or target > end_ns):
                target = end_ns
            if target is None or target > now:
                self._wait_until(target)
                continue
            with lock:
                popped = self._pop_due(now)
            if popped is None:
                continue
            due, task = popped
            if task.period_ns is not None:
                late = self.now_ns - due
                self.lateness.record_ns(late)
                if task.lateness is not None:
                    task.lateness.record_ns(late)
            task.runs += 1
            task.callback()

    def _wait_until(self, target_ns: int | None) -> None:
        """Sleep until ``target_ns`` (or until woken by new work), spinning the last ``spin_s``."""
        sleep_ns = None if target_ns is None else target_ns - self._spin_ns - self.now_ns
        if sleep_ns is None or sleep_ns > 0:
            with self._lock:
                if not self._dirty:
                    self._wake.wait(None if sleep_ns is None else sleep_ns / 1e9)
                self._dirty = False
            return
        assert target_ns is not None
        while self.now_ns < target_ns:
            if self._dirty:
                with self._lock:
                    self._dirty = False
                return
