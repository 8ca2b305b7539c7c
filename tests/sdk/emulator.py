"""The real emulator for the SDK's end-to-end tests: a :class:`VirtualHand` paced to the wall clock.

Why not ``VirtualHand(realtime=True)``: the real-time clock keeps the hand's time equal to the
wall clock and, when the process does not get the CPU, *skips* the periodic ticks it missed
(``RealTimeClock``, ``missed_ticks``). On the project's shared 2-core machine, with pytest
running two workers and the SDK's own threads in the same process (one GIL), 30-40 % of the finger
ticks were skipped and the main board refused 5-15 % of motion commands ("slot 3 did not take the
command", code 4) or found fingers silent — a property of CPU starvation, not of the SDK. Here the
hand runs in virtual time and a thread advances it to follow the wall clock; when it cannot keep
up, the hand *slips* (runs slower than the wall clock) instead of dropping ticks, so every board
sees an exact 1 kHz schedule and the SDK sees a hand in (near) real time. The host-link servers
run polled on that clock (every 1 ms of hand time), as in every virtual-time test of the
emulator.

Everything the tests do to the hand (the fault API, looking at slot states) goes through
:meth:`PacedHand.call`, which runs it on the clock thread between two steps of the clock.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from typing import Any, TypeVar

from firmware_sim.assembly.hand import VirtualHand
from firmware_sim.runtime.crossthread import call_and_wait

T = TypeVar("T")

STEP_S = 0.002
"""Longest piece of hand time advanced in one go, s (the lock is held that long)."""

MAX_LAG_S = 0.020
"""How far the hand may fall behind the wall clock before it slips, s: a backlog beyond this is
dropped (the hand's time runs slower) rather than run in a burst."""

CALL_TIMEOUT_S = 10.0
"""Longest wait for the clock thread to run a :meth:`PacedHand.call`, s."""

IDLE_SLEEP_S = 0.0005
"""Shortest sleep while the hand is ahead of the wall clock, s."""

MIN_STEP_S = 0.001
"""Smallest piece of hand time advanced, s (the boards' 1 kHz tick). Below it the clock thread
sleeps: advancing the hand by the few microseconds of wall time since its last step kept the thread
busy and holding the GIL, so every other thread (the SDK's reader and heartbeat, the test) got it
back only at Python's 5 ms forced switches and the serial link's I/O crawled (the host watchdog
fired, writes timed out)."""


class PacedHand:
    """A virtual-time hand whose clock a background thread advances in step with the wall clock.

    Ready when built: the plugged fingers are operational (as ``dorahand-sim``'s ready line).

    :param config: as for :class:`VirtualHand` (a variant name, a dict or a ``HandConfig``).
    :param kwargs: passed to :meth:`VirtualHand.start` (``tcp``, ``pty``, ``seed``, …).
    """

    def __init__(self, config: Any = "3f", **kwargs: Any) -> None:
        self.hand = VirtualHand.start(config, realtime=False, **kwargs)
        self._calls: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._stop = threading.Event()
        self.slipped_s = 0.0
        """Hand time the clock slipped behind the wall clock so far, s."""
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="paced-hand", daemon=True)
        self._thread.start()
        wanted = set(self.hand.config.plugged_slots)
        if not self.wait_until(lambda: wanted <= set(self.hand.operational_slots()), 5.0):
            self.close()
            raise RuntimeError(f"the emulated fingers {sorted(wanted)} did not come up in 5 s")

    @property
    def urls(self) -> dict[str, str]:
        """The hand's host-link URLs (``tcp``, ``serial``)."""
        return self.hand.urls

    def call(self, fn: Callable[[], T]) -> T:
        """Run ``fn()`` on the clock thread between two clock steps and return its result."""
        if threading.get_ident() == self._thread.ident:
            return fn()
        return call_and_wait(self._calls.put, fn, CALL_TIMEOUT_S, "the paced hand's clock thread")

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
        """Poll ``predicate`` (run between clock steps) until it holds or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.call(predicate):
                return True
            time.sleep(0.005)
        return self.call(predicate)

    def _run(self) -> None:
        wall0 = time.perf_counter()
        hand0 = self.hand.now
        try:
            while not self._stop.is_set():
                while not self._calls.empty():
                    self._calls.get()()
                target = hand0 + (time.perf_counter() - wall0)
                lag = target - self.hand.now
                if lag > MAX_LAG_S:
                    self.slipped_s += lag - MAX_LAG_S
                    hand0 -= lag - MAX_LAG_S
                    lag = MAX_LAG_S
                if lag >= MIN_STEP_S:
                    self.hand.advance(min(lag, STEP_S))
                else:
                    time.sleep(max(IDLE_SLEEP_S, MIN_STEP_S - lag))
        except Exception as exc:  # noqa: BLE001 - reported by close(); the tests must see it
            self.error = exc

    def close(self) -> None:
        """Stop the clock thread and the hand; re-raise an error of the clock thread."""
        self._stop.set()
        self._thread.join(5.0)
        self.hand.stop()
        if self.error is not None:
            raise RuntimeError("the paced hand's clock thread failed") from self.error

    def __enter__(self) -> PacedHand:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
