"""The palm power module, the slot soft-start switch and the detection connector."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_sim.power import (
    POWER_GOOD_FRACTION,
    SOFT_START_RAMP_S,
    DetectionAdc,
    PowerModule,
    SlotConnector,
    SlotOccupied,
    SlotPowerSwitch,
)
from firmware_sim.power.rails import UVLO_FALLING_V, UVLO_RISING_V
from firmware_sim.runtime import VirtualClock


def test_rails_regulate_from_24v_and_lock_out_with_hysteresis() -> None:
    pm = PowerModule()
    assert pm.rail_12v.voltage == 12.0 and pm.rail_5v.voltage == 5.0
    pm.set_input_voltage(UVLO_FALLING_V + 0.5)
    assert pm.rails_up  # still above the falling threshold
    pm.set_input_voltage(UVLO_FALLING_V - 0.1)
    assert not pm.rails_up and pm.rail_12v.voltage == 0.0 and pm.brownouts == 1
    pm.set_input_voltage(UVLO_RISING_V - 0.1)
    assert not pm.rails_up  # hysteresis: needs the rising threshold
    pm.set_input_voltage(UVLO_RISING_V)
    assert pm.rails_up
    with pytest.raises(ValueError):
        pm.set_input_voltage(-1.0)


def test_input_current_follows_the_loads() -> None:
    pm = PowerModule()
    pm.rail_12v.add_load("finger", lambda: 1.0)
    pm.rail_5v.add_load("logic", lambda: 0.5)
    # (12 W + 2.5 W) / 0.9 / 24 V
    assert pm.input_current_a == pytest.approx(14.5 / 0.9 / 24.0)


def test_soft_start_ramps_linearly_and_power_good_at_ninety_percent() -> None:
    clock = VirtualClock()
    pm = PowerModule()
    sw = SlotPowerSwitch(pm.rail_12v, clock)
    assert sw.output_voltage == 0.0 and not sw.power_good
    sw.enable()
    clock.advance(SOFT_START_RAMP_S / 2)
    assert sw.output_voltage == pytest.approx(6.0)
    assert not sw.power_good
    clock.advance(SOFT_START_RAMP_S * (POWER_GOOD_FRACTION - 0.5) - 1e-6)
    assert not sw.power_good
    clock.advance(2e-6)
    assert sw.power_good
    clock.advance(SOFT_START_RAMP_S)
    assert sw.output_voltage == 12.0
    sw.disable()
    assert sw.output_voltage == 0.0 and not sw.power_good


def test_overcurrent_latches_until_enable_is_cycled() -> None:
    clock = VirtualClock()
    sw = SlotPowerSwitch(PowerModule().rail_12v, clock)
    load = [0.3]
    sw.set_load(lambda: load[0])
    sw.enable()
    clock.advance(0.02)
    assert not sw.fault and sw.output_current_a == pytest.approx(0.3)
    load[0] = 2.0  # above the 1.5 A trip level: trips after the breaker delay, not at once
    assert not sw.fault
    clock.advance(0.002)
    assert not sw.fault
    clock.advance(0.004)
    assert sw.fault and sw.output_voltage == 0.0
    sw.disable()
    sw.enable()
    clock.advance(0.02)
    load[0] = 5.0  # a short: at once
    assert sw.fault and sw.output_voltage == 0.0
    load[0] = 0.3
    assert sw.fault  # latched
    sw.disable()
    sw.enable()
    clock.advance(0.02)
    assert not sw.fault and sw.power_good


def test_brownout_restarts_the_ramp() -> None:
    clock = VirtualClock()
    pm = PowerModule()
    sw = SlotPowerSwitch(pm.rail_12v, clock)
    sw.enable()
    clock.advance(0.05)
    assert sw.power_good
    pm.set_input_voltage(10.0)
    assert sw.output_voltage == 0.0
    pm.set_input_voltage(24.0)
    assert sw.output_voltage == pytest.approx(0.0)  # ramp starts again from 0 V
    clock.advance(SOFT_START_RAMP_S / 4)
    assert sw.output_voltage == pytest.approx(3.0)


def _connector(clock: VirtualClock, volts: float = 1.1) -> SlotConnector:
    sw = SlotPowerSwitch(PowerModule().rail_12v, clock)
    return SlotConnector(1, volts, sw, clock, np.random.default_rng(5))


def test_connector_is_open_when_empty_and_bounces_then_settles_on_plug() -> None:
    clock = VirtualClock()
    con = _connector(clock)
    assert con.detection_voltage == 0.0 and not con.contact
    con.plug("finger")
    seen = []
    for _ in range(60):
        seen.append(con.contact)
        clock.advance(0.0001)
    assert True in seen and False in seen  # it chatters in the first 6 ms
    clock.advance(0.01)
    assert con.contact and con.detection_voltage == 1.1
    with pytest.raises(SlotOccupied):
        con.plug("another")
    assert con.unplug() == "finger"
    assert con.detection_voltage == 0.0 and con.supply_voltage == 0.0


def test_connector_supply_and_bus_need_contact_power_and_switch() -> None:
    clock = VirtualClock()
    con = _connector(clock)
    con.plug("finger")
    clock.advance(0.01)
    assert con.supply_voltage == 0.0  # the switch is off
    con.switch.enable()
    con.comm_enabled = True
    assert not con.bus_connected  # not yet power good
    clock.advance(0.02)
    assert con.supply_voltage == 12.0 and con.bus_connected
    con.unplug()
    assert not con.bus_connected


def test_adc_quantises_ten_bits_and_clips() -> None:
    adc = DetectionAdc(np.random.default_rng(0), noise_v=0.0)
    assert adc.convert(0.0) == 0
    assert adc.convert(3.3) == 1023
    assert adc.convert(5.0) == 1023
    assert adc.to_volts(adc.convert(1.65)) == pytest.approx(1.65, abs=3.3 / 1023)
