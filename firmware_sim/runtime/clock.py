"""The clock and scheduler every model, board firmware and bus in the simulator runs on.

Nothing in ``firmware_sim`` calls :func:`time.time` or :func:`time.sleep`: it asks a :class:`Clock`.
Two implementations share one scheduling API:

* :class:`~firmware_sim.runtime.VirtualClock` — simulated time that jumps from one scheduled
  piece of work to the next, as fast as the CPU allows; the same seed and calls give the same run.
* :class:`~firmware_sim.runtime.RealTimeClock` — the same schedule paced to the wall clock, with the
  lateness of every periodic tick measured.

Time is kept as an integer count of nanoseconds (``now_ns``); ``now`` is that count in seconds. A
periodic task's *k*-th tick is due at exactly ``phase_ns + k * period_ns``, so a 1 ms task's 1000th
tick falls on t = 1.0 s with no accumulated float error, and a frame of 111 bit times at 1 Mbit/s
lasts exactly 111 000 ns.

Order of work that falls due at the same instant: lower ``priority`` value first, then the order
in which the tasks were created (the ``call_*`` call that made them). A periodic task keeps its
creation order for every tick.
"""

from __future__ import annotations

import hashlib
import heapq
import itertools
from collections.abc import Callable
from typing import TYPE_CHECKING

from firmware_sim.runtime.lateness import LatenessStats

if TYPE_CHECKING:
    import numpy as np

NS_PER_S = 1_000_000_000

Callback = Callable[[], object]
"""What the clock calls; a return value is ignored."""


def seconds_to_ns(seconds: float) -> int:
    """Seconds to the clock's integer nanoseconds, rounded to the nearest nanosecond."""
    return round(seconds * NS_PER_S)


class Task:
    """A scheduled piece of work: one-shot (``period_ns is None``) or periodic.

    Returned by :meth:`Clock.call_every`, :meth:`Clock.call_later` and :meth:`Clock.call_at`.
    ``runs`` counts how often the callback has been called; ``next_due_ns`` is the time of the next
    call (None once a one-shot task has run or the task was cancelled). On a real-time clock
    ``lateness`` holds this task's own lateness figures (it is None on a virtual clock).
    """

    __slots__ = (
        "_clock",
        "callback",
        "cancelled",
        "lateness",
        "name",
        "next_due_ns",
        "period_ns",
        "phase_ns",
        "priority",
        "runs",
        "seq",
        "tick",
    )

    def __init__(
        self,
        clock: Clock,
        callback: Callback,
        *,
        name: str,
        priority: int,
        seq: int,
        due_ns: int,
        period_ns: int | None = None,
        phase_ns: int = 0,
    ) -> None:
        self._clock = clock
        self.callback = callback
        self.name = name
        self.priority = priority
        self.seq = seq
        self.period_ns = period_ns
        self.phase_ns = phase_ns
        self.next_due_ns: int | None = due_ns
        self.tick = 0
        self.runs = 0
        self.cancelled = False
        self.lateness: LatenessStats | None = None

    @property
    def periodic(self) -> bool:
        """True for a task made by :meth:`Clock.call_every`."""
        return self.period_ns is not None

    @property
    def period(self) -> float | None:
        """The period in seconds (None for a one-shot task)."""
        return None if self.period_ns is None else self.period_ns / NS_PER_S

    def cancel(self) -> None:
        """Stop the task: its pending call (and, if periodic, every later one) will not run.

        Cancelling a task that already ran or was already cancelled does nothing. A task may cancel
        itself from inside its own callback.
        """
        self.cancelled = True
        self.next_due_ns = None

    def __repr__(self) -> str:
        kind = f"every {self.period_ns} ns" if self.period_ns is not None else "once"
        state = "cancelled" if self.cancelled else f"next at {self.next_due_ns} ns"
        return f"<Task {self.name!r} {kind}, priority {self.priority}, {state}>"


class Clock:
    """The scheduling API shared by the virtual and the real-time clock.

    A plain base class, not an ``abc.ABC``: mypyc compiles the two clocks as native subclasses,
    which do not get ABCMeta's per-class instance-check caches but share their base's, so from
    interpreted code ``isinstance(VirtualClock(), RealTimeClock)`` came out ``True`` once a
    virtual clock had been checked against ``Clock``. :attr:`now_ns` raises where a subclass does
    not provide it.

    :param seed: seed of :attr:`rng` and of every :meth:`child_rng` stream.

    Implementations provide :attr:`now_ns` and the way time moves (``advance``/``run_until`` for
    virtual time, ``run``/``stop`` for wall-clock time). The scheduler itself lives here: a heap
    of ``(due_ns, priority, creation order, task)`` entries.
    """

    def __init__(self, seed: int = 0) -> None:
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        self.seed = seed
        self._rng: np.random.Generator | None = None
        self._heap: list[tuple[int, int, int, Task]] = []
        self._seq = itertools.count()

    # ---- time -------------------------------------------------------------------------------

    @property
    def now_ns(self) -> int:
        """Current time in integer nanoseconds since the clock's epoch."""
        raise NotImplementedError(f"{type(self).__name__} does not keep time")

    @property
    def now(self) -> float:
        """Current time in seconds since the clock's epoch."""
        return self.now_ns / NS_PER_S

    # ---- randomness ---------------------------------------------------------------------------

    @property
    def rng(self) -> np.random.Generator:
        """The clock's random stream, seeded with :attr:`seed` (made on first use, so that
        importing and building a clock does not import numpy)."""
        if self._rng is None:
            import numpy as np

            self._rng = np.random.default_rng(self.seed)
        return self._rng

    def child_rng(self, name: str) -> np.random.Generator:
        """An independent deterministic random stream for the component called ``name``.

        The stream depends only on the clock's seed and the name (hashed with SHA-256, so it is the
        same in every process and Python version). Each call returns a fresh generator at the start
        of that stream.
        """
        import numpy as np

        digest = hashlib.sha256(name.encode("utf-8")).digest()
        words = [int.from_bytes(digest[i : i + 4], "little") for i in range(0, 16, 4)]
        return np.random.default_rng(np.random.SeedSequence([self.seed, *words]))

    # ---- scheduling ---------------------------------------------------------------------------

    def call_every(
        self,
        period_s: float,
        callback: Callback,
        *,
        name: str,
        priority: int = 0,
        phase_s: float = 0.0,
    ) -> Task:
        """Call ``callback()`` every ``period_s`` seconds.

        Ticks fall on the grid ``phase_s + k * period_s`` measured from the clock's epoch (t = 0),
        so tasks with the same period and phase run in the same instant. The first tick is the
        first grid point at or after ``now``.

        :param period_s: period in seconds (> 0; rounded to the nearest nanosecond).
        :param phase_s: offset of the grid from t = 0, in seconds (0 <= phase_s < period_s).
        :param priority: lower values run first among work due at the same instant.
        :raises ValueError: for a period that is not positive or a phase outside [0, period).
        """
        period_ns = seconds_to_ns(period_s)
        phase_ns = seconds_to_ns(phase_s)
        if period_ns <= 0:
            raise ValueError(f"period of task {name!r} must be positive, got {period_s} s")
        if not 0 <= phase_ns < period_ns:
            raise ValueError(
                f"phase of task {name!r} must lie in [0, period), got {phase_s} s "
                f"for a period of {period_s} s"
            )
        now = self.now_ns
        tick = max(0, -(-(now - phase_ns) // period_ns))  # first grid point >= now
        task = Task(
            self,
            callback,
            name=name,
            priority=priority,
            seq=next(self._seq),
            due_ns=phase_ns + tick * period_ns,
            period_ns=period_ns,
            phase_ns=phase_ns,
        )
        task.tick = tick
        self._schedule(task)
        return task

    def call_later(
        self, delay_s: float, callback: Callback, *, name: str, priority: int = 0
    ) -> Task:
        """Call ``callback()`` once, ``delay_s`` seconds from now (``delay_s`` >= 0).

        :raises ValueError: for a negative delay.
        """
        if delay_s < 0:
            raise ValueError(f"delay of task {name!r} must not be negative, got {delay_s} s")
        return self.call_at_ns(
            self.now_ns + seconds_to_ns(delay_s), callback, name=name, priority=priority
        )

    def call_at(self, time_s: float, callback: Callback, *, name: str, priority: int = 0) -> Task:
        """Call ``callback()`` once at clock time ``time_s`` (seconds).

        A time already past runs the callback at the next opportunity (at ``now``).
        """
        return self.call_at_ns(seconds_to_ns(time_s), callback, name=name, priority=priority)

    def call_at_ns(self, time_ns: int, callback: Callback, *, name: str, priority: int = 0) -> Task:
        """:meth:`call_at` with the time in integer nanoseconds (what bus and chip models use)."""
        due = max(time_ns, self.now_ns)
        task = Task(self, callback, name=name, priority=priority, seq=next(self._seq), due_ns=due)
        self._schedule(task)
        return task

    @property
    def pending(self) -> int:
        """Number of scheduled calls not yet run (cancelled ones may still be counted)."""
        return len(self._heap)

    def next_due_ns(self) -> int | None:
        """When the next live scheduled call is due (None if nothing is scheduled)."""
        heap = self._heap
        while heap and heap[0][3].cancelled:
            heapq.heappop(heap)
        return heap[0][0] if heap else None

    # ---- internals shared by the implementations ----------------------------------------------

    def _schedule(self, task: Task) -> None:
        due = task.next_due_ns
        assert due is not None
        heapq.heappush(self._heap, (due, task.priority, task.seq, task))

    def _pop_due(self, limit_ns: int) -> tuple[int, Task] | None:
        """Pop ``(due_ns, task)`` for the next live task due by ``limit_ns``, else return None.

        A periodic task is put back for its next tick *before* its callback runs, so a callback that
        raises leaves the schedule intact and one that cancels its own task stops it.
        """
        heap = self._heap
        while heap:
            due, _prio, _seq, task = heap[0]
            if due > limit_ns:
                return None
            heapq.heappop(heap)
            if task.cancelled:
                continue
            self._reschedule(task)
            return due, task
        return None

    def _reschedule(self, task: Task) -> None:
        """Set up a task's next run after its current one was taken off the heap."""
        if task.period_ns is None:
            task.next_due_ns = None
            return
        task.tick += 1
        task.next_due_ns = task.phase_ns + task.tick * task.period_ns
        heapq.heappush(self._heap, (task.next_due_ns, task.priority, task.seq, task))
