"""The pico (palm) board's firmware: 1 kHz sampling on the trigger, position control, protection.

Spec §4: "the same functions as a finger board (the palm rotation motors and the palm tactile
module)", linked to the main board over SPI. On every rising edge of the hardware trigger (1 kHz,
seed 3.3.3) the firmware

1. reads both Hall encoders (0.01° counts) and tracks each joint's speed (α-β tracker);
2. converts the ADC scan: two motor currents, four palm film sensors, two winding thermistors;
3. filters the films (moving average of 5 samples, the vendor config's default) and combines
   them by eq. 3.4 (:mod:`firmware_sim.firmware.pico.palm_tactile`);
4. runs the protection (:mod:`firmware_sim.firmware.pico.protection`) and the SPI watchdog;
5. runs each joint's position → velocity → current cascade (the shared
   :class:`~firmware_sim.firmware.control.JointCascade`) and writes the H-bridge duty.

**Position only** (spec §5: "palm joints take position commands only"): :meth:`PicoFirmware.
request` accepts POSITION and IDLE; CURRENT, VELOCITY and FORCE raise :class:`ModeRefused` and
change nothing. The SPI layer (:mod:`firmware_sim.firmware.pico.spi_slave`) turns frames into these
calls.

**SPI watchdog** (assumption: the seed names none): with the joints enabled and no valid command
for :data:`SPI_WATCHDOG_S`, both joints hold where they are and ``COMM_TIMEOUT`` is raised until a
valid command comes.

Board states (:class:`protocol.spi.PicoState`): BOOT for :data:`BOOT_TIME_S` after power-on, then
READY (not driving), RUNNING (ENABLE set), FAULT (a protection fault is latched).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from firmware_sim.firmware.control import (
    AlphaBetaTracker,
    ControlMode,
    JointCascade,
    MovingAverage,
)
from firmware_sim.firmware.finger.tuning import SAMPLE_PERIOD_S
from firmware_sim.firmware.pico.hal import ADC_SCAN, PicoHal
from firmware_sim.firmware.pico.palm_tactile import (
    PalmCalibration,
    PalmContactEstimate,
    combine_palm,
)
from firmware_sim.firmware.pico.protection import JointFault, JointProtection
from firmware_sim.firmware.pico.tuning import (
    PALM_MAX_CURRENT_A,
    PALM_SPEED_LIMIT_RAD_S,
    palm_factory_cascade,
)
from firmware_sim.runtime import Clock
from protocol.host.enums import FaultBits
from protocol.spi import PicoState

log = logging.getLogger(__name__)

COUNTS_PER_TURN = 36_000
"""Counts per turn of the palm joints' magnetic angle encoders, as the pico firmware is built
with them (a build constant of the firmware; equal to the plant's
:data:`firmware_sim.plant.hall.COUNTS_PER_TURN`, checked by a test)."""
RAD_PER_COUNT = 2.0 * math.pi / COUNTS_PER_TURN

FIRMWARE_VERSION = "pico-sim 0.1.0"
BOOT_TIME_S = 0.020
"""Time from power-on to the first valid readings (assumption: clock set-up, ADC calibration)."""
SPI_WATCHDOG_S = 0.100
"""Longest gap between valid commands while enabled before the joints hold (assumption)."""
FILM_FILTER_SAMPLES = 5
"""Moving-average window of the tactile channels (vendor config ``filter`` default)."""
ANGLE_SENSOR_LIMIT_RAD = math.radians(100.0)
"""A Hall reading beyond this cannot be a real base angle (hard stops at ±93°): sensor fault."""
MAX_SPEED_RAD_S = math.radians(1000.0)
"""Highest speed limit accepted (the host link's 1000 °/s)."""

_OVERCURRENT_INT = (int(FaultBits.OVERCURRENT_J0), int(FaultBits.OVERCURRENT_J1))
_OVERTEMP_INT = (int(FaultBits.OVERTEMP_J0), int(FaultBits.OVERTEMP_J1))
_POSITION_LIMIT_INT = int(FaultBits.POSITION_LIMIT)
_ANGLE_SENSOR_INT = int(FaultBits.ANGLE_SENSOR)
_COMM_TIMEOUT_INT = int(FaultBits.COMM_TIMEOUT)
_JF_OVER_CURRENT = int(JointFault.OVER_CURRENT)
_JF_OVER_TEMPERATURE = int(JointFault.OVER_TEMPERATURE)


class ModeRefused(ValueError):
    """A palm joint was asked for a mode it does not have (palm joints: position only)."""


class TargetRefused(ValueError):
    """A palm joint target or limit lies outside what the joint allows."""


@dataclass(frozen=True)
class PalmJointRequest:
    """What the main board asks of one palm joint (SI units).

    ``speed_limit_rad_s`` / ``current_limit_a`` of None (or 0 on the wire) mean the board's
    defaults (70 °/s, 700 mA).
    """

    mode: ControlMode
    target_rad: float = 0.0
    speed_limit_rad_s: float | None = None
    current_limit_a: float | None = None


@dataclass
class JointSample:
    """The latest measurements of one palm joint (SI units)."""

    angle_rad: float = 0.0
    velocity_rad_s: float = 0.0
    current_a: float = 0.0
    temperature_c: float = 25.0


class PicoFirmware:
    """The program of one pico board (see the module docstring)."""

    def __init__(
        self, hal: PicoHal, clock: Clock, calibration: PalmCalibration | None = None
    ) -> None:
        self.hal = hal
        self.clock = clock
        self.calibration = calibration or PalmCalibration()
        self.version = FIRMWARE_VERSION
        self.running = False
        self._boot_ns = 0
        self._reset_state()

    def _reset_state(self) -> None:
        """Everything RAM holds: lost at every power cycle."""
        self.cascades: tuple[JointCascade, JointCascade] = (
            palm_factory_cascade(),
            palm_factory_cascade(),
        )
        self.trackers = (AlphaBetaTracker(SAMPLE_PERIOD_S), AlphaBetaTracker(SAMPLE_PERIOD_S))
        self.protection = (JointProtection(), JointProtection())
        self.joints = (JointSample(), JointSample())
        self._current_filters = (MovingAverage(5), MovingAverage(5))
        self._film_filters = tuple(MovingAverage(FILM_FILTER_SAMPLES) for _ in range(4))
        self.film_forces_n: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self.film_offsets_n = [0.0, 0.0, 0.0, 0.0]
        self.palm = PalmContactEstimate(0.0, math.nan, math.nan, False)
        self.enabled = False
        self.stopped = False
        self.comm_timeout = False
        self.sensor_fault = [False, False]
        self.samples = 0
        self.last_sample_ns: int | None = None
        self.last_command_ns: int | None = None
        self.sync_time_us = 0
        self._holding = [False, False]
        self._boot_pending = True
        self._requests: list[PalmJointRequest] = [
            PalmJointRequest(ControlMode.OFF),
            PalmJointRequest(ControlMode.OFF),
        ]

    # -- life cycle ---------------------------------------------------------------------------
    def start(self) -> None:
        """Power-on reset: RAM cleared, peripherals configured, trigger interrupt armed."""
        self._reset_state()
        hal = self.hal
        hal.adc.powered = True
        for b in hal.bridges:
            b.powered = True
            b.enabled = False
            b.set_duty(0.0)
        self._boot_ns = self.clock.now_ns
        if not self.running:
            hal.trigger.on_rising(self._on_trigger)
        self.running = True
        log.info("pico firmware %s started", self.version)

    def stop(self) -> None:
        """Supply gone: the program stops, bridges open (the bases coast)."""
        if self.running:
            self.hal.trigger.remove_handler(self._on_trigger)
        self.running = False
        self.hal.adc.powered = False
        for b in self.hal.bridges:
            b.power_off()

    # -- state --------------------------------------------------------------------------------
    @property
    def booting(self) -> bool:
        """True until the first valid readings (:data:`BOOT_TIME_S` after power-on)."""
        return self.clock.now_ns - self._boot_ns < round(BOOT_TIME_S * 1e9) or not self.samples

    @property
    def joint_faults(self) -> tuple[JointFault, JointFault]:
        """Latched protection faults of joint 0 and 1."""
        return self.protection[0].faults, self.protection[1].faults

    @property
    def faults(self) -> FaultBits:
        """The board's fault flags, in the host link's bits."""
        return FaultBits(self.fault_bits())

    def fault_bits(self) -> int:
        """:attr:`faults` as a plain int (what the SPI status byte carries, built every
        millisecond: int operations instead of enum-flag ones, which cost about 1 µs each)."""
        out = 0
        for j, prot in enumerate(self.protection):
            f = int(prot.faults)
            if f & _JF_OVER_CURRENT:
                out |= _OVERCURRENT_INT[j]
            if f & _JF_OVER_TEMPERATURE:
                out |= _OVERTEMP_INT[j]
            lim = self.cascades[j].limits
            if not lim.soft_min_rad < self.joints[j].angle_rad < lim.soft_max_rad:
                out |= _POSITION_LIMIT_INT
        if self.sensor_fault[0] or self.sensor_fault[1]:
            out |= _ANGLE_SENSOR_INT
        if self.comm_timeout:
            out |= _COMM_TIMEOUT_INT
        return out

    @property
    def state(self) -> PicoState:
        """BOOT, READY, RUNNING or FAULT."""
        if self.booting:
            return PicoState.BOOT
        if any(p.faults for p in self.protection) or any(self.sensor_fault):
            return PicoState.FAULT
        return PicoState.RUNNING if self.enabled else PicoState.READY

    def joint_mode(self, joint: int) -> ControlMode:
        """The mode a joint is actually in (OFF when not driven)."""
        return self.cascades[joint].mode

    # -- commands (called by the SPI slave, i.e. from the SPI interrupt) ------------------------
    def check_request(self, joint: int, req: PalmJointRequest) -> None:
        """Raise :class:`ModeRefused` / :class:`TargetRefused` if ``req`` cannot be carried out."""
        if req.mode not in (ControlMode.POSITION, ControlMode.OFF):
            raise ModeRefused(
                f"palm joint {joint} takes position commands only; {req.mode.name} refused"
            )
        lim = self.cascades[joint].limits
        if req.mode is ControlMode.POSITION and not (
            lim.soft_min_rad <= req.target_rad <= lim.soft_max_rad
        ):
            raise TargetRefused(
                f"palm joint {joint} target {math.degrees(req.target_rad):.2f}° is outside "
                f"{math.degrees(lim.soft_min_rad):.0f}…{math.degrees(lim.soft_max_rad):.0f}°"
            )
        if req.speed_limit_rad_s is not None and not 0.0 <= req.speed_limit_rad_s <= (
            MAX_SPEED_RAD_S
        ):
            raise TargetRefused(f"palm joint {joint} speed limit {req.speed_limit_rad_s} rad/s")
        if req.current_limit_a is not None and not (
            0.0 <= req.current_limit_a <= PALM_MAX_CURRENT_A
        ):
            raise TargetRefused(
                f"palm joint {joint} current limit {req.current_limit_a * 1e3:.0f} mA is above "
                f"{PALM_MAX_CURRENT_A * 1e3:.0f} mA"
            )

    def command(
        self,
        requests: tuple[PalmJointRequest, PalmJointRequest],
        *,
        enable: bool,
        stop: bool = False,
        clear_faults: bool = False,
        tare: bool = False,
        sync_time_us: int = 0,
    ) -> None:
        """Carry out one command for both joints, all or nothing.

        :raises ModeRefused: a CURRENT, VELOCITY or FORCE request (nothing changes).
        :raises TargetRefused: a target or limit out of range (nothing changes).
        :raises RuntimeError: the board is not running.
        """
        if not self.running:
            raise RuntimeError("the pico board is not powered")
        for j, req in enumerate(requests):
            self.check_request(j, req)
        self.last_command_ns = self.clock.now_ns
        self.sync_time_us = sync_time_us
        self.comm_timeout = False
        if clear_faults:
            for j, prot in enumerate(self.protection):
                prot.clear(self.joints[j].temperature_c)
            self.sensor_fault = [False, False]
        if tare:
            self.film_offsets_n = [
                off + f for off, f in zip(self.film_offsets_n, self.film_forces_n, strict=True)
            ]
        self.enabled = enable
        self.stopped = stop
        self._requests = list(requests)
        self._apply()

    def _apply(self) -> None:
        """Put both cascades into the mode the latest command, faults and stop flags call for.

        STOP and the SPI watchdog hold each joint where it was when the hold began.
        """
        for j in (0, 1):
            cas = self.cascades[j]
            s = self.joints[j]
            req = self._requests[j]
            faulted = bool(self.protection[j].faults) or self.sensor_fault[j]
            if not self.enabled or faulted or self.booting:
                mode, target = ControlMode.OFF, 0.0
                self._holding[j] = False
            elif self.stopped or self.comm_timeout:
                mode = ControlMode.POSITION
                target = cas.target if self._holding[j] else s.angle_rad
                self._holding[j] = True
            else:
                mode, target = req.mode, req.target_rad
                self._holding[j] = False
            if mode is ControlMode.POSITION:
                lim = cas.limits
                lim.speed_limit_rad_s = req.speed_limit_rad_s or PALM_SPEED_LIMIT_RAD_S
                lim.current_limit_a = req.current_limit_a or PALM_MAX_CURRENT_A
            cas.set_mode(mode, target, angle=s.angle_rad, velocity=s.velocity_rad_s, force=0.0)
            self.hal.bridges[j].enabled = mode is not ControlMode.OFF

    # -- the 1 kHz sample ---------------------------------------------------------------------
    def _on_trigger(self) -> None:
        if not self.running:
            return
        hal = self.hal
        d = hal.design
        now = self.clock.now_ns
        first = self.samples == 0
        self.samples += 1
        self.last_sample_ns = now
        codes = hal.adc.scan(ADC_SCAN)
        vpc = d.adc_vref_v / hal.adc.full_scale
        cs = d.current_sense
        th = d.thermistor
        for j in (0, 1):
            s = self.joints[j]
            raw = hal.encoders[j]()
            counts = raw - d.hall_zero_count
            if counts > COUNTS_PER_TURN // 2:
                counts -= COUNTS_PER_TURN
            elif counts < -COUNTS_PER_TURN // 2:
                counts += COUNTS_PER_TURN
            s.angle_rad = counts * RAD_PER_COUNT
            if first:
                self.trackers[j].reset(s.angle_rad)
            s.velocity_rad_s = self.trackers[j].update(s.angle_rad)
            s.current_a = (codes[j] * vpc - cs.bias_v) / cs.volts_per_amp
            v = codes[6 + j] * vpc
            if 0.0 < v < th.supply_v:
                s.temperature_c = th.ntc.temperature(th.top_ohm * v / (th.supply_v - v))
            if abs(s.angle_rad) > ANGLE_SENSOR_LIMIT_RAD and not self.sensor_fault[j]:
                self.sensor_fault[j] = True
                log.warning("pico: palm joint %d angle sensor out of range", j)
        films = []
        for ch in range(4):
            # average the integer codes (exact in float: no residue once the load is gone)
            code = self._film_filters[ch].update(codes[2 + ch])
            f = code * d.film_newton_per_code - self.film_offsets_n[ch]
            films.append(f if f > 0.0 else 0.0)
        self.film_forces_n = (films[0], films[1], films[2], films[3])
        self.palm = combine_palm(self.film_forces_n, self.calibration)
        changed = first
        for j in (0, 1):
            s = self.joints[j]
            i_avg = self._current_filters[j].update(s.current_a)
            new = self.protection[j].check(
                i_avg, self.cascades[j].limits.current_limit_a, s.temperature_c
            )
            if new:
                log.warning("pico: palm joint %d tripped: %s", j, new)
                changed = True
        if (
            self.enabled
            and not self.comm_timeout
            and self.last_command_ns is not None
            and now - self.last_command_ns > round(SPI_WATCHDOG_S * 1e9)
        ):
            self.comm_timeout = True
            log.warning("pico: no valid SPI command for %.0f ms; holding", SPI_WATCHDOG_S * 1e3)
            changed = True
        if self._boot_pending and not self.booting:
            self._boot_pending = False
            changed = True
        if changed:
            self._apply()
        for j in (0, 1):
            cas = self.cascades[j]
            s = self.joints[j]
            duty = cas.update(s.angle_rad, s.velocity_rad_s, s.current_a, 0.0)
            hal.bridges[j].set_duty(duty)
