"""Figures of the grasp planner (seed ch. 5): wall time on the seed's example against the
pure-Python oracle on the same input, in the same run."""

from __future__ import annotations

import time
from collections.abc import Callable

from tools.benchkit import Measurement, figure


def _best_of(fn: Callable[[], object], repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _measure(mode: str) -> Measurement:
    from host_sdk.services.planning import SEED_EXAMPLE_POLYGON_MM, oracle, plan_grasps

    poly = SEED_EXAMPLE_POLYGON_MM

    def ours() -> object:
        return plan_grasps(poly, 0.55, 10, mode)  # type: ignore[arg-type]

    def theirs() -> object:
        return oracle.ranked(oracle.evaluate(poly, 0.55, 10, mode))

    ours()  # warm-up (imports, caches)
    value = _best_of(ours, 7)
    baseline = _best_of(theirs, 2)
    return Measurement(value, baseline, "pure-Python oracle")


@figure(
    "planner_seed_example_s", unit="s", higher_is_better=False, aim="< 0.1 s and ≥ 15× the oracle"
)
def planner_seed_example() -> Measurement:
    """Reproduction mode, 20,000 candidates of seed 5.3, ranked, first reachable plan solved."""
    return _measure("reproduction")


@figure(
    "planner_exact_seed_example_s",
    unit="s",
    higher_is_better=False,
    aim="< 0.1 s and ≥ 15× the oracle",
)
def planner_exact_seed_example() -> Measurement:
    """Exact mode (wrench test + Chebyshev centre) on the same input."""
    return _measure("exact")
