"""Timing: the state stream's rate (60 Hz ± 2 %), and one trigger for every finger's samples.

Hand-spec §1, §4-5: the host link reports at up to 60 Hz; a hardware trigger line makes every
board sample at the same instant. The rate is measured on the host's clock (arrival times) and
on the hand's (timestamps). The skew check needs the emulator: a force applied to every finger at
one instant must show in the same state for all of them (skew at most one sample period).
"""

from __future__ import annotations

import itertools

import pytest

from hil_tests.helpers import RATE_TOLERANCE, REPORT_RATE_HZ, SLOTS, next_states

WINDOW_S = 3.0
STEP_N = 4.0
"""The force step applied to every finger at once, N."""


def _rates(states) -> tuple[float, float]:
    n = len(states) - 1
    host = n / (states[-1].received_s - states[0].received_s)
    seq = (states[-1].seq - states[0].seq) & 0xFFFF_FFFF
    device = seq / (states[-1].timestamp_s - states[0].timestamp_s)
    return host, device


@pytest.mark.parametrize("rate_hz", [60, 30])
def test_report_rate(hand, rate_hz, hil_metric) -> None:
    hand.set_report_rate(rate_hz)
    try:
        next_states(hand, 2)
        states = next_states(hand, int(WINDOW_S * rate_hz), timeout=2.0)
    finally:
        hand.set_report_rate(int(REPORT_RATE_HZ))
    host, device = _rates(states)
    gaps = sum(1 for a, b in itertools.pairwise(states) if b.seq - a.seq != 1)
    hil_metric(f"rate at {rate_hz} Hz (host clock)", host, "Hz", limit=f"±{RATE_TOLERANCE:.0%}")
    hil_metric(f"rate at {rate_hz} Hz (hand clock)", device, "Hz", limit=f"±{RATE_TOLERANCE:.0%}")
    for r in (host, device):
        assert abs(r - rate_hz) <= RATE_TOLERANCE * rate_hz, f"{r:.2f} Hz, set {rate_hz} Hz"
    assert gaps == 0, f"{gaps} gaps in sample_seq"


def test_all_fingers_sample_on_the_same_trigger(hand, sim, emulated_hand, hil_metric) -> None:
    fingers = [f for f in ("left", "right", "middle") if f in hand.fingers_present]
    if len(fingers) < 2:
        pytest.skip("needs two fingers")
    modules = {f: f"{f}_distal" for f in fingers}
    plants = [sim.finger(SLOTS[f]).plant for f in fingers]
    next_states(hand, 3)
    try:
        emulated_hand.call(lambda: [p.apply_contact(1, 0.011, STEP_N) for p in plants])
        states = next_states(hand, 12)
    finally:
        emulated_hand.call(lambda: [p.apply_contact(1, 0.011, 0.0) for p in plants])
    threshold = STEP_N * 1000 * 0.3
    first: dict[str, int] = {}
    for s in states:
        for f, mod in modules.items():
            if f not in first and s.tactile[mod].force_mn > threshold:
                first[f] = s.seq
    assert set(first) == set(fingers), f"the step did not show for {set(fingers) - set(first)}"
    skew = max(first.values()) - min(first.values())
    hil_metric("trigger skew between fingers", skew, "samples", limit="≤ 1")
    assert skew <= 1, f"the same step showed in states {first}"
