"""A short soak (``python -m tools.soak``'s loop) against the plugin's emulated hand: CI's one run.

Twelve seconds of the seeded mix of commands, hot swaps, overloads, CAN faults and host
disconnections: no acknowledgement lost, no exception escaped, memory flat.
"""

from __future__ import annotations

import pytest

from tools.soak import Soak

SECONDS = 12.0
SEED = 3


@pytest.mark.slow
def test_short_soak(emulated_hand, sim, hil_metric) -> None:
    soak = Soak(emulated_hand, SEED)
    try:
        report = soak.run(SECONDS)
    finally:
        soak.close()
    print(report.render())
    hil_metric("soak operations", sum(report.operations.values()))
    hil_metric("soak faults survived", dict(report.faults))
    hil_metric("soak memory block growth", report.block_growth, "blocks")
    hil_metric("soak acks lost", report.lost_acks)
    assert sum(report.faults.values()) >= 3, report.render()
    assert not report.problems(), report.render()
