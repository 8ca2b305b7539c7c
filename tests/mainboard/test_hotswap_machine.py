"""The hot-swap state machine against the real power and detection models (no CAN yet)."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.firmware.main.hotswap import (
    ALLOWED,
    DETECT_DEBOUNCE_S,
    FaultReason,
    HotSwapManager,
    IllegalTransition,
    SlotEvent,
    SlotState,
)
from firmware_sim.power import DetectionAdc, PowerModule, SlotConnector, SlotPins, SlotPowerSwitch
from firmware_sim.runtime import VirtualClock

# A stand-in detection table for these unit tests (the hand's own is firmware_sim.assembly.slots).
VOLTS = {1: 0.6, 2: 1.2, 3: 1.8}


def lookup(v: float) -> int | None:
    for slot, nominal in VOLTS.items():
        if abs(v - nominal) <= 0.1:
            return slot
    return None


class Rig:
    def __init__(self) -> None:
        self.clock = VirtualClock(seed=3)
        self.power = PowerModule()
        adc = DetectionAdc(self.clock.child_rng("adc"))
        self.connectors = {
            n: SlotConnector(
                n,
                v,
                SlotPowerSwitch(self.power.rail_12v, self.clock),
                self.clock,
                self.clock.child_rng(f"slot{n}"),
            )
            for n, v in VOLTS.items()
        }
        self.mgr = HotSwapManager({n: SlotPins(c, adc) for n, c in self.connectors.items()}, lookup)
        self.events: list[SlotEvent] = []
        self.mgr.add_listener(self.events.append)
        self.clock.call_every(0.001, lambda: self.mgr.tick(self.clock.now), name="main-tick")

    def states(self, slot: int) -> list[SlotState]:
        return [e.new for e in self.events if e.slot == slot]


def test_plug_goes_through_debounce_soft_start_boot_in_order() -> None:
    rig = Rig()
    con = rig.connectors[2]
    con.plug("finger")
    t_plug = rig.clock.now
    rig.clock.advance(0.2)
    assert rig.states(2)[:3] == [SlotState.DETECTING, SlotState.POWERING, SlotState.BOOTING]
    powering = next(e for e in rig.events if e.new is SlotState.POWERING)
    booting = next(e for e in rig.events if e.new is SlotState.BOOTING)
    assert powering.t - t_plug >= DETECT_DEBOUNCE_S
    assert booting.t - powering.t >= 0.009  # 90 % of a 10 ms ramp
    assert con.comm_enabled and con.switch.power_good
    rig.mgr.machines[2].notify_boot(rig.clock.now)
    rig.clock.advance(0.002)
    assert rig.mgr.state(2) is SlotState.OPERATIONAL
    assert rig.mgr.state(1) is SlotState.ABSENT and not rig.connectors[1].switch.enabled


def test_comm_is_never_enabled_before_power_good() -> None:
    rig = Rig()
    con = rig.connectors[1]
    violations = []

    def watch() -> None:
        if con.comm_enabled and not con.switch.power_good:
            violations.append(rig.clock.now)

    rig.clock.call_every(0.0001, watch, name="watch", priority=5)
    con.plug("finger")
    rig.clock.advance(0.2)
    assert con.comm_enabled and violations == []


def test_unplug_cuts_power_within_a_few_ms_and_others_are_untouched() -> None:
    rig = Rig()
    for n in (1, 2):
        rig.connectors[n].plug(f"f{n}")
    rig.clock.advance(0.1)
    for n in (1, 2):
        rig.mgr.machines[n].notify_boot(rig.clock.now)

    def heartbeat() -> None:
        for n in (1, 2):
            rig.mgr.machines[n].notify_heard(rig.clock.now)

    hb = rig.clock.call_every(0.01, heartbeat, name="hb")
    rig.clock.advance(0.05)
    assert rig.mgr.operational_slots() == [1, 2]
    rig.connectors[1].unplug()
    t0 = rig.clock.now
    rig.clock.advance(0.005)
    absent = [e for e in rig.events if e.slot == 1 and e.new is SlotState.ABSENT]
    assert absent and absent[0].t - t0 <= 0.0035
    assert not rig.connectors[1].switch.enabled and not rig.connectors[1].comm_enabled
    assert rig.mgr.state(2) is SlotState.OPERATIONAL
    assert rig.connectors[2].switch.enable_count == 1  # slot 2 was never power-cycled
    hb.cancel()


def test_a_finger_moved_to_another_slot_is_recognised_there() -> None:
    rig = Rig()
    finger = "the-finger"
    rig.connectors[1].plug(finger)
    rig.clock.advance(0.1)
    rig.connectors[1].unplug()
    rig.clock.advance(0.01)
    rig.connectors[3].plug(finger)
    rig.clock.advance(0.1)
    assert rig.mgr.state(1) is SlotState.ABSENT
    assert rig.mgr.state(3) is SlotState.BOOTING
    detecting = [e for e in rig.events if e.slot == 3 and e.new is SlotState.POWERING]
    assert detecting[0].detection_v == pytest.approx(VOLTS[3], abs=0.02)


def test_a_detection_voltage_of_another_slot_is_a_fault_and_power_stays_off() -> None:
    rig = Rig()
    rig.connectors[1].detection_v = VOLTS[2]  # a miswired connector
    rig.connectors[1].plug("finger")
    rig.clock.advance(0.2)
    assert rig.mgr.state(1) is SlotState.FAULT
    assert rig.mgr.machines[1].fault is FaultReason.WRONG_DETECTION_VOLTAGE
    assert rig.connectors[1].switch.enable_count == 0
    rig.connectors[1].unplug()
    rig.clock.advance(0.01)
    assert rig.mgr.state(1) is SlotState.ABSENT


def test_boot_timeout_and_silent_finger_are_reported() -> None:
    rig = Rig()
    rig.connectors[1].plug("mute")
    rig.clock.advance(1.0)
    assert rig.mgr.state(1) is SlotState.FAULT
    assert rig.mgr.machines[1].fault is FaultReason.BOOT_TIMEOUT
    assert not rig.connectors[1].switch.enabled

    rig.connectors[2].plug("finger")
    rig.clock.advance(0.1)
    m = rig.mgr.machines[2]
    m.notify_boot(rig.clock.now)
    rig.clock.advance(0.5)
    assert rig.mgr.state(2) is SlotState.SILENT
    assert rig.connectors[2].switch.enabled  # silent is reported, not cut
    m.notify_heard(rig.clock.now)
    rig.clock.advance(0.002)
    assert rig.mgr.state(2) is SlotState.OPERATIONAL


def test_overcurrent_faults_the_slot_and_retry_restarts_it() -> None:
    rig = Rig()
    con = rig.connectors[3]
    draw = [0.2]
    con.switch.set_load(lambda: draw[0])
    con.plug("finger")
    rig.clock.advance(0.1)
    rig.mgr.machines[3].notify_boot(rig.clock.now)
    rig.clock.advance(0.002)
    draw[0] = 5.0
    rig.clock.advance(0.002)
    assert rig.mgr.machines[3].fault is FaultReason.OVERCURRENT
    assert not con.switch.enabled
    draw[0] = 0.2
    rig.mgr.machines[3].retry(rig.clock.now)
    rig.clock.advance(0.1)
    assert rig.mgr.state(3) is SlotState.BOOTING


def test_bounce_shorter_than_debounce_does_not_power_the_slot() -> None:
    rig = Rig()
    con = rig.connectors[1]
    con.plug("finger")
    rig.clock.advance(0.02)
    con.unplug()  # pulled out again before the debounce time
    rig.clock.advance(0.1)
    assert con.switch.enable_count == 0
    assert rig.states(1) == [SlotState.DETECTING, SlotState.ABSENT]


def test_illegal_transitions_are_refused() -> None:
    rig = Rig()
    m = rig.mgr.machines[1]
    with pytest.raises(IllegalTransition):
        m._go(SlotState.OPERATIONAL, 0.0)
    assert SlotState.OPERATIONAL not in ALLOWED[SlotState.ABSENT]


def test_seeded_runs_give_identical_event_traces() -> None:
    def trace() -> list[tuple[int, str, float]]:
        rig = Rig()
        rig.connectors[1].plug("f")
        rig.clock.advance(0.2)
        return [(e.slot, e.new.value, e.t) for e in rig.events]

    assert trace() == trace()


def test_noise_free_adc_reads_the_nominal_voltage() -> None:
    adc = DetectionAdc(np.random.default_rng(0), noise_v=0.0)
    assert adc.to_volts(adc.convert(VOLTS[2])) == pytest.approx(VOLTS[2], abs=0.002)
