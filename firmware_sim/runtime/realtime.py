"""Real time: the virtual clock's schedule paced to the wall clock, with tick lateness measured.

The clock keeps **one simulated timeline** for every board, exactly as virtual time does: work runs
in due order, each callback sees ``now`` equal to its own due time, and the loop sleeps until the
wall clock reaches the next due time. When the machine is briefly too slow, the schedule runs late
and catches up without sleeping (lateness is recorded); when it falls further behind than
:data:`DEFAULT_MAX_LAG_S`, the whole simulation *slips*: the wall clock's mapping moves by the
excess, as if the hand had paused for that long, and no tick of any board is lost. Skipping ticks
per task instead would let one board's 1 kHz loop fall silent while another's supervision timers
keep running, which no real hand does (the main board would then report healthy fingers as not
answering).
"""

from __future__ import annotations

import threading
import time
from collections import deque

from firmware_sim.runtime.clock import Callback, Clock, Task, seconds_to_ns
from firmware_sim.runtime.lateness import LatenessStats
from firmware_sim.runtime.virtual import ClockReentryError

DEFAULT_SPIN_S = 0.00005
"""Busy-wait for the last 0.05 ms before each deadline (see :class:`RealTimeClock`).

The clock thread sets its timer slack to :data:`TIMER_SLACK_NS` (Linux ``PR_SET_TIMERSLACK``), so
a timed wait wakes within some tens of µs of its time instead of the default 50 µs slack plus
the scheduler's; the short spin covers the rest. Measured on the project's 2-vCPU machine for a
1 kHz task: the old 0.2 ms spin with the default slack took about 12–20 % of a core for the
spinning alone; 0.05 ms with a 1 µs slack about 5 %, with the same median lateness (a few µs).
An assumption tuned for this machine; pass ``spin_s=0`` to never spin.
"""

TIMER_SLACK_NS = 1000
"""The clock thread's timer slack, ns (Linux; elsewhere the platform's own)."""


DEFAULT_MAX_LAG_S = 0.05
"""How far the simulation may run behind the wall clock before it slips (seconds).

An assumption: 50 ms lets a loaded machine's scheduling hiccups be caught up (a burst of late
ticks, all in order) while keeping the host's view of the hand within a few report periods of
wall time.
"""


class RealTimeClock(Clock):
    """The scheduler of :class:`~firmware_sim.runtime.clock.Clock`, paced to the wall clock.

    :param seed: seed of :attr:`rng` and of every :meth:`child_rng` stream.
    :param spin_s: how long before a deadline the loop stops sleeping and busy-waits
        (seconds; see :data:`DEFAULT_SPIN_S`).
    :param max_lag_s: how far the simulation may fall behind the wall clock before it slips
        (seconds; see :data:`DEFAULT_MAX_LAG_S`).
    :param priority: ask for this ``SCHED_FIFO`` priority (1–99) for the thread that runs the
        clock, so other processes on a busy machine cannot delay its ticks (a real board has its
        own CPU); needs ``CAP_SYS_NICE`` (else it runs at normal priority, said in
        :attr:`scheduling`). None: normal scheduling.

    Time runs only while :meth:`run` (or :meth:`run_forever`) executes on some thread, and it is
    measured with :func:`time.perf_counter_ns`: between runs the clock stands still, so a setup
    phase or a pause in a test does not turn into a burst of late ticks. Each periodic tick's
    lateness (wall time at its start minus its due time) goes into :attr:`lateness` and the
    task's own :attr:`Task.lateness`; a tick that starts more than a whole period late counts as
    a missed deadline (``missed_ticks``), but it still runs, in order: simulated time never
    skips. Time slipped to stay within ``max_lag_s`` of the wall clock is in
    :attr:`LatenessStats.slipped_s`.

    Thread safety: :meth:`call_soon_threadsafe`, :meth:`stop` and the ``call_*`` methods may be
    called from any thread; every callback runs on the thread inside :meth:`run`. An exception
    raised by a callback ends :meth:`run` and propagates to its caller (the schedule stays intact,
    so ``run`` may be called again).
    """

    def __init__(
        self,
        seed: int = 0,
        *,
        spin_s: float = DEFAULT_SPIN_S,
        max_lag_s: float = DEFAULT_MAX_LAG_S,
        priority: int | None = None,
    ) -> None:
        super().__init__(seed)
        self.priority = priority
        """Real-time (``SCHED_FIFO``) priority the thread running the clock asks for, or None."""
        self.scheduling = "normal"
        """How the clock's thread is scheduled, in words (set when :meth:`run` starts)."""
        self._tuned_threads: set[int] = set()
        if spin_s < 0:
            raise ValueError(f"spin_s must not be negative, got {spin_s}")
        if max_lag_s <= 0:
            raise ValueError(f"max_lag_s must be positive, got {max_lag_s}")
        self._spin_ns = seconds_to_ns(spin_s)
        self._max_lag_ns = seconds_to_ns(max_lag_s)
        self._sim_ns = 0
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._dirty = False
        self._stop_requested = False
        self._soon: deque[Callback] = deque()
        self._running = False
        self._offset_ns = 0
        self.lateness = LatenessStats()

    def set_spin(self, spin_s: float) -> None:
        """Change the busy-wait before each deadline (s; see :data:`DEFAULT_SPIN_S`)."""
        if spin_s < 0:
            raise ValueError(f"spin_s must not be negative, got {spin_s}")
        self._spin_ns = seconds_to_ns(spin_s)

    @property
    def now_ns(self) -> int:
        """Nanoseconds of simulated time: the due time of the work running now.

        Inside a callback this is the callback's own due time (or, for work handed over with
        :meth:`call_soon_threadsafe`, the wall-clock time it was picked up, never past the next
        scheduled work), so every board sees one consistent timeline.
        """
        return self._sim_ns

    def _wall_ns(self) -> int:
        """The wall clock mapped onto simulated time (runs only inside :meth:`run`)."""
        return time.perf_counter_ns() - self._offset_ns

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
        # Called with self._lock held (from _pop_due): the base schedule, never skipping a tick.
        Clock._reschedule(self, task)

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
            self._offset_ns = time.perf_counter_ns() - self._sim_ns
            self._running = True
        tid = threading.get_ident()
        if tid not in self._tuned_threads:
            self._tuned_threads.add(tid)
            self.scheduling = tune_thread(self.priority)
        end_ns = None if duration_s is None else self._sim_ns + seconds_to_ns(duration_s)
        try:
            self._loop(end_ns)
        finally:
            with self._lock:
                self._running = False

    def _catch_up_to(self, limit_ns: int | None) -> int:
        """Move simulated time up to the wall clock (not past ``limit_ns``); return wall time."""
        wall = self._wall_ns()
        target = wall if limit_ns is None else min(wall, limit_ns)
        self._sim_ns = max(self._sim_ns, target)
        return wall

    def _loop(self, end_ns: int | None) -> None:
        lock = self._lock
        stats = self.lateness
        while True:
            with lock:
                if self._stop_requested:
                    self._stop_requested = False
                    return
                soon = list(self._soon)
                self._soon.clear()
                nxt = self.next_due_ns()
            # the next point of simulated time that matters: the next due work, or the end
            limit = nxt if end_ns is None or (nxt is not None and nxt < end_ns) else end_ns
            if soon:
                self._catch_up_to(limit)
                for cb in soon:
                    cb()
                continue
            if end_ns is not None and self._sim_ns >= end_ns and (nxt is None or nxt > end_ns):
                return
            wall = self._wall_ns()
            if limit is None or limit > wall:
                self._catch_up_to(limit)
                self._wait_until(limit)
                continue
            if nxt is None or limit != nxt:
                self._sim_ns = limit  # the end of the run, with nothing due before it
                continue
            with lock:
                popped = self._pop_due(nxt)
            if popped is None:
                continue
            due, task = popped
            self._sim_ns = max(self._sim_ns, due)
            late = wall - due
            if late > self._max_lag_ns:
                # Too far behind to catch up: the whole simulation slips (no tick is lost).
                slip = late - self._max_lag_ns
                self._offset_ns += slip
                stats.slipped_ns += slip
                late = self._max_lag_ns
            if task.period_ns is not None:
                missed = late > task.period_ns
                stats.record_ns(late)
                stats.missed_ticks += missed
                if task.lateness is not None:
                    task.lateness.record_ns(late)
                    task.lateness.missed_ticks += missed
            task.runs += 1
            task.callback()

    def _wait_until(self, target_ns: int | None) -> None:
        """Sleep until ``target_ns`` (or until woken by new work), spinning the last ``spin_s``."""
        sleep_ns = None if target_ns is None else target_ns - self._spin_ns - self._wall_ns()
        if sleep_ns is None or sleep_ns > 0:
            with self._lock:
                if not self._dirty:
                    self._wake.wait(None if sleep_ns is None else sleep_ns / 1e9)
                self._dirty = False
            return
        assert target_ns is not None
        while self._wall_ns() < target_ns:
            if self._dirty:
                with self._lock:
                    self._dirty = False
                return


def tune_thread(priority: int | None, *, inherit: bool = False) -> str:
    """Prepare the calling thread to run a real-time clock: a 1 µs timer slack (Linux) and, with
    ``priority``, ``SCHED_FIFO`` at that priority where the process may have it. With
    ``inherit`` the threads it starts later get the same scheduling (a program that runs the
    clock makes every thread that may hold the GIL real-time, so none can be preempted by
    another process while the clock waits for the GIL); otherwise they run normally.

    :returns: how the thread is now scheduled, in words (for logs and the control channel).
    """
    import logging
    import os
    import sys

    log = logging.getLogger(__name__)
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(29, TIMER_SLACK_NS, 0, 0, 0)  # PR_SET_TIMERSLACK
        except (OSError, AttributeError):
            log.debug("timer slack left at the default")
    if priority is None:
        return "normal"
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None:
        return "normal (no SCHED_FIFO on this platform)"
    try:
        policy = os.SCHED_FIFO | (0 if inherit else getattr(os, "SCHED_RESET_ON_FORK", 0))
        setter(0, policy, os.sched_param(priority))
    except (OSError, ValueError) as exc:
        log.info("real-time priority %d refused (%s): normal scheduling", priority, exc)
        return f"normal (SCHED_FIFO {priority} refused: {exc})"
    return f"SCHED_FIFO {priority}"
