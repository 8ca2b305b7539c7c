"""The pico (palm) board, assembled: firmware + peripherals + the palm's plant, on one clock.

::

    clock = VirtualClock(seed=1)
    pico = PicoBoard(clock, seed=1)
    pico.power_on()
    status = decode_status(pico.spi_transfer(encode(command)))   # one chip-select frame

Wiring (spec §4, seed 3.3.2): two Hall encoders, two H-bridges (12 V motor rail), a 10-bit ADC
(two shunt amplifiers, four film-sensor amplifiers, two thermistor dividers: the map is in
:mod:`firmware_sim.firmware.pico.hal`), the SPI slave (:mod:`firmware_sim.firmware.pico.spi_slave`)
and the hardware trigger input. In a full hand the main board owns the trigger line and passes it
in; alone on a bench the board makes its own 1 kHz trigger.

The plant steps every 1 ms at priority :data:`PLANT_PRIORITY` (before the trigger at the same
instant), so each sample sees the physics integrated up to its own time under the duty the
previous sample wrote. The plant runs whether or not the board is powered: an unpowered palm
base coasts under outside torque.

Fault injection goes through :attr:`PicoBoard.plant` (:class:`~firmware_sim.assembly.palm_plant.
PalmPlant`): ``apply_contact(y_m, z_m, force_n)``, ``apply_external_torque(joint, torque_nm)``,
``heat_motor``, ``set_ambient``, ``set_joint_angle``; and through :meth:`PicoBoard.spi_transfer`
with whatever bytes a test likes.
"""

from __future__ import annotations

import math
from functools import partial

from firmware_sim.assembly.palm_plant import PalmPlant, PalmPlantParams
from firmware_sim.firmware.finger.tuning import MOTOR_SUPPLY_V, SAMPLE_PERIOD_S
from firmware_sim.firmware.pico.firmware import PicoFirmware
from firmware_sim.firmware.pico.hal import (
    ADC_CURRENT_CHANNELS,
    ADC_FILM_CHANNELS,
    ADC_NTC_CHANNELS,
    PicoBoardDesign,
    PicoHal,
)
from firmware_sim.firmware.pico.palm_tactile import PalmCalibration, PalmContactEstimate
from firmware_sim.firmware.pico.spi_slave import PicoSpiSlave
from firmware_sim.peripherals.adc import Adc
from firmware_sim.peripherals.analog import CurrentSenseAmplifier, ThermistorDivider
from firmware_sim.peripherals.gpio import GpioLine, TriggerGenerator
from firmware_sim.peripherals.hbridge import HBridge
from firmware_sim.runtime import Clock, Task

PLANT_PRIORITY = -10
"""Scheduler priority of the plant step (runs before the trigger due at the same instant)."""


class PicoBoard:
    """One pico board with its palm plant.

    :param clock: the simulator's clock (virtual or real time).
    :param seed: seeds the plant's part tolerances and noise.
    :param trigger: the hand's hardware trigger line; None: the board makes its own 1 kHz one.
    :param params: the palm's physical parameters (defaults: :mod:`firmware_sim.assembly.
        palm_plant`).
    """

    def __init__(
        self,
        clock: Clock,
        seed: int = 0,
        *,
        trigger: GpioLine | None = None,
        params: PalmPlantParams | None = None,
    ) -> None:
        self.clock = clock
        self.plant = PalmPlant(params, seed=seed)
        design = PicoBoardDesign()
        adc = Adc(bits=10, vref_v=design.adc_vref_v, channel_count=8)
        plant = self.plant
        for j, ch in enumerate(ADC_CURRENT_CHANNELS):
            adc.connect(
                ch,
                CurrentSenseAmplifier(
                    partial(plant.motor_current_a, j),
                    design.current_sense,
                    seed,
                    f"palm/shunt{j}",
                ),
            )
        for i, ch in enumerate(ADC_FILM_CHANNELS):
            adc.connect(ch, partial(plant.film_voltage, i))
        for j, ch in enumerate(ADC_NTC_CHANNELS):
            adc.connect(
                ch,
                ThermistorDivider(partial(plant.winding_temperature_c, j), design.thermistor),
            )
        bridges = (HBridge(supply_v=MOTOR_SUPPLY_V), HBridge(supply_v=MOTOR_SUPPLY_V))
        for j, b in enumerate(bridges):
            plant.connect_drive(j, b)
        self._own_trigger: TriggerGenerator | None = None
        self._makes_trigger = trigger is None
        if trigger is None:
            trigger = GpioLine("pico.trigger")
            self._own_trigger = TriggerGenerator(clock, trigger, period_s=SAMPLE_PERIOD_S)
        self.trigger = trigger
        self.hal = PicoHal(
            adc=adc,
            bridges=bridges,
            encoders=(partial(plant.hall_counts, 0), partial(plant.hall_counts, 1)),
            trigger=trigger,
            design=design,
        )
        self.firmware = PicoFirmware(self.hal, clock, PalmCalibration())
        self.spi = PicoSpiSlave(self.firmware)
        self._plant_task: Task = clock.call_every(
            SAMPLE_PERIOD_S, self._step_plant, name="pico.plant", priority=PLANT_PRIORITY
        )
        self._last_step_ns = clock.now_ns

    def _arm(self) -> None:
        clock = self.clock
        self._plant_task = clock.call_every(
            SAMPLE_PERIOD_S, self._step_plant, name="pico.plant", priority=PLANT_PRIORITY
        )
        self._last_step_ns = clock.now_ns
        if self._makes_trigger:
            self._own_trigger = TriggerGenerator(clock, self.trigger, period_s=SAMPLE_PERIOD_S)

    # -- power -------------------------------------------------------------------------------
    @property
    def powered(self) -> bool:
        """True while the board has its supply."""
        return self.firmware.running

    def power_on(self) -> None:
        """Supply on: the firmware boots (readings valid after its boot time, joints off)."""
        if self.firmware.running:
            return
        if self._plant_task.cancelled:  # powered again after close(): back on the clock
            self._arm()
        self.spi.reset()
        self.firmware.start()

    def power_off(self) -> None:
        """Supply off: the firmware stops, the bridges open, MISO floats (reads 0xFF)."""
        self.firmware.stop()

    def close(self) -> None:
        """Power off and detach from the clock (the plant and the board's own trigger stop);
        a later :meth:`power_on` attaches again."""
        self.power_off()
        self._plant_task.cancel()
        if self._own_trigger is not None:
            self._own_trigger.stop()
            self._own_trigger = None

    # -- the SPI link ------------------------------------------------------------------------
    def spi_transfer(self, data: bytes) -> bytes:
        """One chip-select frame, full duplex: ``data`` in on MOSI, the same number of bytes out
        on MISO (the status prepared before the transfer)."""
        return self.spi.transfer(bytes(data))

    # -- readings (what the firmware computed at its last sample) -------------------------------
    @property
    def palm_contact(self) -> PalmContactEstimate:
        """Eq. 3.4 on the last sample: combined force (N) and contact point (m, NaN if none)."""
        return self.firmware.palm

    @property
    def palm_channels_n(self) -> tuple[float, float, float, float]:
        """The four palm film forces (N) the firmware reads, filtered, s0…s3."""
        return self.firmware.film_forces_n

    def joint_angle_rad(self, joint: int) -> float:
        """The firmware's measured angle of palm joint ``joint`` (rad)."""
        return self.firmware.joints[joint].angle_rad

    @property
    def version(self) -> str:
        """The pico firmware's version text."""
        return self.firmware.version

    # -- internals -----------------------------------------------------------------------------
    def _step_plant(self) -> None:
        now = self.clock.now_ns
        dt_ns = now - self._last_step_ns
        self._last_step_ns = now
        if dt_ns > 0:
            self.plant.step(dt_ns * 1e-9)

    def __repr__(self) -> str:
        angles = ", ".join(f"{math.degrees(j.angle_rad):.2f}°" for j in self.plant.joints)
        return f"<PicoBoard {'on' if self.powered else 'off'}, joints {angles}>"
