"""The real emulator for the SDK's end-to-end tests: a :class:`VirtualHand` paced to the wall clock.

Why not ``VirtualHand(realtime=True)``: the real-time clock keeps the hand's time equal to the
wall clock and, when the process does not get the CPU, *skips* the periodic ticks it missed
(``RealTimeClock``, ``missed_ticks``). On the project's shared 2-core machine, with pytest
running two workers and the SDK's own threads in the same process (one GIL), 30-40 % of the finger
ticks were skipped and the main board refused 5-15 % of motion commands ("slot 3 did not take the
command", code 4) or found fingers silent — a property of CPU starvation, not of the SDK. Here the
hand runs in virtual time and a thread advances it to follow the wall clock
(:meth:`VirtualHand.run_in_background`, the same clock ``sim.connect()`` runs); when it cannot
keep up, the hand *slips* (runs slower than the wall clock) instead of dropping ticks, so every
board sees an exact 1 kHz schedule and the SDK sees a hand in (near) real time. The host-link
servers run polled on that clock (every 1 ms of hand time), as in every virtual-time test of the
emulator.

Everything the tests do to the hand (the fault API, looking at slot states) goes through
:meth:`PacedHand.call`, which runs it on the clock thread between two steps of the clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, TypeVar

from firmware_sim.assembly.hand import VirtualHand

T = TypeVar("T")


class PacedHand:
    """A virtual-time hand whose clock a background thread advances in step with the wall clock.

    Ready when built: the plugged fingers are operational (as ``dorahand-sim``'s ready line).

    :param config: as for :class:`VirtualHand` (a variant name, a dict or a ``HandConfig``).
    :param kwargs: passed to :meth:`VirtualHand.start` (``tcp``, ``pty``, ``seed``, …).
    """

    def __init__(self, config: Any = "3f", **kwargs: Any) -> None:
        self.hand = VirtualHand.start(config, realtime=False, **kwargs)
        self._clock = self.hand.run_in_background()
        wanted = set(self.hand.config.plugged_slots)
        if not self.wait_until(lambda: wanted <= set(self.hand.operational_slots()), 5.0):
            self.close()
            raise RuntimeError(f"the emulated fingers {sorted(wanted)} did not come up in 5 s")

    @property
    def urls(self) -> dict[str, str]:
        """The hand's host-link URLs (``tcp``, ``serial``)."""
        return self.hand.urls

    @property
    def slipped_s(self) -> float:
        """Hand time the clock slipped behind the wall clock so far, s."""
        return self._clock.slipped_s

    def call(self, fn: Callable[[], T]) -> T:
        """Run ``fn()`` on the clock thread between two clock steps and return its result."""
        return self._clock.call(fn)

    def wait_until(self, predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
        """Poll ``predicate`` (run between clock steps) until it holds or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.call(predicate):
                return True
            time.sleep(0.005)
        return self.call(predicate)

    def close(self) -> None:
        """Stop the clock thread and the hand; re-raise an error of the clock thread."""
        error = self._clock.error
        self._clock.stop()
        self.hand.stop()
        if error is not None:
            raise RuntimeError("the paced hand's clock thread failed") from error

    def __enter__(self) -> PacedHand:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
