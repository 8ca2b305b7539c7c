"""Overload: an outside torque above T_max makes the plunger clutch slip (seed 3.2.1, eq. 3.2).

The hand reports an Overload event and the OVERLOAD fault flag for that joint; nothing else is
disturbed (the other joints hold within ±0.1°, hand-spec §1); when the torque is gone the
plunger re-seats, the flag clears and the joint returns to its target (the firmware's design:
motor off while slipping, resume the command once the joint is still). Below T_max nothing slips.

T_max comes from the emulator's clutch parameters (JOINT0_CLUTCH, JOINT1_CLUTCH: about 3.9 and
1.75 N·m, assumptions of the model since the seed gives the formula but no values).
"""

from __future__ import annotations

import time

import pytest

from hil_tests.helpers import POSITION_PRECISION_DEG, Recorder, settle
from host_sdk.events import EventKind
from protocol.host import FaultBits

OVER = 1.3
"""Overload torque as a multiple of T_max."""

UNDER = 0.6
"""A torque the clutch must bear without slipping, as a multiple of T_max."""

PUSH_S = 0.15
"""How long the overload torque is applied, s."""

RECOVERY_TIMEOUT_S = 8.0

HOLD = {"L0": 20.0, "L1": 20.0, "R0": 20.0, "R1": 20.0, "M0": 20.0, "M1": 20.0}


def _t_max(joint: int) -> float:
    from firmware_sim.plant.clutch import JOINT0_CLUTCH, JOINT1_CLUTCH

    return (JOINT0_CLUTCH, JOINT1_CLUTCH)[joint].max_torque_nm


@pytest.mark.parametrize("joint", [0, 1])
def test_overload_slips_reports_and_recovers(hand, sim, joint, hil_metric) -> None:
    if hand.product_type != "3F":
        pytest.skip("uses the 3F layout")
    hand.move(HOLD, wait=True, timeout=8.0, tolerance_deg=0.3)
    settle(hand, HOLD, timeout=8.0)
    name = f"R{joint}"
    others = {j: v for j, v in HOLD.items() if not j.startswith("R")}
    sibling = f"R{1 - joint}"
    rec = Recorder(hand)
    time.sleep(0.15)  # the baseline of the joints that stay
    sim.external_torque(2, joint, -OVER * _t_max(joint))  # extension, against the hold
    try:
        ev = hand.expect_event(EventKind.OVERLOAD, 4.0)
        time.sleep(PUSH_S)
    finally:
        sim.external_torque(2, joint, 0.0)
    assert (
        ev.finger == "right"
        and ev.joint is not None
        and ev.joint.endswith(("middle_joint", "front_joint")[joint])
    )
    flag = (FaultBits.OVERLOAD_J0, FaultBits.OVERLOAD_J1)[joint]
    raised = hand.expect_event(
        lambda e: e.kind is EventKind.FAULT and e.finger == "right" and bool(e.faults & flag), 2.0
    )
    slipped = hand.wait_for(
        lambda s: abs(s.joints[name].position_deg - HOLD[name]) > 1.0, 2.0, "the joint giving way"
    )
    cleared = hand.expect_event(
        lambda e: e.kind is EventKind.FAULT and e.finger == "right" and not (e.faults & flag),
        RECOVERY_TIMEOUT_S,
    )
    back = hand.wait_for(
        lambda s: abs(s.joints[name].position_deg - HOLD[name]) < 0.5,
        RECOVERY_TIMEOUT_S,
        f"{name} back at its target",
    )
    trace = rec.stop()
    worst_joint, worst = trace.worst_disturbance(others)
    deflection = max(abs(p - HOLD[name]) for _, p in trace.positions(name))
    _, sibling_dev = trace.worst_disturbance([sibling])
    hil_metric(f"{sibling} (same finger) worst disturbance", sibling_dev, "°")
    hil_metric(f"{name} slip at {OVER:g}×T_max", deflection, "°")
    hil_metric("other fingers' worst disturbance", worst, "°", limit=f"±{POSITION_PRECISION_DEG}")
    assert raised.timestamp_s is not None and cleared.timestamp_s is not None
    hil_metric("overload flag raised → cleared", cleared.timestamp_s - raised.timestamp_s, "s")
    assert slipped is not None and back is not None
    assert worst <= POSITION_PRECISION_DEG, f"{worst_joint} disturbed by {worst:.3f}°"


def test_torque_below_t_max_does_not_slip(hand, sim) -> None:
    if hand.product_type != "3F":
        pytest.skip("uses the 3F layout")
    hand.move(HOLD, wait=True, timeout=8.0, tolerance_deg=0.3)
    settle(hand, HOLD, timeout=8.0)
    sim.external_torque(1, 0, -UNDER * _t_max(0))
    try:
        time.sleep(0.5)
        state = hand.state()
    finally:
        sim.external_torque(1, 0, 0.0)
    assert not (state.faults.get("left", FaultBits.NONE) & FaultBits.OVERLOAD_J0)
    with pytest.raises(TimeoutError):
        hand.expect_event(EventKind.OVERLOAD, 0.2)
