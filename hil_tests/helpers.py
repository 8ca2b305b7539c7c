"""Measurement helpers shared by the HIL scenarios (host side only: states from host_sdk).

Every figure the tests assert comes from the hand-spec (``/work/shared/reference/hand-spec.md``)
and is named here once, with its source.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from host_sdk.hand import Hand
from host_sdk.state import HandState

POSITION_PRECISION_DEG = 0.1
"""Joint angle precision, ±0.1° (hand-spec §1, Hall sensing)."""

JOINT_SPEED_DPS = 70.0
"""Measured joint speed, 70 °/s (hand-spec §1: design target 60–70 °/s, measured 70 °/s)."""

SPEED_TOLERANCE = 0.10
"""Allowed relative deviation from :data:`JOINT_SPEED_DPS` ("about 70 °/s"; assumption: ±10 %)."""

REPORT_RATE_HZ = 60.0
"""The host link's state rate, 60 Hz (hand-spec §1, §5)."""

RATE_TOLERANCE = 0.02
"""Report rate tolerance, ±2 % (issue 7)."""

CURRENT_TOLERANCE = 0.10
"""Current tracking tolerance at stall, ±10 % of the target (assumption: the seed gives no
figure; a current loop that misses by more is of no use for grasping at 50–150 mA, hand-spec
§7)."""

FORCE_TOLERANCE = 0.10
"""Force tracking tolerance, ±10 % of the target: the knuckle module's ±5 % precision (hand-spec
§3) plus as much again for the loop (assumption)."""

FINGER_JOINTS = ("L0", "L1", "R0", "R1", "M0", "M1")
PALM_JOINTS = ("LP", "RP")
FINGERS = {"left": ("L0", "L1"), "right": ("R0", "R1"), "middle": ("M0", "M1"), "palm": PALM_JOINTS}
SLOTS = {"left": 1, "right": 2, "middle": 3}


def joints_of(hand: Hand, names: Iterable[str]) -> list[str]:
    """The names among ``names`` that this hand variant has."""
    have = {j.alias for j in hand.layout.joints}
    return [n for n in names if n in have]


def next_states(hand: Hand, n: int, timeout: float = 2.0) -> list[HandState]:
    """The next ``n`` states."""
    out: list[HandState] = []
    for s in hand.states(timeout=timeout):
        out.append(s)
        if len(out) >= n:
            break
    return out


def settle(
    hand: Hand,
    joints: Iterable[str],
    *,
    span_deg: float = 0.05,
    window: int = 6,
    timeout: float = 5.0,
) -> HandState:
    """Wait until every named joint's angle spans less than ``span_deg`` over ``window`` states
    in a row (at rest); the last state. Raises AssertionError with the spans after ``timeout``."""
    names = list(joints)
    recent: list[HandState] = []
    deadline = time.monotonic() + timeout
    for s in hand.states(timeout=timeout):
        recent = [*recent[-(window - 1) :], s]
        if len(recent) == window:
            spans = {
                n: max(x.joints[n].position_deg for x in recent)
                - min(x.joints[n].position_deg for x in recent)
                for n in names
                if all(n in x.joints for x in recent)
            }
            if len(spans) == len(names) and all(v < span_deg for v in spans.values()):
                return s
        if time.monotonic() > deadline:
            break
    raise AssertionError(f"joints {names} not at rest within {timeout:g} s: last {recent[-1:]}")


def mean_positions(hand: Hand, joints: Iterable[str], n: int = 10) -> dict[str, float]:
    """Each joint's mean angle over the next ``n`` states (averages the 0.01° quantisation)."""
    states = next_states(hand, n)
    return {j: statistics.fmean(s.joints[j].position_deg for s in states) for j in joints}


@dataclass
class Trace:
    """States recorded while something happened."""

    states: list[HandState]

    def positions(self, joint: str) -> list[tuple[float, float]]:
        """(device time s, angle °) of one joint."""
        return [
            (s.timestamp_s, s.joints[joint].position_deg) for s in self.states if joint in s.joints
        ]

    def worst_disturbance(self, joints: Iterable[str], n_baseline: int = 5) -> tuple[str, float]:
        """The joint and the largest |angle − its mean over the first ``n_baseline`` states|: how
        far a joint that should stay put was pushed (its steady-state error does not count)."""
        names = list(joints)
        base_states = self.states[:n_baseline]
        base = {
            j: statistics.fmean(s.joints[j].position_deg for s in base_states)
            for j in names
            if all(j in s.joints for s in base_states)
        }
        return self.worst_deviation(base)

    def worst_deviation(self, targets: Mapping[str, float]) -> tuple[str, float]:
        """The joint and the largest |angle − target| over the trace."""
        worst = ("", 0.0)
        for s in self.states:
            for j, t in targets.items():
                if j in s.joints:
                    d = abs(s.joints[j].position_deg - t)
                    if d > worst[1]:
                        worst = (j, d)
        return worst


class Recorder:
    """Collects every state from now until :meth:`stop` (a callback on the SDK's dispatcher)."""

    def __init__(self, hand: Hand) -> None:
        self.states: list[HandState] = []
        self._remove = hand.on_state(self.states.append)

    def stop(self) -> Trace:
        """Stop recording; the trace."""
        self._remove()
        return Trace(list(self.states))


def fitted_speed(points: list[tuple[float, float]], lo: float, hi: float) -> float:
    """|d angle / d t| by least squares over the points whose angle lies in (lo, hi), °/s."""
    mid = [(t, p) for t, p in points if lo < p < hi]
    if len(mid) < 5:
        raise AssertionError(f"only {len(mid)} samples between {lo}° and {hi}°: {points[:5]}…")
    slope = statistics.linear_regression([t for t, _ in mid], [p for _, p in mid]).slope
    return abs(slope)
