"""One finger module as a board: plant + peripherals + firmware, on a clock and a CAN medium.

::

    clock = VirtualClock(seed=1)
    medium = CanMedium(clock, bitrate=500_000)
    finger = FingerBoard(clock, medium, slot=2, seed=7)   # bench: its own 1 kHz trigger
    finger.power_on()
    clock.advance(0.1)                                    # boots, announces itself as node 2
    finger.plant.apply_external_torque(1, 2.0)            # fault injection through the plant

Wiring (hand-spec §2–4):

* the :class:`~firmware_sim.plant.FingerPlant` steps every millisecond at clock priority
  :data:`PLANT_PRIORITY` (before the trigger edge), powered or not: physics does not stop when the
  board does;
* its sensors reach the firmware only through the board's peripherals (:mod:`.hal`): the shunt
  amplifiers, film amplifiers, thermistor dividers, the slot's detection voltage, the supply divider
  and the MCU's temperature sensor into the 10-bit :class:`~firmware_sim.peripherals.adc.Adc`; the
  Hall encoders as counts; two :class:`~firmware_sim.peripherals.hbridge.HBridge` drive the motors;
* the :class:`~firmware_sim.peripherals.mcp2515.Mcp2515` is attached to ``medium`` while the board
  is powered (pass ``medium=None`` when something else, e.g. a slot's CAN switch, attaches
  :attr:`FingerBoard.mcp2515`);
* the hardware trigger comes from ``trigger`` (the main board's line) or, on a bench, from a
  :class:`~firmware_sim.peripherals.gpio.TriggerGenerator` of the board's own;
* the :class:`~firmware_sim.peripherals.flash.EmulatedFlash` belongs to the board object and keeps
  its contents across power cycles (and across processes with ``flash_path``).

Power: :meth:`FingerBoard.power_on` / :meth:`FingerBoard.power_off`, or a ``supply`` callable
(volts) that the board watches every millisecond: above :data:`POWER_GOOD_V` it boots (after
:data:`BOOT_DELAY_S`), below :data:`POWER_LOST_V` it dies at once. A power cut in the middle of a
flash write (:meth:`EmulatedFlash.cut_power_after`) powers the board off there and then.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from pathlib import Path

from firmware_sim.assembly import slots
from firmware_sim.bus.port import CanWire
from firmware_sim.firmware.finger.config import FLASH_SECTOR_SIZE, FLASH_SECTORS
from firmware_sim.firmware.finger.firmware import FingerFirmware
from firmware_sim.firmware.finger.hal import (
    ADC_CURRENT,
    ADC_FILM,
    ADC_MCU_TEMPERATURE,
    ADC_NTC,
    ADC_SLOT,
    ADC_SUPPLY,
    MCU_SENSOR_V_AT_25C,
    MCU_SENSOR_V_PER_K,
    SUPPLY_DIVIDER,
    FingerBoardDesign,
    FingerHal,
)
from firmware_sim.peripherals.adc import Adc
from firmware_sim.peripherals.analog import CurrentSenseAmplifier, ThermistorDivider
from firmware_sim.peripherals.flash import EmulatedFlash, FlashPowerLoss
from firmware_sim.peripherals.gpio import GpioLine, TriggerGenerator
from firmware_sim.peripherals.hbridge import HBridge
from firmware_sim.peripherals.mcp2515 import Mcp2515
from firmware_sim.plant import DcMotor, FingerPlant, FingerPlantParams
from firmware_sim.runtime import Clock, Task

log = logging.getLogger(__name__)

PLANT_PERIOD_S = 1e-3
PLANT_PRIORITY = -10
"""Plants step before the trigger edge (the hand's trigger runs at -5)."""
TRIGGER_PRIORITY = -5
BOOT_DELAY_S = 0.005
"""Supply good to the firmware's first instruction (MCU reset, clock start-up; assumption)."""
POWER_GOOD_V = 10.0
POWER_LOST_V = 6.0
MCU_SELF_HEATING_K = 5.0
"""The MCU sits this much above the air in the closed knuckle (assumption)."""


def _encoder(plant: FingerPlant, joint: int) -> Callable[[], int]:
    hall, axis = plant.halls[joint], plant.joints[joint]

    def read() -> int:
        return hall.read_counts(axis.angle_rad)

    return read


def _shunt(motor: DcMotor) -> Callable[[], float]:
    def current() -> float:
        return motor.current_a

    return current


class FingerBoard:
    """A finger module: :attr:`plant`, its peripherals and (while powered) :attr:`firmware`.

    :param clock: the simulation clock.
    :param medium: the CAN bus to attach to while powered (None: attach :attr:`mcp2515` yourself).
    :param slot: the slot it sits in (its detection voltage from :mod:`firmware_sim.assembly.slots`)
        — or give ``slot_voltage``, a callable returning the detection pin's volts.
    :param supply: callable giving the supply volts (watched every ms); None: use power_on/off.
    :param trigger: the hardware trigger line; None: the board makes its own 1 kHz trigger.
    :param seed: seeds the plant's part tolerances and noise.
    :param flash: an existing flash to reuse (a finger moved between hands keeps its memory).
    :param flash_path: keep the flash image in this file.
    :param bitrate: CAN bit rate the firmware configures (default: the medium's, else 500 kbit/s).
    """

    def __init__(
        self,
        clock: Clock,
        medium: CanWire | None = None,
        *,
        slot: int | None = None,
        slot_voltage: Callable[[], float] | None = None,
        supply: Callable[[], float] | None = None,
        trigger: GpioLine | None = None,
        seed: int = 0,
        flash: EmulatedFlash | None = None,
        flash_path: str | Path | None = None,
        name: str | None = None,
        bitrate: int | None = None,
        plant_params: FingerPlantParams | None = None,
        design: FingerBoardDesign | None = None,
    ) -> None:
        if slot_voltage is None:
            if slot is None:
                raise ValueError("give the board a slot or a slot_voltage source")
            if slot not in slots.SLOT_DETECTION_V:
                raise ValueError(f"slot {slot} does not exist ({sorted(slots.SLOT_DETECTION_V)})")
            nominal = slots.SLOT_DETECTION_V[slot]
            slot_voltage = functools.partial(float, nominal)
        self.clock = clock
        self.medium = medium
        self.name = name or (f"finger{slot}" if slot is not None else "finger")
        self.bitrate = bitrate or (medium.bitrate if medium is not None else 500_000)
        self.design = design or FingerBoardDesign()
        self.plant = FingerPlant(plant_params, seed=seed)
        self.flash = flash or EmulatedFlash(
            sector_size=FLASH_SECTOR_SIZE, sector_count=FLASH_SECTORS, path=flash_path
        )
        self.bridges = (HBridge(), HBridge())
        for j in (0, 1):
            self.plant.connect_drive(j, self.bridges[j])
        self.mcp2515 = Mcp2515(clock, name=self.name)
        self._supply = supply
        self.adc = self._make_adc(slot_voltage, supply, seed)
        self._external_trigger = trigger
        self._trigger_in = GpioLine(f"{self.name}-trigger-in")
        """The firmware's trigger input (the board forwards the edges to catch a power cut)."""
        self._own_trigger: TriggerGenerator | None = None
        self._source_line: GpioLine | None = None
        self.firmware: FingerFirmware | None = None
        self.powered = False
        self._boot_task: Task | None = None
        self._attached = False
        self.power_cycles = 0
        self._plant_task = clock.call_every(
            PLANT_PERIOD_S,
            self._step_plant,
            name=f"{self.name}:plant",
            priority=PLANT_PRIORITY,
        )
        self._supply_task: Task | None = None
        if supply is not None:
            self._supply_task = clock.call_every(
                PLANT_PERIOD_S, self._watch_supply, name=f"{self.name}:supply", priority=-9
            )

    # ---- wiring -------------------------------------------------------------------------------

    def _make_adc(
        self, slot_voltage: Callable[[], float], supply: Callable[[], float] | None, seed: int
    ) -> Adc:
        plant, d = self.plant, self.design
        adc = Adc(vref_v=d.adc_vref_v)
        for j, ch in enumerate(ADC_CURRENT):
            motor = plant.joints[j].motor
            amp = CurrentSenseAmplifier(_shunt(motor), d.current_sense, seed, f"shunt{j}")
            adc.connect(ch, amp)
        for k, ch in enumerate(ADC_FILM):
            adc.connect(ch, plant.films[k].voltage)
        for j, ch in enumerate(ADC_NTC):
            temp = functools.partial(plant.winding_temperature_c, j)
            adc.connect(ch, ThermistorDivider(temp, d.thermistor))
        adc.connect(ADC_SLOT, slot_voltage)
        nominal = d.nominal_supply_v

        def supply_pin() -> float:
            return (supply() if supply is not None else nominal) / SUPPLY_DIVIDER

        adc.connect(ADC_SUPPLY, supply_pin)

        def mcu_sensor() -> float:
            t = plant.joints[0].thermal.ambient_c + MCU_SELF_HEATING_K
            return MCU_SENSOR_V_AT_25C + (t - 25.0) * MCU_SENSOR_V_PER_K

        adc.connect(ADC_MCU_TEMPERATURE, mcu_sensor)
        return adc

    def _hal(self) -> FingerHal:
        plant = self.plant
        chip = self.mcp2515
        return FingerHal(
            adc=self.adc,
            encoders=(_encoder(plant, 0), _encoder(plant, 1)),
            bridges=self.bridges,
            trigger=self._trigger_in,
            can_spi=chip,
            can_int=lambda: chip.int_asserted,
            can_int_subscribe=self._subscribe_int,
            flash=self.flash,
            design=self.design,
        )

    def _subscribe_int(self, handler: Callable[[bool], None]) -> Callable[[], None]:
        def isr(asserted: bool) -> None:
            try:
                handler(asserted)
            except FlashPowerLoss as exc:
                self._cut(exc)

        return self.mcp2515.on_int(isr)

    # ---- power ----------------------------------------------------------------------------------

    def power_on(self) -> None:
        """Supply up: the board boots after :data:`BOOT_DELAY_S`."""
        if self.powered:
            return
        self.powered = True
        self.power_cycles += 1
        self.adc.powered = True
        for b in self.bridges:
            b.powered = True
        self.mcp2515.reset()
        if self.medium is not None and not self._attached:
            self.medium.attach(self.mcp2515, name=self.name)
            self._attached = True
        line = self._external_trigger
        if line is None:
            line = GpioLine(f"{self.name}-bench-trigger")
            self._own_trigger = TriggerGenerator(
                self.clock, line, period_s=PLANT_PERIOD_S, priority=TRIGGER_PRIORITY
            )
        self._source_line = line
        line.on_rising(self._on_trigger_edge)
        self._boot_task = self.clock.call_later(BOOT_DELAY_S, self._boot, name=f"{self.name}:boot")

    def power_off(self) -> None:
        """Supply gone: the firmware stops at once, RAM is lost, the flash keeps what it had."""
        if not self.powered:
            return
        self.powered = False
        if self._boot_task is not None:
            self._boot_task.cancel()
            self._boot_task = None
        if self.firmware is not None:
            self.firmware.stop()
            self.firmware = None
        if self._source_line is not None:
            self._source_line.remove_handler(self._on_trigger_edge)
            self._source_line = None
        if self._own_trigger is not None:
            self._own_trigger.stop()
            self._own_trigger = None
        for b in self.bridges:
            b.power_off()
        self.adc.powered = False
        self.flash.cut_power_after(None)
        if self._attached and self.medium is not None:
            self.medium.detach(self.name)
            self._attached = False
        self.mcp2515.reset()

    def _boot(self) -> None:
        self._boot_task = None
        fw = FingerFirmware(
            self.clock,
            self._hal(),
            slot_for_voltage=slots.slot_for_voltage,
            bitrate=self.bitrate,
        )
        self.firmware = fw
        try:
            fw.boot()
        except FlashPowerLoss as exc:
            self._cut(exc)

    def _on_trigger_edge(self) -> None:
        if self.firmware is None:
            return
        try:
            self._trigger_in.pulse()
        except FlashPowerLoss as exc:
            self._cut(exc)

    def _cut(self, exc: FlashPowerLoss) -> None:
        log.warning("%s: power cut during a flash write (%s)", self.name, exc)
        self.power_off()

    def _watch_supply(self) -> None:
        supply = self._supply
        if supply is None:
            return
        v = supply()
        if not self.powered and v >= POWER_GOOD_V:
            self.power_on()
        elif self.powered and v < POWER_LOST_V:
            self.power_off()

    def _step_plant(self) -> None:
        self.plant.step(PLANT_PERIOD_S)

    # ---- introspection ----

    @property
    def node(self) -> int | None:
        """The CAN node id the running firmware took (None while off or booting)."""
        return None if self.firmware is None else self.firmware.node

    def close(self) -> None:
        """Power off and stop stepping the plant (the board leaves the clock)."""
        self.power_off()
        self._plant_task.cancel()
        if self._supply_task is not None:
            self._supply_task.cancel()

    def __repr__(self) -> str:
        state = "off" if not self.powered else f"node {self.node}"
        return f"<FingerBoard {self.name} {state}>"
