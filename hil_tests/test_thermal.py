"""Thermal protection: sustained current heats the motor; the board derates, stops, and says so.

The finger firmware's guard (emulator assumptions, the seed only says a sensor protects the motor):
from 70 °C the current limit falls linearly to 30 % at 90 °C; at 90 °C the motor stops and the
OVERTEMP fault latches until the winding is below 60 °C. A motor stalled at a high current in a
hot place (the ambient raised through the plant's public API) heats past both thresholds.
"""

from __future__ import annotations

import math
import statistics
import time

import pytest

from hil_tests.helpers import SLOTS, next_states
from host_sdk.events import EventKind
from protocol.host import FaultBits, JointMode

DERATE_START_C = 70.0
STOP_C = 90.0
DERATE_FLOOR = 0.3
JOINT0_LIMIT_MA = 700.0
"""Joint 0's current limit (hand-spec §2)."""

COMMAND_MA = 650.0
HOT_AMBIENT_C = 88.0
"""The air around joint 0's motor in this test, °C (a blocked cooling path): hot enough that the
stalled motor passes 90 °C even derated. Only joint 0's: joint 1 holds its position meanwhile."""

STOP_TIMEOUT_S = 30.0


def _derated_limit(temp_c: float) -> float:
    frac = min(max((temp_c - DERATE_START_C) / (STOP_C - DERATE_START_C), 0.0), 1.0)
    return JOINT0_LIMIT_MA * (1.0 - frac * (1.0 - DERATE_FLOOR))


@pytest.mark.slow
def test_sustained_current_derates_then_stops(hand, sim, emulated_hand, hil_metric) -> None:
    from firmware_sim.plant.contact import SpringObstacle

    if "left" not in hand.fingers_present:
        pytest.skip("no left finger")
    hand.move({"L0": 0.0, "L1": 0.0}, wait=True, timeout=8.0)
    plant = sim.finger(SLOTS["left"]).plant
    obstacle = SpringObstacle(0, 0.011, touch_angles_rad=(math.radians(20.0), 0.0))
    emulated_hand.call(lambda: plant.add_contact_source(obstacle))
    emulated_hand.call(lambda: setattr(plant.joints[0].thermal, "ambient_c", HOT_AMBIENT_C))
    sim.motor_temperature(SLOTS["left"], 0, 80.0)
    try:
        hand.set_current({"L0": COMMAND_MA})
        hand.wait_for(
            lambda s: s.joints["L0"].position_deg > 19.0 and abs(s.joints["L0"].velocity_dps) < 5,
            4.0,
            "L0 pressing on the object",
        )
        time.sleep(0.3)
        states = next_states(hand, 10)
        temp = statistics.fmean(s.joints["L0"].temperature_c for s in states)
        current = statistics.fmean(s.joints["L0"].current_ma for s in states)
        limit = statistics.fmean(_derated_limit(s.joints["L0"].temperature_c) for s in states)
        hil_metric("L0 current derated", current, "mA", limit=f"≈{limit:.0f} at {temp:.1f} °C")
        assert current < COMMAND_MA * 0.95, f"no derating at {temp:.1f} °C: {current:.0f} mA"
        assert abs(current - limit) < 0.15 * limit, (
            f"at {temp:.1f} °C the current is {current:.0f} mA, the derated limit {limit:.0f} mA"
        )
        ev = hand.expect_event(
            lambda e: (
                e.kind is EventKind.FAULT
                and e.finger == "left"
                and bool(e.faults & FaultBits.OVERTEMP_J0)
            ),
            STOP_TIMEOUT_S,
        )
        stopped = hand.wait_for(
            lambda s: s.joints["L0"].mode is JointMode.IDLE, 1.0, "L0 stopped (IDLE)"
        )
        hil_metric("L0 stop temperature", stopped.joints["L0"].temperature_c, "°C", limit="≥ 90")
        assert ev.faults is not None
        assert stopped.joints["L0"].temperature_c >= STOP_C - 1.0
    finally:
        hand.stop()
        emulated_hand.call(lambda: plant.set_ambient(25.0))  # both motors back to 25 °C air
        emulated_hand.call(lambda: plant.remove_contact_source(obstacle))
    # Recovery as designed: the stop latches until the winding is below 60 °C and the host
    # releases the hand (STOP RELEASE clears latched faults); then the joint takes commands.
    sim.motor_temperature(SLOTS["left"], 0, 40.0)
    time.sleep(0.1)
    hand.release()
    hand.wait_for(
        lambda s: not (s.faults.get("left", FaultBits.NONE) & FaultBits.OVERTEMP_J0),
        3.0,
        "the OVERTEMP flag cleared after cooling",
    )
    hand.move({"L0": 10.0}, wait=True, timeout=8.0)
