"""Run a function on another thread (a clock's) and wait for its result in this one."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")


def call_and_wait(
    submit: Callable[[Callable[[], None]], object],
    fn: Callable[[], T],
    timeout_s: float,
    runner: str,
) -> T:
    """Have ``submit`` queue a call of ``fn`` on its thread, wait for it, and return its result.

    An exception ``fn`` raises there is raised here. ``submit`` is how that thread takes work
    (``RealTimeClock.call_soon_threadsafe``, a queue's ``put``); ``runner`` names the thread in
    the error.

    :raises TimeoutError: ``fn`` did not finish within ``timeout_s`` seconds.
    """
    done = threading.Event()
    box: list[tuple[bool, Any]] = []

    def run() -> None:
        try:
            box.append((True, fn()))
        except Exception as exc:  # noqa: BLE001 - re-raised in the calling thread
            box.append((False, exc))
        done.set()

    submit(run)
    if not done.wait(timeout_s):
        raise TimeoutError(f"{runner} did not run the call in time")
    ok, value = box[0]
    if not ok:
        raise value
    result: T = value
    return result
