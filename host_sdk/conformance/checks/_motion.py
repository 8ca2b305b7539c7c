"""Helpers for checks that must show that nothing moved, and for bringing the hand to rest."""

from __future__ import annotations

import time

from host_sdk.conformance.link import RawLink
from host_sdk.conformance.registry import CheckFailed
from protocol.host import JointMode, messages

__all__ = ["MOVE_TOLERANCE_DEG", "Snapshot", "assert_unmoved", "hold_here", "settle", "snapshot"]

MOVE_TOLERANCE_DEG = 0.5
"""A joint that changed less than this between two states did not move, °: five times the
sensing precision of ±0.1° (hand-spec §1), well below any commanded motion."""

REST_STATES = 3
REST_SPAN_DEG = 0.1
"""A joint whose angle spans less than this over :data:`REST_STATES` states is at rest, °: the
sensing precision (hand-spec §1). (The reported velocity is a poor test: differentiated 0.01°
steps at 1 kHz read several °/s of noise at rest.)"""

Snapshot = dict[tuple[int, int], tuple[JointMode, float]]
"""(slot, joint) → (mode, position °)."""


def snapshot(state: messages.HandState) -> Snapshot:
    """Every reported joint's mode and position."""
    out: Snapshot = {}
    if state.palm is not None:
        for j, js in enumerate(state.palm.joints):
            out[(0, j)] = (js.mode, js.position_deg)
    for f in state.fingers:
        for j, js in enumerate(f.joints):
            out[(f.slot, j)] = (js.mode, js.position_deg)
    return out


def assert_unmoved(before: Snapshot, after: Snapshot, what: str) -> str:
    """Raise :class:`CheckFailed` if a joint changed mode or moved more than the tolerance."""
    moved = []
    for key, (mode, pos) in before.items():
        if key not in after:
            continue
        mode2, pos2 = after[key]
        if mode2 != mode or abs(pos2 - pos) > MOVE_TOLERANCE_DEG:
            moved.append(
                f"slot {key[0]} joint {key[1]}: {mode.name} {pos:.2f}° → {mode2.name} {pos2:.2f}°"
            )
    if moved:
        raise CheckFailed(f"after {what}: " + "; ".join(moved), "no joint moves or changes mode")
    return f"{len(before)} joints unmoved (±{MOVE_TOLERANCE_DEG}°)"


def settle(link: RawLink, timeout_s: float = 4.0) -> messages.HandState:
    """Wait until every joint is at rest: over :data:`REST_STATES` states in a row no joint's
    angle spans more than :data:`REST_SPAN_DEG`. Returns the last state (after ``timeout_s`` the
    latest one, at rest or not)."""
    deadline = time.monotonic() + timeout_s
    window: list[Snapshot] = []
    last: messages.HandState | None = None
    while time.monotonic() < deadline:
        state = link.next_state(0.5)
        if state is None:
            break
        last = state
        window = [*window[-(REST_STATES - 1) :], snapshot(state)]
        if len(window) == REST_STATES and _at_rest(window):
            return state
    if last is None:
        raise CheckFailed("no state stream", "states at the report rate")
    return last


def _at_rest(window: list[Snapshot]) -> bool:
    for key in window[-1]:
        values = [snap[key][1] for snap in window if key in snap]
        if max(values) - min(values) > REST_SPAN_DEG:
            return False
    return True


def hold_here(link: RawLink, state: messages.HandState, timeout: float) -> messages.Message | None:
    """Command every finger joint to the position it reports (position mode, no motion)."""
    targets = tuple(
        messages.JointTarget(f.slot, j, JointMode.POSITION, max(-90.0, min(90.0, js.position_deg)))
        for f in state.fingers
        for j, js in enumerate(f.joints)
    )
    if not targets:
        return None
    return link.request(messages.JointControl(targets), timeout)
