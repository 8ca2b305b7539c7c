"""A virtual-time hand's clock run by a thread, in step with the wall clock (``sim.connect()``).

A :class:`~firmware_sim.assembly.hand.VirtualHand` in virtual time moves only when someone calls
``advance``: a host client in the same thread (``Hand.connect(sim.url)``) would wait for a hello
answer that never comes. :class:`BackgroundClock` is the someone: a thread that advances the
hand's clock to follow the wall clock, so the SDK's waits, timeouts, heartbeats and the hand's
host watchdog all see the same seconds.

When the CPU cannot keep up, the hand *slips* (its time runs slower than the wall clock;
:attr:`BackgroundClock.slipped_s` counts how much) instead of skipping ticks as the real-time
clock does: every board still sees an exact 1 kHz schedule, so a script behaves the same on a
loaded machine, only slower. Work on the hand from other threads (the fault API, looking at
slot states) goes through :meth:`BackgroundClock.call`, which runs it between two clock steps.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import TypeVar

from firmware_sim.runtime.crossthread import call_and_wait

log = logging.getLogger(__name__)

T = TypeVar("T")

STEP_S = 0.002
"""Longest piece of hand time advanced in one go, s (calls from other threads wait that long)."""

MIN_STEP_S = 0.001
"""Smallest piece of hand time advanced, s (the boards' 1 kHz tick); below it the thread sleeps,
so the SDK's threads in the same process get the GIL."""

MAX_LAG_S = 0.020
"""How far the hand may fall behind the wall clock before it slips, s: a larger backlog is
dropped (the hand's time runs slower) rather than run in a burst."""

IDLE_SLEEP_S = 0.0005
"""Shortest sleep while the hand is ahead of the wall clock, s."""

CALL_TIMEOUT_S = 10.0
"""Longest wait for the clock thread to run a :meth:`BackgroundClock.call`, s."""


class BackgroundClock:
    """Advances a virtual clock on a thread of its own, following the wall clock.

    :param advance: advances the hand's virtual time by some seconds (``VirtualClock.advance``).
    :param now: the hand's time, s.
    """

    def __init__(self, advance: Callable[[float], None], now: Callable[[], float]) -> None:
        self._advance = advance
        self._now = now
        self._calls: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._thread_id: int | None = None
        self.slipped_s = 0.0
        """Hand time the clock slipped behind the wall clock so far, s."""
        self.error: BaseException | None = None
        """The error that stopped the clock thread (None while it runs)."""

    @property
    def running(self) -> bool:
        """True while the thread runs the clock."""
        th = self._thread
        return th is not None and th.is_alive() and not self._stop.is_set()

    def on_clock_thread(self) -> bool:
        """True when called from the clock's own thread."""
        return threading.get_ident() == self._thread_id

    def start(self) -> BackgroundClock:
        """Start the thread (idempotent)."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._run, name="dorahand-virtual-clock", daemon=True
            )
            self._thread.start()
        return self

    def call(self, fn: Callable[[], T]) -> T:
        """Run ``fn()`` on the clock thread between two clock steps and return its result.

        :raises RuntimeError: the clock thread stopped (on an error, or it was stopped).
        :raises TimeoutError: it did not run ``fn`` within :data:`CALL_TIMEOUT_S`.
        """
        if self.on_clock_thread() or self._thread is None:
            return fn()
        if not self.running:
            raise RuntimeError("the hand's background clock is not running") from self.error
        return call_and_wait(self._calls.put, fn, CALL_TIMEOUT_S, "the hand's background clock")

    def sleep_hand_time(self, seconds: float) -> None:
        """Block until ``seconds`` more of the hand's time have passed (not on the clock thread)."""
        if self.on_clock_thread():
            raise RuntimeError("the clock thread cannot wait for its own clock")
        end = self._now() + seconds
        while self.running and self._now() < end:
            time.sleep(min(0.005, max(IDLE_SLEEP_S, end - self._now())))
        self._raise_error()

    def stop(self) -> None:
        """Stop the thread and wait for it (idempotent); the hand stays where its time got to."""
        self._stop.set()
        th = self._thread
        if th is not None and th is not threading.current_thread():
            th.join(5.0)
        while not self._calls.empty():  # calls queued after the last step: run them here
            self._calls.get()()

    def _raise_error(self) -> None:
        if self.error is not None:
            raise RuntimeError("the hand's background clock stopped on an error") from self.error

    def _run(self) -> None:
        self._thread_id = threading.get_ident()
        wall0 = time.perf_counter()
        hand0 = self._now()
        try:
            while not self._stop.is_set():
                while not self._calls.empty():
                    self._calls.get()()
                lag = hand0 + (time.perf_counter() - wall0) - self._now()
                if lag > MAX_LAG_S:
                    self.slipped_s += lag - MAX_LAG_S
                    hand0 -= lag - MAX_LAG_S
                    lag = MAX_LAG_S
                if lag >= MIN_STEP_S:
                    self._advance(min(lag, STEP_S))
                else:
                    time.sleep(max(IDLE_SLEEP_S, MIN_STEP_S - lag))
        except Exception as exc:
            log.exception("the hand's background clock stopped on an error")
            self.error = exc
