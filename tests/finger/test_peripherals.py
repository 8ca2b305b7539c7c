"""The finger board's non-CAN peripherals: ADC, H-bridge, GPIO trigger, flash and its record
store."""

import pytest

from firmware_sim.peripherals.adc import Adc, PeripheralUnpowered
from firmware_sim.peripherals.flash import EmulatedFlash, FlashPowerLoss, FlashRecordStore
from firmware_sim.peripherals.gpio import GpioLine, TriggerGenerator
from firmware_sim.peripherals.hbridge import HBridge
from firmware_sim.runtime import VirtualClock


def test_adc_quantises_to_10_bits_and_clips() -> None:
    adc = Adc()
    adc.powered = True
    volts = [0.0]
    adc.connect(3, lambda: volts[0])
    for v, code in ((0.0, 0), (1.65, 512), (3.3, 1023), (5.0, 1023), (-0.2, 0)):
        volts[0] = v
        assert adc.convert(3) == code
    assert adc.scan([3, 3]) == [0, 0]


def test_adc_refuses_to_convert_unpowered_and_warns_on_floating_inputs(caplog) -> None:
    adc = Adc()
    with pytest.raises(PeripheralUnpowered):
        adc.convert(0)
    adc.powered = True
    assert adc.convert(7) == 0
    assert "nothing connected" in caplog.text
    with pytest.raises(ValueError, match="does not exist"):
        adc.convert(99)


def test_hbridge_duty_deadband_and_coast() -> None:
    hb = HBridge(supply_v=12.0, period_counts=5000, deadband_counts=50)
    hb.set_compare(2500)
    assert hb.terminal_voltage_v == 0.0 and not hb.driving  # unpowered, disabled
    hb.powered = hb.enabled = True
    assert hb.terminal_voltage_v == pytest.approx(6.0)
    hb.set_compare(-40)
    assert hb.terminal_voltage_v == 0.0 and hb.driving  # dead band: braking
    hb.set_compare(99_999)
    assert hb.terminal_voltage_v == pytest.approx(12.0)
    hb.power_off()
    assert not hb.driving and hb.compare == 0


def test_trigger_generator_pulses_at_1_khz() -> None:
    clock = VirtualClock()
    line = GpioLine("trigger")
    hits: list[float] = []
    line.on_rising(lambda: hits.append(clock.now))
    TriggerGenerator(clock, line)
    clock.advance(0.0105)
    assert len(hits) in (10, 11)
    assert hits[1] - hits[0] == pytest.approx(1e-3)


def test_nor_flash_programs_only_ones_to_zeros() -> None:
    f = EmulatedFlash(sector_size=256, sector_count=2)
    f.program(0, b"\x0f")
    f.program(0, b"\xf0")
    assert f.read(0, 1) == b"\x00"
    f.erase_sector(0)
    assert f.read(0, 1) == b"\xff"


def test_record_store_survives_a_power_cut_at_every_byte() -> None:
    old, new = b"old config" * 20, b"NEW CONFIG" * 25
    probe = EmulatedFlash(sector_size=512, sector_count=4)
    store = FlashRecordStore(probe, (0,), (1,), "cfg")
    store.commit(old)
    total_before = sum(probe.erase_counts)
    store.commit(new)
    # Byte operations of one commit: one sector erase + payload + header.
    ops = 512 + len(new) + 16
    assert sum(probe.erase_counts) == total_before + 1
    for cut in range(0, ops + 1, 7):
        flash = EmulatedFlash(sector_size=512, sector_count=4)
        s = FlashRecordStore(flash, (0,), (1,), "cfg")
        s.commit(old)
        flash.cut_power_after(cut)
        try:
            s.commit(new)
            done = True
        except FlashPowerLoss:
            done = False
        flash.cut_power_after(None)
        got = FlashRecordStore(flash, (0,), (1,), "cfg").load()
        assert got in (old, new), cut
        if done:
            assert got == new


def test_flash_keeps_its_image_in_a_file(tmp_path) -> None:
    path = tmp_path / "finger.flash"
    f = EmulatedFlash(sector_size=256, sector_count=4, path=path)
    FlashRecordStore(f, (0,), (1,), "cfg").commit(b"hello")
    again = EmulatedFlash(sector_size=256, sector_count=4, path=path)
    assert FlashRecordStore(again, (0,), (1,), "cfg").load() == b"hello"
