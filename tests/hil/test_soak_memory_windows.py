"""The soak's memory check measures growth, not noise (tools.soak.window_growth)."""

from __future__ import annotations

import random

from tools.soak import BLOCK_GROWTH_LIMIT, window_growth


def test_flat_but_noisy_memory_is_not_growth() -> None:
    rng = random.Random(1)
    # bounded buffers fill in the first quarter, then garbage comes and goes around a plateau
    samples = [100_000 + min(i, 60) * 1000 + rng.randint(-20_000, 20_000) for i in range(240)]
    assert abs(window_growth(samples)) < BLOCK_GROWTH_LIMIT / 2


def test_a_steady_leak_is_growth() -> None:
    # one block per ~ms of a 10-minute run, sampled every second: 600 samples
    samples = [100_000 + 200 * i for i in range(600)]
    assert window_growth(samples) > BLOCK_GROWTH_LIMIT


def test_too_few_samples_say_nothing() -> None:
    assert window_growth([1, 10**9, 5]) == 0
