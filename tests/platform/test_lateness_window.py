"""LatenessStats keeps a bounded window in memory allocated once (flat memory in long runs)."""

from __future__ import annotations

import tracemalloc

from firmware_sim.runtime import LatenessStats


def test_percentiles_cover_only_the_latest_window() -> None:
    stats = LatenessStats(window=100)
    for _ in range(100):
        stats.record_ns(5_000_000)  # 5 ms: pushed out of the window below
    for i in range(100):
        stats.record_ns(i * 1000)  # 0…99 µs
    s = stats.summary()
    assert s.count == 200
    assert s.max == 0.005  # max covers every sample
    assert s.p99 < 100e-6 and abs(s.p50 - 49.5e-6) < 1e-9


def test_recording_allocates_nothing_once_built() -> None:
    stats = LatenessStats(window=4096)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for i in range(20_000):
            stats.record_ns(i * 997)
        after = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    assert after - before < 4096  # a few objects at most, not 20,000 ints


def test_reset_forgets_the_window() -> None:
    stats = LatenessStats(window=8)
    stats.record_ns(7)
    stats.reset()
    assert stats.summary().count == 0 and stats.p99 == 0.0
