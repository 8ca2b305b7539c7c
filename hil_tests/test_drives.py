"""Drives under load, as the hardware behaves (issue 20; seed 3.2.1, eq. 3.2; hand-spec §2).

Real time, through the SDK and the emulator's fault API only (``sim.external_torque``,
``sim.place_object``), on the right finger (R0: planetary + bevel, back-drivable; R1: worm,
self-locking):

* an outside torque of 0.5, 0.9 and 0.97 × T_max, as a step or a 0.5 s ramp, on a held joint is
  held within a stated deflection and reports nothing;
* 1.03 and 1.4 × T_max slip the plunger clutch: exactly one Overload event, one raise and one
  clear of the joint's OVERLOAD flag, and the joint back at its target;
* a current-limited joint closes against a load 5 % under its stall torque and stalls 5 % over it;
* a current-mode grasp of the 62 mm cylinder at 700/400 mA reports no overload.

T_max and the stall torques come from the emulator's parameters (assumptions of the model: the seed
gives eq. 3.2 and the vendor's current limits, not the values); the same experiments in virtual
time, with the plant's own slip count, are in ``tests/finger/test_drives.py`` and
``docs/characterization.md``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from hil_tests.helpers import mean_positions, settle
from host_sdk.events import Event, EventKind
from host_sdk.hand import Hand
from protocol.host import FaultBits

SLOT = 2
FINGER = "right"
HOLD_DEG = 20.0
HOLD = {"R0": HOLD_DEG, "R1": HOLD_DEG}
CURRENT_LIMIT_MA = {0: 700.0, 1: 400.0}
"""The vendor's current limits (hand-spec §2)."""
MAX_DEFLECTION_DEG = {0: 16.0, 1: 0.15}
"""Most a held joint gives under 0.97 × T_max, reported angle (virtual time measures 9.2° for
joint 0's step, while its current comes up to the 700 mA limit against 0.023 kg·m² of reflected
inertia, and 0.04° for joint 1's worm; the stream's 0.01° steps and one report of lag added)."""
RAMP_S = 0.5
PUSH_S = 0.5


def _t_max(joint: int) -> float:
    from firmware_sim.plant.clutch import JOINT0_CLUTCH, JOINT1_CLUTCH

    return (JOINT0_CLUTCH, JOINT1_CLUTCH)[joint].max_torque_nm


def _stall_torque(joint: int, current_ma: float) -> float:
    from firmware_sim.plant.joint import JOINT0_AXIS, JOINT1_AXIS

    return (JOINT0_AXIS, JOINT1_AXIS)[joint].stall_torque_nm(current_ma / 1000.0)


class Events:
    """Every event from now on (a callback on the SDK's dispatcher)."""

    def __init__(self, hand: Hand) -> None:
        self.items: list[Event] = []
        self._remove = hand.on_event(self.items.append)

    def close(self) -> None:
        self._remove()

    def overloads(self, joint: int) -> list[Event]:
        suffix = ("middle_joint", "front_joint")[joint]
        return [
            e
            for e in self.items
            if e.kind is EventKind.OVERLOAD
            and e.finger == FINGER
            and e.joint is not None
            and e.joint.endswith(suffix)
        ]

    def flag_changes(self, joint: int) -> tuple[int, int]:
        """(raises, clears) of the joint's OVERLOAD flag."""
        flag = (FaultBits.OVERLOAD_J0, FaultBits.OVERLOAD_J1)[joint]
        raised = cleared = 0
        had = False
        for e in self.items:
            if e.kind is EventKind.FAULT and e.finger == FINGER and e.faults is not None:
                has = bool(e.faults & flag)
                raised += has and not had
                cleared += had and not has
                had = has
        return raised, cleared


@pytest.fixture
def held(hand: Hand) -> Iterator[Hand]:
    if hand.product_type != "3F":
        pytest.skip("uses the 3F layout")
    hand.move(HOLD, wait=True, timeout=8.0, tolerance_deg=0.3)
    settle(hand, HOLD, timeout=8.0)
    yield hand


def _push(sim, joint: int, torque: float, profile: str) -> None:
    if profile == "ramp":
        t0 = time.monotonic()
        while (k := (time.monotonic() - t0) / RAMP_S) < 1.0:
            sim.external_torque(SLOT, joint, torque * k)
            time.sleep(0.02)
    sim.external_torque(SLOT, joint, torque)


@pytest.mark.parametrize("profile", ["step", "ramp"])
@pytest.mark.parametrize("joint", [0, 1])
def test_a_torque_below_t_max_is_held_without_an_event(
    held, sim, joint: int, profile: str, hil_metric
) -> None:
    name = f"R{joint}"
    events = Events(held)
    try:
        for fraction in (0.5, 0.9, 0.97):
            seen: list[float] = []
            remove = held.on_state(lambda s, seen=seen: seen.append(s.joints[name].position_deg))
            try:
                _push(sim, joint, -fraction * _t_max(joint), profile)
                time.sleep(PUSH_S)
            finally:
                sim.external_torque(SLOT, joint, 0.0)
                remove()
            worst = max(abs(p - HOLD_DEG) for p in seen)
            hil_metric(
                f"{name} {profile} {fraction:g}×T_max deflection",
                round(worst, 3),
                "°",
                limit=f"≤ {MAX_DEFLECTION_DEG[joint]}",
            )
            assert worst <= MAX_DEFLECTION_DEG[joint], f"{fraction}×T_max: {worst:.2f}°"
            held.wait_for(
                lambda s: abs(s.joints[name].position_deg - HOLD_DEG) < 0.3, 20.0, f"{name} back"
            )
        time.sleep(0.1)
        assert events.overloads(joint) == [], events.items
        assert events.flag_changes(joint) == (0, 0), events.items
    finally:
        events.close()


@pytest.mark.parametrize("fraction", [1.03, 1.4])
@pytest.mark.parametrize("joint", [0, 1])
def test_an_overload_gives_one_event_per_slip(
    held, sim, joint: int, fraction: float, hil_metric
) -> None:
    name = f"R{joint}"
    events = Events(held)
    try:
        sim.external_torque(SLOT, joint, -fraction * _t_max(joint))
        try:
            first = held.expect_event(
                lambda e: e.kind is EventKind.OVERLOAD and e.finger == FINGER, 2.0
            )
            time.sleep(0.2)
        finally:
            sim.external_torque(SLOT, joint, 0.0)
        held.wait_for(
            lambda s: abs(s.joints[name].position_deg - HOLD_DEG) < 0.3, 20.0, f"{name} back"
        )
        back = mean_positions(held, [name])[name]
        time.sleep(0.3)
        assert first.joint is not None
        assert len(events.overloads(joint)) == 1, [str(e) for e in events.items]
        assert events.flag_changes(joint) == (1, 1), [str(e) for e in events.items]
        hil_metric(f"{name} {fraction:g}×T_max return error", round(back - HOLD_DEG, 3), "°")
        # Back on its target through its own Hall sensor, whole grooves from its drive (the
        # ±0.1° figure is checked in virtual time, tests/finger/test_drives.py).
        assert abs(back - HOLD_DEG) <= 0.5
    finally:
        events.close()


@pytest.mark.parametrize("joint", [0, 1])
def test_a_current_limited_joint_stalls_at_its_stall_torque(hand, sim, joint: int) -> None:
    if hand.product_type != "3F":
        pytest.skip("uses the 3F layout")
    name = f"R{joint}"
    current = CURRENT_LIMIT_MA[joint]
    tau = _stall_torque(joint, current)
    moved = {}
    for fraction in (0.95, 1.05):
        hand.move({name: -30.0}, wait=True, timeout=8.0, tolerance_deg=0.3)
        settle(hand, [name], timeout=8.0)
        sim.external_torque(SLOT, joint, -fraction * tau)
        try:
            time.sleep(0.3)
            start = mean_positions(hand, [name], 5)[name]
            hand.set_current({name: current})
            moved[fraction] = _after_device_time(hand, name, 1.0) - start
        finally:
            sim.external_torque(SLOT, joint, 0.0)
    assert moved[0.95] > 5.0, moved  # below its stall torque it closes …
    assert abs(moved[1.05]) < 0.3, moved  # … above it, it stalls (and is not pushed back)


def _after_device_time(hand: Hand, name: str, seconds: float) -> float:
    """The joint's reported angle once ``seconds`` of the hand's own time have passed (an
    emulator that falls behind the wall clock still runs the whole second)."""
    t0: float | None = None
    for s in hand.states(timeout=10.0 * seconds):
        if t0 is None:
            t0 = s.timestamp_s
        elif s.timestamp_s - t0 >= seconds:
            return s.joints[name].position_deg
    raise AssertionError(f"no state {seconds} s of device time later")


def test_a_cylinder_grasp_at_the_current_limits_reports_no_overload(hand, sim) -> None:
    if hand.product_type != "3F":
        pytest.skip("uses the 3F layout")
    pre = {"L0": 10.0, "L1": 30.0, "R0": 10.0, "R1": 30.0, "M0": 10.0, "M1": 30.0}
    hand.move(pre, wait=True, timeout=8.0, tolerance_deg=0.5)
    sim.place_object("cylinder", diameter_mm=62)
    events = Events(hand)
    try:
        hand.set_current({j: CURRENT_LIMIT_MA[int(j[1])] for j in pre})
        time.sleep(2.0)
        state = hand.state()
        assert [e for e in events.items if e.kind is EventKind.OVERLOAD] == []
        for finger in ("left", "right", "middle"):
            assert not state.faults.get(finger, FaultBits.NONE) & (
                FaultBits.OVERLOAD_J0 | FaultBits.OVERLOAD_J1
            )
    finally:
        events.close()
        hand.move(pre, wait=True, timeout=8.0, tolerance_deg=0.5)  # open before the object goes
        sim.remove_object()
