"""Run vendor strategy files (:class:`host_sdk.vendor.Strategy`) on a hand: timed command steps."""

from __future__ import annotations

import time
from collections.abc import Callable

from host_sdk.hand import Hand
from host_sdk.vendor import Strategy, StrategyStep

__all__ = ["run_strategy"]


def run_strategy(
    hand: Hand,
    strategy: Strategy,
    *,
    repeat: int = 1,
    on_step: Callable[[int, StrategyStep], None] | None = None,
    sleep: Callable[[float], None] = time.sleep,
) -> int:
    """Send each step's command, then wait its ``duration_time``; ``repeat`` passes.

    Every step is checked when the file is parsed, so a bad step never leaves the hand half-way
    through a sequence. Returns the number of steps sent.

    :raises ValueError: ``repeat`` < 1.
    :raises DoraHandError: the hand rejected a step, or the link broke (the run stops there).
    """
    if repeat < 1:
        raise ValueError(f"repeat must be at least 1, got {repeat}")
    sent = 0
    deadline = time.monotonic()
    for _ in range(repeat):
        for i, step in enumerate(strategy.steps):
            if on_step is not None:
                on_step(i, step)
            hand.send(step.command)
            sent += 1
            deadline += step.duration_s
            remaining = deadline - time.monotonic()
            if remaining > 0:
                sleep(remaining)
    return sent
