"""Figures of the grasp planner (seed ch. 5): wall time on the seed's example against the
pure-Python oracle on the same input, in the same run."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

from tools.benchkit import Measurement, figure

ROUNDS = 5
"""Interleaved rounds of the comparison (each: a few runs of ours, one run of the oracle)."""

OURS_PER_ROUND = 3
"""Runs of the vectorised planner per round; the round keeps their minimum (scheduler spikes)."""


def _seconds(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _measure(mode: str) -> Measurement:
    """Median over interleaved rounds, so that ours and the oracle see the same machine load.

    The machine is shared: measuring one side after the other lets a change of load between the
    two phases move the ratio by 2× or more. Each round times ours (minimum of a few runs) and
    then the oracle once; the figure is the median of the rounds for each side.
    """
    from host_sdk.services.planning import SEED_EXAMPLE_POLYGON_MM, oracle, plan_grasps

    poly = SEED_EXAMPLE_POLYGON_MM

    def ours() -> object:
        return plan_grasps(poly, 0.55, 10, mode)  # type: ignore[arg-type]

    def theirs() -> object:
        return oracle.ranked(oracle.evaluate(poly, 0.55, 10, mode))

    ours()  # warm-up (imports, caches)
    mine, base = [], []
    for _ in range(ROUNDS):
        mine.append(min(_seconds(ours) for _ in range(OURS_PER_ROUND)))
        base.append(_seconds(theirs))
    return Measurement(statistics.median(mine), statistics.median(base), "pure-Python oracle")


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
