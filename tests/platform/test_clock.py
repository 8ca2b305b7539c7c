"""The runtime clock: ordering, integer tick grid, determinism, real-time pacing and lateness."""

import threading
import time

import numpy as np
import pytest

from firmware_sim.runtime import (
    Clock,
    ClockReentryError,
    LatenessStats,
    RealTimeClock,
    Task,
    VirtualClock,
)


def test_1khz_task_ticks_fall_exactly_on_the_grid() -> None:
    clock = VirtualClock()
    seen: list[int] = []
    clock.call_every(0.001, lambda: seen.append(clock.now_ns), name="sampler")
    for _ in range(1000):
        clock.advance(0.001)  # 1000 float steps: no drift may creep in
    assert len(seen) == 1001  # t = 0, 1 ms, ..., 1000 ms
    assert seen == [k * 1_000_000 for k in range(1001)]
    assert clock.now == 1.0


def test_periodic_grid_with_phase_and_late_start() -> None:
    clock = VirtualClock()
    clock.advance(0.0105)
    seen: list[float] = []
    clock.call_every(0.002, lambda: seen.append(clock.now), name="t", phase_s=0.0005)
    clock.advance(0.005)
    # first grid point at or after 10.5 ms on 0.5 + 2k ms is 10.5 ms
    assert seen == pytest.approx([0.0105, 0.0125, 0.0145])


def test_equal_time_orders_by_priority_then_creation() -> None:
    clock = VirtualClock()
    order: list[str] = []
    clock.call_at(0.01, lambda: order.append("b0"), name="b0")
    clock.call_at(0.01, lambda: order.append("a-1"), name="a-1", priority=-1)
    clock.call_every(0.005, lambda: order.append("p0"), name="p0")
    clock.call_at(0.01, lambda: order.append("c0"), name="c0")
    clock.call_at(0.01, lambda: order.append("d5"), name="d5", priority=5)
    clock.run_until(0.01)
    assert order == ["p0", "p0", "a-1", "b0", "p0", "c0", "d5"]


def test_time_order_across_tasks() -> None:
    clock = VirtualClock()
    log: list[tuple[float, str]] = []
    clock.call_every(0.003, lambda: log.append((clock.now, "slow")), name="slow")
    clock.call_every(0.002, lambda: log.append((clock.now, "fast")), name="fast")
    clock.advance(0.006)
    times = [t for t, _ in log]
    assert times == sorted(times)
    assert [n for _, n in log] == ["slow", "fast", "fast", "slow", "fast", "slow", "fast"]


def test_work_scheduled_inside_the_window_runs_in_the_same_advance() -> None:
    clock = VirtualClock()
    hits: list[float] = []

    def first() -> None:
        clock.call_later(0.002, lambda: hits.append(clock.now), name="second")

    clock.call_later(0.001, first, name="first")
    clock.advance(0.0031)
    assert hits == pytest.approx([0.003])
    assert clock.now == pytest.approx(0.0031)


def test_cancel_stops_future_ticks_and_self_cancel_works() -> None:
    clock = VirtualClock()
    runs: list[float] = []
    task: Task

    def cb() -> None:
        runs.append(clock.now)
        if len(runs) == 3:
            task.cancel()

    task = clock.call_every(0.001, cb, name="t")
    clock.advance(0.01)
    assert len(runs) == 3 and task.cancelled and task.next_due_ns is None
    one = clock.call_later(0.001, lambda: runs.append(-1.0), name="one")
    one.cancel()
    clock.advance(0.01)
    assert -1.0 not in runs
    assert clock.next_due_ns() is None


def test_exception_propagates_and_leaves_schedule_intact() -> None:
    clock = VirtualClock()
    n = 0

    def flaky() -> None:
        nonlocal n
        n += 1
        if n == 2:
            raise RuntimeError("boom")

    clock.call_every(0.001, flaky, name="flaky")
    with pytest.raises(RuntimeError, match="boom"):
        clock.advance(0.005)
    assert clock.now == pytest.approx(0.001)  # stopped where the failing tick ran
    clock.advance(0.004)
    assert n == 6


def test_bad_arguments_are_rejected_with_clear_errors() -> None:
    clock = VirtualClock()
    with pytest.raises(ValueError, match="positive"):
        clock.call_every(0.0, lambda: None, name="z")
    with pytest.raises(ValueError, match="phase"):
        clock.call_every(0.001, lambda: None, name="z", phase_s=0.001)
    with pytest.raises(ValueError, match="negative"):
        clock.call_later(-1.0, lambda: None, name="z")
    with pytest.raises(ValueError, match="negative"):
        clock.advance(-0.1)
    clock.advance(1.0)
    with pytest.raises(ValueError, match="backwards"):
        clock.run_until(0.5)


def test_reentrant_advance_is_refused() -> None:
    clock = VirtualClock()
    clock.call_later(0.001, lambda: clock.advance(0.001), name="bad")
    with pytest.raises(ClockReentryError):
        clock.advance(0.01)


def test_call_at_in_the_past_runs_now() -> None:
    clock = VirtualClock()
    clock.advance(1.0)
    hit: list[float] = []
    clock.call_at(0.5, lambda: hit.append(clock.now), name="late")
    clock.run_pending()
    assert hit == [1.0]


def test_same_seed_same_streams_and_children_independent() -> None:
    a, b = VirtualClock(seed=7), VirtualClock(seed=7)
    assert np.array_equal(a.rng.random(5), b.rng.random(5))
    assert np.array_equal(a.child_rng("adc").random(5), b.child_rng("adc").random(5))
    assert not np.array_equal(a.child_rng("adc").random(5), a.child_rng("hall").random(5))
    assert not np.array_equal(
        VirtualClock(seed=1).child_rng("adc").random(5), a.child_rng("adc").random(5)
    )


def test_both_clocks_implement_the_abstract_api() -> None:
    assert isinstance(VirtualClock(), Clock)
    assert isinstance(RealTimeClock(), Clock)


def test_realtime_runs_a_1khz_task_for_the_requested_time() -> None:
    clock = RealTimeClock()
    seen: list[float] = []
    task = clock.call_every(0.001, lambda: seen.append(clock.now), name="sampler")
    t0 = time.perf_counter()
    clock.run(0.1)
    wall = time.perf_counter() - t0
    # one simulated timeline: every tick of the grid up to the end runs (both ends included, as
    # in virtual time), each at its own due time, even on a loaded machine (it only makes them late)
    assert task.runs == 101
    assert seen == pytest.approx([k * 0.001 for k in range(101)], abs=1e-12)
    assert clock.now == pytest.approx(0.1)
    assert wall >= 0.099  # paced to the wall clock, not run as fast as possible
    stats = clock.lateness.summary()
    assert stats.count == task.runs
    assert 0.0 <= stats.p50 <= stats.p99 <= stats.max
    assert task.lateness is not None and task.lateness.count == task.runs
    # the clock stands still between runs
    frozen = clock.now
    time.sleep(0.01)
    assert clock.now == frozen


def test_realtime_stop_and_call_soon_threadsafe_from_another_thread() -> None:
    clock = RealTimeClock()
    got: list[str] = []

    def other() -> None:
        clock.call_soon_threadsafe(lambda: got.append("injected"))
        clock.call_soon_threadsafe(clock.stop)

    threading.Timer(0.02, other).start()
    clock.call_later(5.0, lambda: got.append("never"), name="far")
    clock.run_forever()
    assert got == ["injected"]
    assert clock.now < 1.0


def _stalling_task(clock: RealTimeClock, stall_s: float) -> tuple[Task, list[float]]:
    seen: list[float] = []

    def tick() -> None:
        seen.append(clock.now)
        if len(seen) == 1:
            time.sleep(stall_s)  # the stall a tick may suffer on a busy machine; not pacing

    return clock.call_every(0.001, tick, name="stalling"), seen


def test_realtime_catches_up_after_a_short_stall_without_losing_ticks() -> None:
    clock = RealTimeClock()
    task, seen = _stalling_task(clock, 0.0105)
    clock.run(0.03)
    assert task.runs == 31  # nothing skipped: the late ticks run, in order, to catch up
    assert seen == pytest.approx([k * 0.001 for k in range(31)], abs=1e-12)
    assert clock.lateness.missed_ticks >= 9  # ... and each is a missed deadline
    assert clock.lateness.slipped_ns == 0  # 10.5 ms is within the allowed lag


def test_realtime_slips_the_whole_simulation_after_a_long_stall() -> None:
    clock = RealTimeClock(max_lag_s=0.02)
    task, seen = _stalling_task(clock, 0.08)
    other = clock.call_every(0.005, lambda: None, name="slower board")
    clock.run(0.05)
    # every board keeps its ticks: simulated time is continuous, the wall mapping moved instead
    assert task.runs == 51 and other.runs == 11
    assert seen == pytest.approx([k * 0.001 for k in range(51)], abs=1e-12)
    slipped = clock.lateness.summary().slipped_s
    assert 0.055 <= slipped <= 0.2
    assert clock.lateness.max <= 0.02 + 1e-9


def test_lateness_stats_percentiles() -> None:
    stats = LatenessStats()
    for ns in range(1, 101):
        stats.record_ns(ns * 1000)
    s = stats.summary()
    assert s.count == 100
    assert s.p50 == pytest.approx(50.5e-6)
    assert s.p99 == pytest.approx(99.01e-6)
    assert s.max == pytest.approx(100e-6)
    stats.record_ns(-5)
    assert stats.summary().count == 101


def test_isinstance_tells_the_two_clocks_apart_in_either_build() -> None:
    """From interpreted code, each clock is an instance of its own class only (the compiled build
    once shared one ABC instance-check cache among the subclasses of ``Clock``)."""
    virtual, real = VirtualClock(1), RealTimeClock(1)
    for _ in range(2):  # the second round answers from any cache the first one filled
        assert isinstance(virtual, Clock) and isinstance(real, Clock)
        assert isinstance(virtual, VirtualClock) and not isinstance(virtual, RealTimeClock)
        assert isinstance(real, RealTimeClock) and not isinstance(real, VirtualClock)
