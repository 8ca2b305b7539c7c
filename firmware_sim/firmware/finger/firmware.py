"""The finger board's firmware (spec §2–4, seed 3.3.2–3.3.3).

What runs on the board, written against its peripherals (:class:`~.hal.FingerHal`) only:

* **Boot** (:meth:`FingerFirmware.boot`): read the slot's detection voltage through the ADC and
  take that slot's number as the CAN node id; load the config from flash (first boot: write the
  factory image; a broken config: keep factory values in RAM, refuse to move, say why); load the
  runtime key parameters; configure the MCP2515 through its driver (bit timing, a filter for this
  node and for broadcasts); announce itself with a boot HEARTBEAT.
* **Sampling** (:meth:`FingerFirmware.on_trigger`, on every rising edge of the hardware trigger
  line, 1 kHz): one ADC scan of the two motor currents and four film channels (every tenth edge
  also the thermistors, the supply and the MCU temperature), the two Hall encoders; speed from an
  α-β tracker; filters as the config's ``filter`` lengths say (a first-order IIR of the same noise
  bandwidth as an N-sample mean, α = 2/(N+1)); protection; the control cascade of each joint; the
  PWM compare values; then the CAN interrupt (the MCP2515's INT line is polled once per sample,
  like a super-loop that services it after the control step) and the periodic frames.
* **CAN** (:mod:`protocol.can` layouts): COMMAND, LIMITS, STOP, SYNC and PARAM_REQUEST in;
  telemetry (one set per SYNC, or free-running at ``comm.telemetry_rate_hz`` without SYNC), STATUS,
  TEMPERATURE, HEARTBEAT, FAULT (within a millisecond of a flag changing) and PARAM_RESPONSE out,
  through a software queue ordered like the bus.
* **Protection** (:mod:`.protection`): over-current trip, thermal derating then stop, clutch-slip
  detection with re-seat tracking.
* **NVM** (:mod:`.config`): config and runtime key parameters in flash; the runtime key parameters
  are kept up to date every sample (temperature history, total angle and energy, limit-hit counts,
  CAN error count) and recorded every :data:`RTKP_RECORD_PERIOD_S` and on request.

Bad input never crashes the board: a frame that does not decode is counted and dropped; a command
with a target outside the joint's limits is refused as a whole (``STATUS.command_seq`` is not
advanced) and logged; a parameter write out of range is answered OUT_OF_RANGE and changes nothing.
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from firmware_sim.bus.frame import CanFrame
from firmware_sim.firmware.control import AlphaBetaTracker, ControlMode, JointCascade, JointLimits
from firmware_sim.firmware.drivers.mcp2515 import (
    AcceptanceFilter,
    AcceptanceMask,
    ChipNotResponding,
    ErrorState,
    Mcp2515Driver,
)
from firmware_sim.firmware.finger import tuning
from firmware_sim.firmware.finger.config import (
    ConfigBroken,
    FingerConfig,
    JointSettings,
    NvmConfig,
    NvmRtkp,
    RuntimeKeyParameters,
    factory_config,
)
from firmware_sim.firmware.finger.hal import (
    ADC_SLOT,
    FAST_SCAN,
    MCU_SENSOR_V_AT_25C,
    MCU_SENSOR_V_PER_K,
    SLOW_DIVIDER,
    SLOW_SCAN,
    SUPPLY_DIVIDER,
    FingerHal,
)
from firmware_sim.firmware.finger.protection import (
    OverCurrentTrip,
    ProtectionLimits,
    SlipDetector,
    ThermalGuard,
)
from firmware_sim.peripherals.flash import FlashError, FlashPowerLoss
from firmware_sim.peripherals.hbridge import HBridge
from firmware_sim.runtime import Clock
from protocol import can, units
from protocol import params as P  # noqa: N812 - the catalogue reads best as P.xxx
from protocol.can import FaultFlag, JointMode, NodeState, ParamOp, ParamStatus, StopAction
from protocol.errors import ProtocolError, RangeError, UnknownMessage

log = logging.getLogger(__name__)
TRACE = 5
"""Per-frame log level (below DEBUG: a 1 kHz board must not flood the log)."""

FIRMWARE_VERSION = (1, 0, 0)
"""Finger firmware version (major, minor, patch), sent in every HEARTBEAT."""

DT = tuning.SAMPLE_PERIOD_S
ADC_FULL_SCALE = 1023
"""Top code of the 10-bit ADC (spec §4): a current reading at 0 or here is clipped."""
RTKP_RECORD_PERIOD_S = 60.0
"""How often the runtime key parameters are written to flash while running (assumption)."""
TX_QUEUE_LIMIT = 512
"""Frames the software TX queue holds (a READ_ALL answer is 276 frames)."""
SYNC_TIMEOUT_PERIODS = 3
"""Telemetry free-runs once no SYNC came for this many telemetry periods."""
ODOMETER_STEP_RAD = math.radians(0.05)
"""Joint travel is counted in steps of this much, so the Hall sensor's noise is not summed."""
AT_TARGET_RAD = math.radians(0.1)
"""STATUS.at_target dead band of a position target (the spec's ±0.1°)."""

_MODE_FROM_WIRE = {
    JointMode.POSITION: ControlMode.POSITION,
    JointMode.CURRENT: ControlMode.CURRENT,
    JointMode.VELOCITY: ControlMode.VELOCITY,
    JointMode.FORCE: ControlMode.FORCE,
    JointMode.HOLD: ControlMode.POSITION,
    JointMode.OFF: ControlMode.OFF,
}
_OVERLOAD = (FaultFlag.OVERLOAD_J0, FaultFlag.OVERLOAD_J1)
_OVER_TEMPERATURE = (FaultFlag.OVER_TEMPERATURE_J0, FaultFlag.OVER_TEMPERATURE_J1)
_OVER_CURRENT = (FaultFlag.OVER_CURRENT_J0, FaultFlag.OVER_CURRENT_J1)
_ANGLE_LIMIT = (FaultFlag.ANGLE_LIMIT_J0, FaultFlag.ANGLE_LIMIT_J1)
_LATCHING = (
    FaultFlag.OVER_CURRENT_J0
    | FaultFlag.OVER_CURRENT_J1
    | FaultFlag.OVER_TEMPERATURE_J0
    | FaultFlag.OVER_TEMPERATURE_J1
)


def _iir_alpha(samples: int) -> float:
    return 1.0 if samples <= 1 else 2.0 / (samples + 1.0)


@dataclass(slots=True)
class JointRuntime:
    """Everything the firmware keeps per joint while running (SI)."""

    index: int
    settings: JointSettings
    cascade: JointCascade
    tracker: AlphaBetaTracker
    slip: SlipDetector
    over_current: OverCurrentTrip
    thermal: ThermalGuard
    worm: bool
    encoder: Callable[[], int]
    bridge: HBridge
    wire_mode: JointMode = JointMode.OFF
    runtime_current_a: float = 0.0
    runtime_speed_rad_s: float = 0.0
    angle: float = 0.0
    angle_filtered: float = 0.0
    velocity: float = 0.0
    current: float = 0.0
    current_filtered: float = 0.0
    force: float = 0.0
    temperature_c: float = 25.0
    duty: float = 0.0
    enabled: bool = False
    released: bool = False
    """Motor switched off by the overload (clutch slipping) until the plunger re-seats."""
    resume: tuple[JointMode, float] | None = None
    limit_hits_seen: int = 0
    was_current_limited: bool = False
    a_angle: float = 0.0
    b_angle: float = 0.0
    alpha_angle: float = 1.0
    alpha_current: float = 1.0
    period: int = 5000
    resistance_ohm: float = 1.0
    inv_emf: float = 1.0
    trip_level_a: float = 1.0
    beyond_window: bool = False
    travel_rad: float = 0.0
    odometer_rad: float = 0.0
    energy_j: float = 0.0
    current_limit_hits: int = 0


@dataclass
class _Counters:
    bad_frames: int = 0
    refused_commands: int = 0
    tx_dropped: int = 0
    frames_in: int = 0
    frames_out: int = 0


class _Tx(NamedTuple):
    """A queued frame, ordered by (id, queue order) as CAN arbitration would send it. A tuple,
    so that the heap compares in C (an ``order=True`` dataclass compares in Python); ``seq`` is
    unique, so ``data`` is never compared."""

    arbitration_id: int
    seq: int
    data: bytes


class FingerFirmware:
    """One finger board's program. Created at power-up; :meth:`stop` at power loss forgets it all.

    :param clock: the board's time source (virtual or real).
    :param hal: the board's peripherals.
    :param slot_for_voltage: the detection-window lookup (:func:`firmware_sim.assembly.slots.
        slot_for_voltage`), burnt into the firmware with the table.
    :param bitrate: the bus bit rate the MCP2515 is configured for.
    """

    def __init__(
        self,
        clock: Clock,
        hal: FingerHal,
        *,
        slot_for_voltage: Callable[[float], int | None],
        bitrate: int,
        limits: ProtectionLimits | None = None,
    ) -> None:
        self.clock = clock
        self.hal = hal
        self._slot_for_voltage = slot_for_voltage
        self.bitrate = bitrate
        self.limits = limits or ProtectionLimits()
        self.node: int | None = None
        self.state = NodeState.BOOT
        self.faults = FaultFlag.NONE
        self._faults_sent = FaultFlag.NONE
        self._raised_pending = FaultFlag.NONE
        self.broken_reason: str | None = None
        self.config = FingerConfig()
        self.rtkp = RuntimeKeyParameters()
        self.nvm = NvmConfig(hal.flash)
        self.nvm_rtkp = NvmRtkp(hal.flash)
        self.driver: Mcp2515Driver | None = None
        self.joints: list[JointRuntime] = []
        self.forces_n = [0.0, 0.0, 0.0, 0.0]
        self._force_cal = [(0.01, 0.0)] * 4
        self._force_alpha = [1.0] * 4
        self.supply_v = hal.design.nominal_supply_v
        self.board_temperature_c = 25.0
        self.counters = _Counters()
        self._tx: list[_Tx] = []
        self._tx_seq = itertools.count()
        self._ticks = 0
        self._boot_ns = clock.now_ns
        self._sync_seq = 0
        self._last_sync_tick = -(10**9)
        self._command_seq = 0
        self._status_key: tuple[int, ...] = ()
        self._due = {"telemetry": 0, "status": 0, "temperature": 0, "heartbeat": 0, "rtkp": 0}
        self._next_periodic = 0
        self._rtkp_ticks = round(RTKP_RECORD_PERIOD_S / DT)
        self._due["rtkp"] = self._rtkp_ticks
        self._can_errors_seen = 0
        self._can_state = ErrorState.ERROR_ACTIVE
        """The controller's error state as last reported in a FAULT frame."""
        self._running = False
        self._int_detach: Callable[[], None] | None = None
        # Design constants for the hot path.
        d = hal.design
        vpc = hal.adc.volts_per_code()
        cs = d.current_sense
        self._amp_per_code = vpc / cs.volts_per_amp
        self._amp_offset = cs.bias_v / cs.volts_per_amp
        self._vpc = vpc

    # ==== life cycle

    def boot(self) -> None:
        """Power-up sequence (see the module docstring). Leaves the board running or in FAULT."""
        hal = self.hal
        volts = sum(hal.adc.convert(ADC_SLOT) for _ in range(8)) / 8.0 * self._vpc
        node = self._slot_for_voltage(volts)
        if node is None:
            log.error(
                "finger board: slot detection reads %.3f V, no slot's window; stays off", volts
            )
            self.state = NodeState.FAULT
            return
        self.node = node
        self._load_config()
        self.rtkp = self.nvm_rtkp.load()
        self._apply_config(initial=True)
        try:
            self.driver = self._configure_can(node)
        except ChipNotResponding as exc:
            log.error("finger %d: CAN controller does not respond (%s)", node, exc)
            self.state = NodeState.FAULT
            return
        self._slow_scan()
        for jr in self.joints:  # start the filters from where the joints are
            q = jr.encoder() * jr.a_angle + jr.b_angle
            jr.angle = jr.angle_filtered = jr.odometer_rad = q
            jr.tracker.reset(q)
        hal.trigger.on_rising(self.on_trigger)
        self._int_detach = hal.can_int_subscribe(self._on_can_int)
        self._running = True
        self.state = NodeState.FAULT if self.broken_reason else NodeState.OPERATIONAL
        self._send_heartbeat(boot=True)
        self._due["heartbeat"] = int(self.config["comm.heartbeat_period_ms"])
        self._send_status()
        if self.faults:
            self._send_fault()
        log.info(
            "finger %d booted: firmware %s, config v%d (%s)",
            node,
            ".".join(map(str, FIRMWARE_VERSION)),
            self.config.version,
            self.broken_reason or "ok",
        )

    def stop(self) -> None:
        """Power is gone: stop reacting (RAM contents are lost with this object)."""
        if self._running:
            self.hal.trigger.remove_handler(self.on_trigger)
            if self._int_detach is not None:
                self._int_detach()
                self._int_detach = None
        self._running = False
        for b in self.hal.bridges:
            b.enabled = False

    def _load_config(self) -> None:
        try:
            stored = self.nvm.load()
        except ConfigBroken as exc:
            self.broken_reason = str(exc)
            self.config = FingerConfig(factory_config())
            self.config.values["config.state"] = int(P.ConfigState.BROKEN)
            self.faults |= FaultFlag.CONFIG_BROKEN
            self._raised_pending |= FaultFlag.CONFIG_BROKEN
            log.error("finger config broken: %s; refusing to move until factory reset", exc)
            return
        if stored is None:
            self.config = FingerConfig(factory_config())
            log.info("no config in flash: writing the factory image")
            self.nvm.save(self.config)
        else:
            self.config = stored

    def _configure_can(self, node: int) -> Mcp2515Driver:
        hal = self.hal
        driver = Mcp2515Driver(hal.can_spi, int_pin=hal.can_int, name=f"finger{node}")
        filters = [AcceptanceFilter.standard(node), AcceptanceFilter.standard(can.MAIN_NODE)]
        driver.configure(
            self.bitrate, filters=filters, masks=[AcceptanceMask.standard(id_mask=0x00F)]
        )
        driver.on_frame(self._on_frame)
        return driver

    # ==== config → runtime

    def _apply_config(self, *, initial: bool = False) -> None:
        cfg = self.config
        debug = cfg.state is P.ConfigState.DEBUG
        for j in (0, 1):
            s = cfg.joint(j)
            sheet = tuning.DATASHEETS[j]
            if initial:
                limits = JointLimits(
                    speed_limit_rad_s=min(
                        math.radians(tuning.DEFAULT_SPEED_DPS), s.max_speed_rad_s
                    ),
                    current_limit_a=s.max_current_a,
                )
                cascade = JointCascade(
                    s.gains,
                    limits,
                    dt=DT,
                    emf_feedforward_v_per_rad_s=sheet.back_emf_v_s_per_rad * sheet.gear_ratio,
                    resistance_feedforward_ohm=sheet.resistance_ohm,
                    supply_v=self.hal.design.nominal_supply_v,
                )
                jr = JointRuntime(
                    index=j,
                    settings=s,
                    cascade=cascade,
                    tracker=AlphaBetaTracker(DT),
                    slip=SlipDetector(self.limits, sheet.groove_pitch_rad),
                    over_current=OverCurrentTrip(self.limits),
                    thermal=ThermalGuard(self.limits),
                    worm=j == 1,
                    encoder=self.hal.encoders[j],
                    bridge=self.hal.bridges[j],
                    inv_emf=1.0 / (sheet.back_emf_v_s_per_rad * sheet.gear_ratio),
                    resistance_ohm=sheet.resistance_ohm,
                    runtime_current_a=s.max_current_a,
                    runtime_speed_rad_s=limits.speed_limit_rad_s,
                )
                self.joints.append(jr)
            jr = self.joints[j]
            jr.settings = s
            jr.cascade.set_gains(s.gains)
            jr.runtime_current_a = min(jr.runtime_current_a, s.max_current_a)
            jr.runtime_speed_rad_s = min(jr.runtime_speed_rad_s, s.max_speed_rad_s)
            lim = jr.cascade.limits
            lim.soft_min_rad = -math.inf if debug else s.soft_min_rad
            lim.soft_max_rad = math.inf if debug else s.soft_max_rad
            lim.speed_limit_rad_s = jr.runtime_speed_rad_s
            jr.a_angle = s.angle_per_count_rad
            jr.b_angle = s.angle_offset_rad
            jr.alpha_angle = _iir_alpha(s.position_filter)
            jr.alpha_current = _iir_alpha(s.current_filter)
            jr.period = s.pwm_period
            jr.trip_level_a = self.limits.over_current_factor * s.max_current_a
            self.hal.bridges[j].configure(period_counts=s.pwm_period, deadband_counts=s.deadband)
        for ch in range(4):
            self._force_cal[ch] = (
                cfg[f"force.{ch}.slope"] * 1e-3,
                cfg[f"force.{ch}.offset"] * 1e-3,
            )
            self._force_alpha[ch] = _iir_alpha(int(cfg[f"force.{ch}.filter"]))

    @property
    def motion_allowed(self) -> bool:
        """False while the config is broken or being rewritten, or a fault latched the motors
        off."""
        return (
            self.broken_reason is None
            and self.config.state is not P.ConfigState.UPDATE
            and self.config.state is not P.ConfigState.BROKEN
            and self.state is not NodeState.FAULT
        )

    # ==== the 1 kHz sample

    def on_trigger(self) -> None:
        """The trigger-line interrupt: sample, protect, control, talk."""
        hal = self.hal
        self._ticks += 1
        codes = hal.adc.scan(FAST_SCAN)
        if self._ticks % SLOW_DIVIDER == 0:
            self._slow_scan()
        forces = self.forces_n
        (s0, o0), (s1, o1), (s2, o2), (s3, o3) = self._force_cal
        a0, a1, a2, a3 = self._force_alpha
        # the four film channels' calibration and IIR filter, unrolled (runs every millisecond)
        f0, f1, f2, f3 = forces
        f0 += (codes[2] * s0 + o0 - f0) * a0
        f1 += (codes[3] * s1 + o1 - f1) * a1
        f2 += (codes[4] * s2 + o2 - f2) * a2
        f3 += (codes[5] * s3 + o3 - f3) * a3
        forces[0], forces[1], forces[2], forces[3] = f0, f1, f2, f3
        j0, j1 = self.joints
        self._joint_sample(j0, codes[0], f0 + f1)
        self._joint_sample(j1, codes[1], f2 + f3)
        if self._raised_pending or self.faults != self._faults_sent:
            self._send_fault()
        if hal.can_int():  # an edge the ISR has not finished (e.g. raised inside it)
            self._on_can_int(True)
        if self._ticks >= self._next_periodic:
            self._periodic()
        if self._tx:
            self._drain_tx()

    def _joint_sample(self, jr: JointRuntime, current_code: int, force: float) -> None:
        j = jr.index
        q = jr.encoder() * jr.a_angle + jr.b_angle
        moved = q - jr.odometer_rad
        if moved > ODOMETER_STEP_RAD or moved < -ODOMETER_STEP_RAD:  # travel, not sensor noise
            jr.travel_rad += abs(moved)
            jr.odometer_rad = q
        jr.angle = q
        jr.angle_filtered += (q - jr.angle_filtered) * jr.alpha_angle
        w = jr.tracker.update(q)
        jr.velocity = w
        i = current_code * self._amp_per_code - self._amp_offset
        jr.current = i
        i_f = jr.current_filtered + (i - jr.current_filtered) * jr.alpha_current
        jr.current_filtered = i_f
        jr.force = force
        bridge = jr.bridge
        # -- overload: the plunger clutch slipping ----------------------------------------------
        drive: float | None
        if not bridge.driving:
            drive = 0.0 if jr.worm else None
        elif 0 < current_code < ADC_FULL_SCALE:
            drive = (jr.duty * self.supply_v - jr.resistance_ohm * i) * jr.inv_emf
        else:
            drive = None  # the current is off the ADC's scale: the drive's speed is not known
        event = jr.slip.update(DT, q, w, drive)
        if event:
            self._on_slip(jr, event)
        # -- over-current ------------------------------------------------------------------------
        if (i_f > jr.trip_level_a or i_f < -jr.trip_level_a or jr.over_current.pending) and (
            jr.over_current.check(i_f, jr.settings.max_current_a)
        ):
            self._trip(jr, _OVER_CURRENT[j], "over-current")
        # -- control -----------------------------------------------------------------------------
        casc = jr.cascade
        lim = casc.limits
        if jr.enabled and not jr.released:
            lim.current_limit_a = jr.runtime_current_a * jr.thermal.derating
            duty = casc.update(q, w, i, force)
            jr.duty = duty
            bridge.set_compare(round(duty * jr.period))
            jr.energy_j += abs(duty * self.supply_v * i) * DT
            limited = casc.current_limited
            if limited and not jr.was_current_limited:
                jr.current_limit_hits += 1
            jr.was_current_limited = limited
        elif jr.duty:
            jr.duty = 0.0
        # -- angle window --------------------------------------------------------------------------
        beyond = q > lim.soft_max_rad + AT_TARGET_RAD or q < lim.soft_min_rad - AT_TARGET_RAD
        if beyond is not jr.beyond_window:
            jr.beyond_window = beyond
            self._set_fault(_ANGLE_LIMIT[j], beyond)

    def _fold_rtkp(self) -> None:
        """Move the per-sample accumulators into the runtime key parameters."""
        rv = self.rtkp.values
        for jr in self.joints:
            n = f"rtkp.j{jr.index}"
            rv[f"{n}.total_angle"] += math.degrees(jr.travel_rad)
            rv[f"{n}.total_power"] += jr.energy_j
            rv[f"{n}.total_reach_current_limit_count"] += jr.current_limit_hits
            hits = jr.cascade.limit_hits
            rv[f"{n}.total_reach_angle_limit_count"] += hits - jr.limit_hits_seen
            jr.limit_hits_seen = hits
            jr.travel_rad = jr.energy_j = 0.0
            jr.current_limit_hits = 0

    def _slow_scan(self) -> None:
        hal = self.hal
        codes = hal.adc.scan(SLOW_SCAN)
        vpc = self._vpc
        th = hal.design.thermistor
        for j, code in enumerate(codes[:2]):
            v = code * vpc
            if not 0.0 < v < th.supply_v:
                self._set_fault(FaultFlag.SENSOR_FAULT, True)
                continue
            r = th.top_ohm * v / (th.supply_v - v)
            t = th.ntc.temperature(r)
            if not self.joints:
                continue
            jr = self.joints[j]
            jr.temperature_c = t
            jr.resistance_ohm = tuning.DATASHEETS[j].resistance_ohm * (
                1.0 + tuning.COPPER_TEMPERATURE_COEFFICIENT * (t - 20.0)
            )
            jr.cascade.resistance_ohm = jr.resistance_ohm  # feed-forward and current window
            self.rtkp.note_temperature(j, t)
            if jr.thermal.check(t):
                self._trip(jr, _OVER_TEMPERATURE[j], f"over-temperature ({t:.1f} °C)")
        if self.joints:
            self._fold_rtkp()
        self.supply_v = codes[2] * vpc * SUPPLY_DIVIDER
        low = self.supply_v < hal.design.brownout_v
        if low != bool(self.faults & FaultFlag.SUPPLY_LOW):
            self._set_fault(FaultFlag.SUPPLY_LOW, low)
        self.board_temperature_c = (
            25.0 + (codes[3] * vpc - MCU_SENSOR_V_AT_25C) / MCU_SENSOR_V_PER_K
        )

    # ==== protection actions

    def _set_fault(self, flag: FaultFlag, on: bool) -> None:
        if on:
            if not self.faults & flag:
                self._raised_pending |= flag
            self.faults |= flag
        else:
            self.faults &= ~flag

    def _trip(self, jr: JointRuntime, flag: FaultFlag, why: str) -> None:
        log.warning("finger %s joint %d: %s: motors off", self.node, jr.index, why)
        self._set_fault(flag, True)
        for other in self.joints:
            self._motor_off(other)
        self.state = NodeState.FAULT
        self._send_status()

    def _motor_off(self, jr: JointRuntime) -> None:
        bridge = self.hal.bridges[jr.index]
        bridge.set_compare(0)
        bridge.enabled = False
        jr.enabled = False
        jr.duty = 0.0
        jr.cascade.set_mode(
            ControlMode.OFF, 0.0, angle=jr.angle, velocity=jr.velocity, force=jr.force
        )
        jr.wire_mode = JointMode.OFF

    def _on_slip(self, jr: JointRuntime, event: int) -> None:
        j = jr.index
        if event > 0:
            log.warning("finger %s joint %d: overload, the clutch slipped", self.node, j)
            self._set_fault(_OVERLOAD[j], True)
            self._send_fault()
            if jr.enabled:
                jr.resume = (jr.wire_mode, jr.cascade.target)
            jr.released = True
            # Brake, not coast: the drive comes to rest at once and its motor current keeps it
            # observable, so the detector can tell when the plunger drops into a groove.
            bridge = self.hal.bridges[j]
            bridge.set_compare(0)
            bridge.enabled = True
            return
        offset = jr.slip.offset_grooves
        log.warning(
            "finger %s joint %d: clutch re-seated; joint now %+d groove(s) (%+.1f°) from its drive",
            self.node,
            j,
            offset,
            math.degrees(offset * jr.slip.pitch_rad),
        )
        self._set_fault(_OVERLOAD[j], False)
        jr.released = False
        if not jr.enabled:
            self.hal.bridges[j].enabled = False  # it was coasting before the slip: coast again
        resume, jr.resume = jr.resume, None
        jr.tracker.reset(jr.angle)
        if resume is not None and self.motion_allowed:
            mode, target = resume
            if mode is JointMode.HOLD:
                mode = JointMode.POSITION
            self._start_joint(jr, mode, target)

    # ==== CAN in

    def _on_can_int(self, asserted: bool) -> None:
        """The MCP2515's INT interrupt: empty the receive buffers, book transmissions."""
        driver = self.driver
        if not asserted or driver is None or not self._running:
            return
        driver.service()
        self._count_can_errors(driver)
        if self._tx:
            self._drain_tx()

    def _on_frame(self, frame: object) -> None:
        arbitration_id = getattr(frame, "arbitration_id", None)
        data = getattr(frame, "data", b"")
        if getattr(frame, "is_remote", False) or getattr(frame, "is_extended", False):
            self.counters.bad_frames += 1
            return
        self.counters.frames_in += 1
        try:
            msg = can.decode(int(arbitration_id or 0), bytes(data))
        except ProtocolError as exc:
            self.counters.bad_frames += 1
            log.log(TRACE, "finger %s: dropped frame %s: %s", self.node, arbitration_id, exc)
            return
        if msg.node not in (None, self.node) or msg.name not in _HANDLED:
            return
        handler = getattr(self, _HANDLED[msg.name])
        handler(msg.signals)

    def _on_sync(self, sig: dict[str, float]) -> None:
        self._sync_seq = int(sig["sequence"])
        self._last_sync_tick = self._ticks
        if self.config["comm.telemetry_rate_hz"] > 0:
            self._send_telemetry()

    def _on_stop(self, sig: dict[str, float]) -> None:
        if self.node is None or not int(sig["node_mask"]) >> self.node & 1:
            return
        action = StopAction(int(sig["action"]))
        if action is StopAction.RELEASE and self.state is NodeState.FAULT:
            self._clear_latched_faults()
        for jr in self.joints:
            jr.resume = None
            if action is StopAction.HOLD and jr.enabled and self.motion_allowed:
                self._start_joint(jr, JointMode.HOLD, 0.0)
            else:
                self._motor_off(jr)
        if self.state is not NodeState.FAULT:
            self.state = NodeState.STOPPED
        self._send_status()

    def _clear_latched_faults(self) -> None:
        for jr in self.joints:
            if self.faults & _OVER_TEMPERATURE[jr.index]:
                if not jr.thermal.can_clear(jr.temperature_c):
                    continue
                jr.thermal.clear()
                self._set_fault(_OVER_TEMPERATURE[jr.index], False)
            if self.faults & _OVER_CURRENT[jr.index]:
                jr.over_current.clear()
                self._set_fault(_OVER_CURRENT[jr.index], False)
        if not self.faults & _LATCHING and self.broken_reason is None:
            self.state = NodeState.STOPPED

    def _on_command(self, sig: dict[str, float]) -> None:
        mode = JointMode(int(sig["mode"]))
        applies = (bool(sig["apply_j0"]), bool(sig["apply_j1"]))
        if not self.motion_allowed:
            self._refuse(f"node state {self.state.name}, {self.broken_reason or 'config'}")
            return
        targets: list[float] = []
        for j in (0, 1):
            target = 0.0
            if applies[j]:
                try:
                    target = self._checked_target(self.joints[j], mode, sig)
                except RangeError as exc:
                    self._refuse(str(exc))
                    return
            targets.append(target)
        for j in (0, 1):
            if applies[j]:
                jr = self.joints[j]
                if jr.released:
                    jr.resume = (mode, targets[j])
                else:
                    self._start_joint(jr, mode, targets[j])
        self._command_seq = int(sig["seq"])
        if self.state in (NodeState.STOPPED, NodeState.BOOT):
            self.state = NodeState.OPERATIONAL
        self._send_status()

    def _refuse(self, why: str) -> None:
        """Refuse a COMMAND: nothing moves, and a STATUS (its command_seq still the last command
        taken) answers at once, so the main board can tell a refusal from a silent node."""
        self.counters.refused_commands += 1
        log.warning("finger %s: command refused: %s", self.node, why)
        self._send_status()

    def _checked_target(self, jr: JointRuntime, mode: JointMode, sig: dict[str, float]) -> float:
        """The command's target for ``jr`` in SI, or RangeError if outside the joint's limits."""
        j = jr.index
        s = jr.settings
        if mode is JointMode.POSITION:
            t = math.radians(sig[f"target_angle_j{j}"])
            lim = jr.cascade.limits
            if not lim.soft_min_rad - 1e-9 <= t <= lim.soft_max_rad + 1e-9:
                raise RangeError(
                    f"joint {j} target {math.degrees(t):.2f}° outside "
                    f"{math.degrees(lim.soft_min_rad):.1f}…{math.degrees(lim.soft_max_rad):.1f}°"
                )
            return t
        if mode is JointMode.CURRENT:
            t = units.wire_to_amp(sig[f"target_current_j{j}"])
            if abs(t) > s.max_current_a + 1e-9:
                raise RangeError(
                    f"joint {j} current {t * 1e3:.0f} mA above {s.max_current_a * 1e3:.0f} mA"
                )
            return t
        if mode is JointMode.VELOCITY:
            t = math.radians(sig[f"target_velocity_j{j}"])
            if abs(t) > s.max_speed_rad_s + 1e-9:
                raise RangeError(
                    f"joint {j} speed {math.degrees(t):.1f} °/s above "
                    f"{math.degrees(s.max_speed_rad_s):.0f} °/s"
                )
            return t
        if mode is JointMode.FORCE:
            t = units.wire_to_newton(sig[f"target_force_j{j}"])
            cap = units.wire_to_newton(
                self.config[f"force.{2 * j}.max_force"]
                + self.config[f"force.{2 * j + 1}.max_force"]
            )
            if not 0.0 <= t <= cap:
                raise RangeError(f"joint {j} force {t:.2f} N outside 0…{cap:.1f} N")
            return t
        return 0.0

    def _start_joint(self, jr: JointRuntime, mode: JointMode, target: float) -> None:
        ctl = _MODE_FROM_WIRE[mode]
        if ctl is ControlMode.OFF:
            self._motor_off(jr)
            return
        if mode is JointMode.HOLD:
            target = jr.angle
        jr.cascade.set_mode(ctl, target, angle=jr.angle, velocity=jr.velocity, force=jr.force)
        jr.wire_mode = mode
        jr.enabled = True
        jr.bridge.enabled = True

    def _on_limits(self, sig: dict[str, float]) -> None:
        for jr in self.joints:
            j = jr.index
            s = jr.settings
            jr.runtime_current_a = min(units.wire_to_amp(sig[f"max_current_j{j}"]), s.max_current_a)
            jr.runtime_speed_rad_s = min(math.radians(sig[f"max_speed_j{j}"]), s.max_speed_rad_s)
            jr.cascade.limits.speed_limit_rad_s = jr.runtime_speed_rad_s

    # ---- parameters

    def _on_param(self, sig: dict[str, float]) -> None:
        try:
            op = ParamOp(int(sig["op"]))
        except ValueError:
            self._param_reply(ParamOp.READ, 0, ParamStatus.BAD_OP)
            return
        pid = int(sig["param_id"])
        if op is ParamOp.READ:
            self._param_read(pid)
        elif op is ParamOp.WRITE:
            self._param_write(pid, sig)
        elif op is ParamOp.SAVE:
            self._param_reply(op, 0, self._save_config())
        elif op is ParamOp.FACTORY_RESET:
            self.config = FingerConfig(factory_config())
            self.broken_reason = None
            self._set_fault(FaultFlag.CONFIG_BROKEN, False)
            self._apply_config()
            if self.state is NodeState.FAULT and not self.faults & _LATCHING:
                self.state = NodeState.STOPPED
            self._param_reply(op, 0, ParamStatus.OK)
            self._send_status()
        elif op is ParamOp.RTKP_RECORD:
            self._param_reply(op, 0, self._record_rtkp())
        elif op is ParamOp.RTKP_CLEAR:
            self.rtkp = RuntimeKeyParameters()
            self._param_reply(op, 0, self._record_rtkp())
        elif op is ParamOp.READ_RTKP:
            for p in P.RUNTIME_KEY_PARAMETERS:
                self._param_reply(op, p.id, ParamStatus.OK, p, self.rtkp.wire_value(p.name))
        elif op is ParamOp.READ_ALL:
            for p in P.PARAMETERS:
                self._param_reply(op, p.id, ParamStatus.OK, p, self.config[p.name])

    def _param_read(self, pid: int) -> None:
        try:
            p = P.param_by_id(pid)
        except UnknownMessage:
            self._param_reply(ParamOp.READ, pid, ParamStatus.UNKNOWN_ID)
            return
        ro = p.access is P.Access.RO
        value = self.rtkp.wire_value(p.name) if ro else self.config[p.name]
        self._param_reply(ParamOp.READ, pid, ParamStatus.OK, p, value)

    def _param_write(self, pid: int, sig: dict[str, float]) -> None:
        op = ParamOp.WRITE
        try:
            p = P.param_by_id(pid)
        except UnknownMessage:
            self._param_reply(op, pid, ParamStatus.UNKNOWN_ID)
            return
        if p.access is P.Access.RO:
            self._param_reply(op, pid, ParamStatus.READ_ONLY, p, self.rtkp.wire_value(p.name))
            return
        vtype = P.ParamType(int(sig["value_type"]))
        if vtype is not p.type:
            self._param_reply(op, pid, ParamStatus.WRONG_TYPE, p, self.config[p.name])
            return
        key = {P.ParamType.UINT32: "value_u32", P.ParamType.INT32: "value_i32"}.get(
            vtype, "value_f32"
        )
        try:
            stored = self.config.write(p, sig[key])
        except RangeError as exc:
            log.info("finger %s: parameter write refused: %s", self.node, exc)
            self._param_reply(op, pid, ParamStatus.OUT_OF_RANGE, p, self.config[p.name])
            return
        if p.name == "config.state" and self.config.state is P.ConfigState.BROKEN:
            self.broken_reason = "config.state was set to BROKEN"
            self._set_fault(FaultFlag.CONFIG_BROKEN, True)
            for jr in self.joints:
                self._motor_off(jr)
            self.state = NodeState.FAULT
        elif p.name == "config.state" and self.config.state is P.ConfigState.UPDATE:
            for jr in self.joints:
                self._motor_off(jr)
            self.state = NodeState.CONFIG
        elif p.name == "config.state" and self.state is NodeState.CONFIG:
            self.state = NodeState.STOPPED
        self._apply_config()
        self._param_reply(op, pid, ParamStatus.OK, p, stored)
        if p.name == "config.state":
            self._send_status()

    def _save_config(self) -> ParamStatus:
        try:
            self.nvm.save(self.config)
        except FlashError as exc:
            log.error("finger %s: config save failed: %s", self.node, exc)
            return ParamStatus.FLASH_ERROR
        return ParamStatus.OK

    def _record_rtkp(self) -> ParamStatus:
        try:
            self.nvm_rtkp.record(self.rtkp)
        except FlashError as exc:
            log.error("finger %s: runtime key parameter record failed: %s", self.node, exc)
            return ParamStatus.FLASH_ERROR
        return ParamStatus.OK

    def _param_reply(
        self,
        op: ParamOp,
        pid: int,
        status: ParamStatus,
        param: P.Param | None = None,
        value: float = 0.0,
    ) -> None:
        vtype = P.ParamType.UINT32 if param is None else param.type
        sig: dict[str, float] = {
            "op": int(op),
            "value_type": int(vtype),
            "param_id": pid,
            "status": int(status),
        }
        if vtype is P.ParamType.FLOAT32:
            sig["value_f32"] = float(value)
        elif vtype is P.ParamType.INT32:
            sig["value_i32"] = int(value)
        else:
            sig["value_u32"] = int(value) & 0xFFFF_FFFF
        self._queue("PARAM_RESPONSE", sig)

    # ==== CAN out

    def _periodic(self) -> None:
        """Periodic frames and records; runs on the ticks it scheduled itself for."""
        t = self._ticks
        cfg = self.config
        due = self._due
        driver = self.driver
        if driver is not None:  # backstop to ERRIF: TEC/REC/EFLG read every 10 ms at least
            self._track_can_state(driver.status().state)
        rate = cfg["comm.telemetry_rate_hz"]
        if rate > 0 and t >= due["telemetry"]:
            due["telemetry"] = t + max(round(1000.0 / rate), 1)
            if t - self._last_sync_tick > SYNC_TIMEOUT_PERIODS * 1000.0 / rate:
                self._send_telemetry()
        for key, name, send in (
            ("status", "comm.status_rate_hz", self._send_status),
            ("temperature", "comm.temperature_rate_hz", self._send_temperature),
        ):
            hz = cfg[name]
            if hz > 0 and t >= due[key]:
                due[key] = t + max(round(1000.0 / hz), 1)
                send()
        hb = cfg["comm.heartbeat_period_ms"]
        if hb > 0 and t >= due["heartbeat"]:
            due["heartbeat"] = t + int(hb)
            self._send_heartbeat()
        if t >= due["rtkp"]:
            due["rtkp"] = t + self._rtkp_ticks
            self._fold_rtkp()
            self._record_rtkp()
        if self._status_key_now() != self._status_key:
            self._send_status()
        self._next_periodic = min(t + 10, *due.values())

    def _queue(self, name: str, signals: dict[str, float]) -> None:
        if self.node is None or self.driver is None:
            return
        try:
            arbitration_id, data = can.encode(name, signals, self.node)
        except ProtocolError as exc:  # a bug, not bad input: say so, never crash the board
            log.error("finger %s: cannot encode %s: %s", self.node, name, exc)
            return
        tx = self._tx
        if len(tx) >= TX_QUEUE_LIMIT:
            worst = max(tx)
            tx.remove(worst)
            heapq.heapify(tx)
            self.counters.tx_dropped += 1
        heapq.heappush(tx, _Tx(arbitration_id, next(self._tx_seq), data))
        self._drain_tx()

    def _drain_tx(self) -> None:
        driver = self.driver
        if driver is None:
            return
        tx = self._tx
        while tx:
            head = tx[0]
            if not driver.send(CanFrame(head.arbitration_id, head.data)):
                return
            heapq.heappop(tx)
            self.counters.frames_out += 1

    def _send_telemetry(self) -> None:
        j0, j1 = self.joints
        clamp = _clamp
        self._queue(
            "TELEMETRY_POS",
            {
                "angle_j0": clamp(round(math.degrees(j0.angle_filtered), 2), 327.67),
                "angle_j1": clamp(round(math.degrees(j1.angle_filtered), 2), 327.67),
                "velocity_j0": clamp(round(math.degrees(j0.velocity), 1), 3276.7),
                "velocity_j1": clamp(round(math.degrees(j1.velocity), 1), 3276.7),
            },
        )
        self._queue(
            "TELEMETRY_CUR",
            {
                "current_j0": clamp(round(j0.current_filtered * 1e3), 32767),
                "current_j1": clamp(round(j1.current_filtered * 1e3), 32767),
                "duty_j0": clamp(round(j0.duty * 100), 100),
                "duty_j1": clamp(round(j1.duty * 100), 100),
                "sync_seq": self._sync_seq & 0xFFFF,
            },
        )
        self._queue(
            "TACTILE",
            {
                f"force_{ch}": min(max(round(f * 1e3), 0), 65535)
                for ch, f in enumerate(self.forces_n)
            },
        )

    def _status_key_now(self) -> tuple[int, ...]:
        j0, j1 = self.joints
        return (int(j0.wire_mode), int(j1.wire_mode), int(self.state), int(self.faults))

    def _at_target(self, jr: JointRuntime) -> bool:
        if jr.wire_mode in (JointMode.POSITION, JointMode.HOLD):
            return abs(jr.angle - jr.cascade.target) < AT_TARGET_RAD
        return False

    def _send_status(self) -> None:
        if not self.joints:
            return
        self._status_key = self._status_key_now()
        j0, j1 = self.joints
        state = self.config.state
        self._queue(
            "STATUS",
            {
                "mode_j0": int(j0.wire_mode),
                "mode_j1": int(j1.wire_mode),
                "state": int(self.state),
                "config_state": min(int(state), 3),
                "at_target_j0": int(self._at_target(j0)),
                "at_target_j1": int(self._at_target(j1)),
                "faults": int(self.faults),
                "sync_seq": self._sync_seq & 0xFFFF,
                "command_seq": self._command_seq & 0xFF,
            },
        )

    def _send_temperature(self) -> None:
        j0, j1 = self.joints
        self._queue(
            "TEMPERATURE",
            {
                "temperature_j0": _clamp(round(j0.temperature_c, 1), 3276.7),
                "temperature_j1": _clamp(round(j1.temperature_c, 1), 3276.7),
                "temperature_board": _clamp(round(self.board_temperature_c, 1), 3276.7),
                "supply_voltage": min(max(round(self.supply_v * 1e3), 0), 65535),
            },
        )

    def _send_heartbeat(self, *, boot: bool = False) -> None:
        uptime = (self.clock.now_ns - self._boot_ns) // 1_000_000_000
        major, minor, patch = FIRMWARE_VERSION
        self._queue(
            "HEARTBEAT",
            {
                "firmware_major": major,
                "firmware_minor": minor,
                "firmware_patch": patch,
                "state": int(self.state),
                "config_state": min(int(self.config.state), 3),
                "boot": int(boot),
                "config_version": self.config.version & 0xFFFF,
                "uptime": uptime & 0xFFFF,
            },
        )

    def _send_fault(self) -> None:
        driver = self.driver
        tec = rec = 0
        if driver is not None:
            tec, rec = driver.last_status.tec, driver.last_status.rec
        self._queue(
            "FAULT",
            {
                "faults": int(self.faults),
                "raised": int(self._raised_pending),
                "tec": min(tec, 255),
                "rec": min(rec, 255),
                "supply_voltage": min(max(round(self.supply_v * 1e3), 0), 65535),
            },
        )
        self._faults_sent = self.faults
        self._raised_pending = FaultFlag.NONE

    def _count_can_errors(self, driver: Mcp2515Driver) -> None:
        st = driver.stats
        seen = st.error_interrupts + st.bus_errors
        if seen != self._can_errors_seen:
            self.rtkp.values["rtkp.can_error_count"] += seen - self._can_errors_seen
            self._can_errors_seen = seen
            self._track_can_state(driver.last_status.state)

    def _track_can_state(self, state: ErrorState) -> None:
        """Mirror the controller's error state (EFLG) in the CAN fault flags and report each
        change at once in a FAULT frame of its own, with TEC/REC of that moment.

        Each step (warning, passive, bus-off, back to active) gets its own frame because the
        steps can be shorter than a tick (a passive node sending into a corrupted wire reaches
        bus-off within a millisecond at 1 Mbit/s), and because a node that cannot get a frame
        through meanwhile still delivers every step, in order, once it is back on the bus.
        CAN_BUS_OFF stays set until the controller is error-active again (recovery after
        128 × 11 recessive bits), so the frame reporting it is the one that reaches the main board
        after recovery; the next one (error-active, TEC and REC restarted at 0) clears it.
        """
        if state is self._can_state:
            return
        self._can_state = state
        self._set_fault(FaultFlag.CAN_ERROR_WARNING, state is not ErrorState.ERROR_ACTIVE)
        self._set_fault(
            FaultFlag.CAN_ERROR_PASSIVE,
            state in (ErrorState.ERROR_PASSIVE, ErrorState.BUS_OFF),
        )
        self._set_fault(FaultFlag.CAN_BUS_OFF, state is ErrorState.BUS_OFF)
        self._send_fault()

    # ==== power-loss safety

    def flash_busy_power_loss(self, exc: FlashPowerLoss) -> None:
        """Called by the assembly when a flash write was cut by power loss (nothing to do: the
        record store keeps the previous record valid)."""
        log.warning("finger %s: power lost during a flash write (%s)", self.node, exc)


def _clamp(value: float, limit: float) -> float:
    return -limit if value < -limit else (limit if value > limit else value)


_HANDLED = {
    "SYNC": "_on_sync",
    "STOP": "_on_stop",
    "COMMAND": "_on_command",
    "LIMITS": "_on_limits",
    "PARAM_REQUEST": "_on_param",
}
