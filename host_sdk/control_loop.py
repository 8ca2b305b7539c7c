"""A fixed-rate control loop: ``fn(state) -> command`` at 60 Hz, with honest timing statistics.

::

    def hold_l0(state):
        error = 20.0 - state.joints["L0"].position_deg
        return JointCommand.create("current", {"L0": max(-200, min(200, 15 * error))})

    loop = ControlLoop(hand, hold_l0, rate_hz=60)
    stats = loop.run(duration_s=5)
    print(stats)    # iterations, missed deadlines, period jitter p99, state age p99

Deadlines are absolute (``t0 + k·period``, as python-can's cyclic sender does), so the period does
not drift; an iteration that starts more than one period late counts as a *missed deadline* and
the schedule skips ahead instead of bursting to catch up. Commands go out without waiting for
their Ack (``Hand.send(wait=False)``), so a 60 Hz loop is never paced by the link's round trip; a
rejection of one is raised by the next iteration.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType

from host_sdk.commands import JointCommand
from host_sdk.hand import Hand
from host_sdk.state import HandState

__all__ = ["DEFAULT_RATE_HZ", "ControlLoop", "LoopStats"]

DEFAULT_RATE_HZ = 60.0
"""The hand's host-link rate (hand-spec §5)."""

STATS_WINDOW = 100_000
"""Per-iteration samples kept for the percentiles (about 28 minutes at 60 Hz)."""


def _p99(values: collections.deque[float]) -> float:
    if not values:
        return math.nan
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(0.99 * len(ordered)) - 1)]


@dataclass(frozen=True)
class LoopStats:
    """Timing of a control loop run.

    ``period_jitter_p99_ms``: 99th percentile of |actual period − nominal period|.
    ``start_lateness_p99_ms``: 99th percentile of how late an iteration started after its
    deadline. ``state_age_*``: how old the newest state was when ``fn`` got it (link latency plus
    report period). ``missed_deadlines``: iterations that started more than one period late
    (their slots were skipped).
    """

    rate_hz: float
    iterations: int
    commands_sent: int
    missed_deadlines: int
    period_mean_ms: float
    period_jitter_p99_ms: float
    start_lateness_p99_ms: float
    state_age_mean_ms: float
    state_age_p99_ms: float
    fn_time_p99_ms: float

    def __str__(self) -> str:
        return (
            f"{self.iterations} iterations at {self.rate_hz:g} Hz "
            f"(mean period {self.period_mean_ms:.2f} ms), {self.commands_sent} commands, "
            f"{self.missed_deadlines} missed deadlines; period jitter p99 "
            f"{self.period_jitter_p99_ms:.3f} ms; start lateness p99 "
            f"{self.start_lateness_p99_ms:.3f} ms; state age mean {self.state_age_mean_ms:.1f} ms, "
            f"p99 {self.state_age_p99_ms:.1f} ms; fn p99 {self.fn_time_p99_ms:.3f} ms"
        )


class ControlLoop:
    """Call ``fn(state)`` at ``rate_hz`` and send the command it returns (None: send nothing).

    :param hand: a connected hand holding the control lease.
    :param fn: the controller; gets the newest :class:`HandState`, returns a
        :class:`JointCommand` or None. An exception from it stops the loop and is re-raised.
    :param rate_hz: loop rate, Hz (0 < rate ≤ 1000; the hand reports at ≤ 60 Hz).
    """

    def __init__(
        self,
        hand: Hand,
        fn: Callable[[HandState], JointCommand | None],
        rate_hz: float = DEFAULT_RATE_HZ,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not 0 < rate_hz <= 1000:
            raise ValueError(f"rate_hz must be in (0, 1000], got {rate_hz!r}")
        self.hand = hand
        self.fn = fn
        self.rate_hz = float(rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self._clock = clock
        self._sleep = sleep
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._periods: collections.deque[float] = collections.deque(maxlen=STATS_WINDOW)
        self._lateness: collections.deque[float] = collections.deque(maxlen=STATS_WINDOW)
        self._ages: collections.deque[float] = collections.deque(maxlen=STATS_WINDOW)
        self._fn_times: collections.deque[float] = collections.deque(maxlen=STATS_WINDOW)
        self.iterations = 0
        self.commands_sent = 0
        self.missed_deadlines = 0

    # ------------------------------------------------------------------ running

    def run(self, duration_s: float | None = None, iterations: int | None = None) -> LoopStats:
        """Run in this thread until ``duration_s`` passes, ``iterations`` are done or
        :meth:`stop` is called; returns the statistics.

        :raises DoraHandError: a command was rejected, or the link broke.
        """
        if duration_s is None and iterations is None and self._thread is None:
            raise ValueError("give duration_s or iterations (or use start()/stop())")
        self.hand.state(timeout=2.0)  # a first state to work on
        t0 = self._clock()
        end = None if duration_s is None else t0 + duration_s
        deadline = t0
        last_start: float | None = None
        n = 0
        while not self._stop.is_set():
            if iterations is not None and n >= iterations:
                break
            now = self._clock()
            if end is not None and now >= end:
                break
            if now < deadline:
                self._sleep(deadline - now)
                now = self._clock()
            late = now - deadline
            if late > self.period_s:
                skipped = int(late // self.period_s)
                self.missed_deadlines += skipped
                deadline += skipped * self.period_s
                late = now - deadline
            self._lateness.append(late)
            if last_start is not None:
                self._periods.append(now - last_start)
            last_start = now
            self._step()
            n += 1
            self.iterations += 1
            deadline += self.period_s
        if self._error is not None:
            raise self._error
        return self.stats()

    def _step(self) -> None:
        self.hand.raise_async_errors()
        state = self.hand.last_state
        if state is None:
            return
        self._ages.append(time.monotonic() - state.received_s)
        t = self._clock()
        command = self.fn(state)
        self._fn_times.append(self._clock() - t)
        if command is not None:
            self.hand.send(command, wait=False)
            self.commands_sent += 1

    def start(self) -> ControlLoop:
        """Run in a background thread until :meth:`stop`."""
        if self._thread is not None:
            raise RuntimeError("this control loop is already running")
        self._stop.clear()

        def body() -> None:
            try:
                self.run(duration_s=math.inf)
            except Exception as exc:  # noqa: BLE001 - kept and re-raised by stop()
                self._error = exc

        self._thread = threading.Thread(target=body, name="ControlLoop", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> LoopStats:
        """Stop a background loop; returns its statistics (re-raises its error, if any)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        if self._error is not None:
            err, self._error = self._error, None
            raise err
        return self.stats()

    def __enter__(self) -> ControlLoop:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # ------------------------------------------------------------------ statistics

    def stats(self) -> LoopStats:
        """The statistics so far."""
        ms = 1000.0
        periods = self._periods
        jitter: collections.deque[float] = collections.deque(
            abs(p - self.period_s) for p in periods
        )
        ages = self._ages
        return LoopStats(
            rate_hz=self.rate_hz,
            iterations=self.iterations,
            commands_sent=self.commands_sent,
            missed_deadlines=self.missed_deadlines,
            period_mean_ms=(sum(periods) / len(periods) * ms) if periods else math.nan,
            period_jitter_p99_ms=_p99(jitter) * ms,
            start_lateness_p99_ms=_p99(self._lateness) * ms,
            state_age_mean_ms=(sum(ages) / len(ages) * ms) if ages else math.nan,
            state_age_p99_ms=_p99(ages) * ms,
            fn_time_p99_ms=_p99(self._fn_times) * ms,
        )
