"""The main board's firmware: hot swap, CAN master, pico link and the host link, on one tick.

What it does (seed 3.3.2–3.3.3, hand-spec §4–5):

* every 1 ms (:data:`TICK_S`): sample the slots' detection inputs and step the hot-swap machines,
  service the CAN controller (receive, refill TX buffers, watch error states), check the host
  watchdog;
* at the report rate (default and ceiling 60 Hz): send the state stream
  (:class:`~protocol.host.messages.HandState`) to every host that said Hello;
* for every host message: carry it out and acknowledge it, answer it with its reply, or refuse it
  with a :class:`~protocol.host.RejectCode` and a reason — never a silent drop;
* events (finger joined / left, faults, overloads, CAN error states, watchdog, lease) to every host.

Motion commands are checked completely before anything moves: a command that names an absent
finger, a joint the variant does not have, or a target out of range is refused as a whole, and no
joint moves that was not asked to.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

from firmware_sim.firmware.main.can_master import CanErrorEvent, CanMaster, ParamResult
from firmware_sim.firmware.main.grasp import GraspNotPossible, closing_angle_deg, posture_for
from firmware_sim.firmware.main.host_session import HostSession, fit_text
from firmware_sim.firmware.main.host_watchdog import DEFAULT_TIMEOUT_S, HostWatchdog, SafeBehaviour
from firmware_sim.firmware.main.hotswap import FaultReason, HotSwapManager, SlotEvent, SlotState
from firmware_sim.firmware.main.lease import ControlLease
from firmware_sim.firmware.main.palm_link import PalmLink
from firmware_sim.hostlink.connection import Connection
from firmware_sim.runtime import Clock, Task
from protocol import params as catalogue
from protocol.can import FaultFlag, NodeState, ParamOp, ParamStatus, ParamType, StopAction
from protocol.can import JointMode as CanMode
from protocol.errors import ProtocolError
from protocol.host import (
    ALL,
    MAX_PAYLOAD,
    PALM_SLOT,
    PROTOCOL_VERSION,
    CanErrorState,
    FaultBits,
    JointMode,
    LeaseRole,
    Posture,
    ProductType,
    RejectCode,
    WatchdogBehaviour,
    messages,
)
from protocol.host.limits import (
    CLIENT_NAME_MAX_BYTES,
    JOINT_CURRENT_LIMIT_MA,
    PARAMS_PER_PAGE,
    REPORT_RATE_MAX_HZ,
)
from protocol.params import ConfigState

log = logging.getLogger(__name__)

TICK_S = 0.001
"""The main board's control tick (1 kHz, the boards' sampling rate: seed 3.3.2)."""

MAIN_VERSION = "1.0.0"
"""The emulated main board firmware's version text."""

CONFIRM_TIMEOUT_S = 0.030
"""How long the main board waits for every finger addressed by a motion command to confirm it
(STATUS.command_seq, sent as soon as a finger takes a command) before it refuses the command to
the host, in s. Assumption: a finger takes a command at its next 1 ms tick; 30 ms leaves room for a
loaded bus. The palm's confirmation is its ``ack_seq`` on the next SPI transfers."""

PICO_CONFIG_VERSION = 1
"""The configuration version reported for the palm board, which runs on built-in tuning."""

DEFAULT_SPEED_DPS = 70.0
"""Position-move speed before the host sets one (the measured joint speed, hand-spec §1)."""

FACTORY_NETWORK = ("192.168.1.20", "255.255.255.0", "192.168.1.1")
"""Factory Ethernet settings (address, netmask, gateway). Assumption: the vendor's are not given."""

_SAFE = {SafeBehaviour.HOLD: WatchdogBehaviour.HOLD, SafeBehaviour.STOP: WatchdogBehaviour.STOP}
_HOST_TO_CAN_MODE = {
    JointMode.POSITION: CanMode.POSITION,
    JointMode.CURRENT: CanMode.CURRENT,
    JointMode.VELOCITY: CanMode.VELOCITY,
    JointMode.FORCE: CanMode.FORCE,
}
_PARAM_STATUS_CODES = {
    ParamStatus.UNKNOWN_ID: RejectCode.UNKNOWN_PARAMETER,
    ParamStatus.READ_ONLY: RejectCode.READ_ONLY,
    ParamStatus.OUT_OF_RANGE: RejectCode.OUT_OF_RANGE,
    ParamStatus.BUSY: RejectCode.BUSY,
    ParamStatus.WRONG_TYPE: RejectCode.BAD_PAYLOAD,
    ParamStatus.FLASH_ERROR: RejectCode.INTERNAL,
    ParamStatus.BAD_OP: RejectCode.NOT_SUPPORTED,
}

#: Messages that move or reconfigure the hand: they need the control lease.
_LEASED: frozenset[type[messages.Message]] = frozenset(
    {
        messages.ConfigureWatchdog,
        messages.Reset,
        messages.Release,
        messages.SetPosture,
        messages.GraspDistance,
        messages.GraspCurrent,
        messages.JointControl,
        messages.SetMaxCurrent,
        messages.SetSpeed,
        messages.SetReportRate,
        messages.RtkpRecord,
        messages.RtkpClear,
        messages.ConfigWrite,
        messages.ConfigReset,
        messages.SetNetwork,
        messages.ResetNetwork,
    }
)

PRESENT_MASK_STATES = frozenset(
    {SlotState.POWERING, SlotState.BOOTING, SlotState.OPERATIONAL, SlotState.SILENT}
)
"""Slot states shown as present in ``present_mask`` (detected and being, or been, brought up)."""

STREAMED_STATES = frozenset({SlotState.OPERATIONAL, SlotState.SILENT})
"""Slot states whose finger has an entry in the state stream (a silent one with COMM_TIMEOUT)."""


class Refused(Exception):
    """A host request the firmware will not carry out (turned into a Reject)."""

    def __init__(self, code: RejectCode, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


@dataclass
class MainBoardConfig:
    """The main board's configuration (what differs between hand variants, and host settings).

    :param product: the variant reported to the host.
    :param finger_slots: the slots fitted with a finger connector (3F: 1, 2, 3; 2F: 1, 2).
    :param report_rate_hz: state stream rate at power-up (≤ 60 Hz).
    :param watchdog_timeout_s: host watchdog timeout at power-up (None: off until configured).
    :param watchdog_behaviour: what the watchdog does.
    """

    product: ProductType = ProductType.HAND_3F
    finger_slots: tuple[int, ...] = (1, 2, 3)
    report_rate_hz: int = REPORT_RATE_MAX_HZ
    watchdog_timeout_s: float | None = DEFAULT_TIMEOUT_S
    watchdog_behaviour: SafeBehaviour = SafeBehaviour.HOLD
    network: tuple[str, str, str] = FACTORY_NETWORK

    def __post_init__(self) -> None:
        if not 1 <= self.report_rate_hz <= REPORT_RATE_MAX_HZ:
            raise ValueError(
                f"report rate {self.report_rate_hz} Hz is outside 1…{REPORT_RATE_MAX_HZ} Hz"
            )


@dataclass
class SlotSettings:
    """Runtime settings the main board keeps per slot (re-sent when a finger joins)."""

    max_current_ma: list[float] = field(default_factory=lambda: list(JOINT_CURRENT_LIMIT_MA))
    speed_dps: list[float] = field(default_factory=lambda: [DEFAULT_SPEED_DPS] * 2)
    customised: bool = False


@dataclass
class HostLinkCounters:
    """Host-link statistics of the main board."""

    sessions_opened: int = 0
    commands: int = 0
    acks: int = 0
    rejects: int = 0
    states_sent: int = 0
    events_sent: int = 0


class MainBoardFirmware:
    """The main board's program.

    :param clock: the board's clock.
    :param config: variant and power-up settings.
    :param hotswap: the slots' hot-swap manager.
    :param can: the CAN master.
    :param palm: the SPI link to the pico board (None: the variant has none wired).
    """

    def __init__(
        self,
        clock: Clock,
        config: MainBoardConfig,
        hotswap: HotSwapManager,
        can: CanMaster,
        palm: PalmLink | None = None,
    ) -> None:
        self._clock = clock
        self.config = config
        self.hotswap = hotswap
        self.can = can
        self.palm = palm
        self.sessions: list[HostSession] = []
        self.lease: ControlLease[HostSession] = ControlLease(self._lease_changed)
        self.watchdog = HostWatchdog(
            config.watchdog_timeout_s or DEFAULT_TIMEOUT_S, config.watchdog_behaviour
        )
        self.watchdog_enabled = config.watchdog_timeout_s is not None
        self.report_rate_hz = config.report_rate_hz
        self.network = config.network
        self.settings = {slot: SlotSettings() for slot in (PALM_SLOT, *config.finger_slots)}
        self.counters = HostLinkCounters()
        self._sample_seq = 0
        self._report_task: Task | None = None
        self._tick_task: Task | None = None
        self._busy: set[int] = set()
        self._palm_present = False
        self._faults_reported: dict[int, FaultBits] = {}
        self._faults_unstreamed: dict[int, FaultBits] = {}
        """Fault bits raised since the last state sample: each is in at least one sample, even
        one that cleared again in between (a bus-off and its recovery take a few ms)."""
        self._confirms: list[_Confirm] = []
        self.on_report: list[Callable[[messages.HandState], None]] = []
        """Called with every HandState sent (tests, figures)."""
        hotswap.add_listener(self._slot_event)
        can.accepting = self._accepting
        can.nodes_present = lambda: bool(hotswap.operational_slots())
        can.on_boot.append(self._node_booted)
        can.on_heard.append(self._node_heard)
        can.on_fault.append(self._node_fault)
        can.on_can_error.append(self._can_error)
        can.on_status.append(self._node_status)

    # ---- life cycle ----

    def start(self) -> None:
        """Start the tick, the CAN master and the state stream."""
        self.can.start()
        self._tick_task = self._clock.call_every(TICK_S, self.tick, name="main-tick", priority=-1)
        self._schedule_report()

    def stop(self) -> None:
        """Stop every periodic task (the hand is powered down)."""
        for task in (self._tick_task, self._report_task):
            if task is not None:
                task.cancel()
        self.can.stop()

    def tick(self) -> None:
        """One 1 ms tick: hot swap, CAN, palm presence, host watchdog."""
        now = self._clock.now
        self.hotswap.tick(now)
        self.can.tick()
        self._check_palm(now)
        if self._confirms:
            self._check_confirms(now)
        if self.watchdog_enabled and self.watchdog.check(now):
            self._watchdog_fired()

    def _schedule_report(self) -> None:
        if self._report_task is not None:
            self._report_task.cancel()
        period_ns = round(1e9 / self.report_rate_hz)
        phase_ns = (self._clock.now_ns + period_ns) % period_ns  # a fresh grid from now
        self._report_task = self._clock.call_every(
            period_ns / 1e9, self._report, name="main-report", phase_s=phase_ns / 1e9
        )

    @property
    def now_us(self) -> int:
        """Device time in µs since power-up."""
        return max(0, round(self._clock.now * 1e6))

    # ---- the CAN side ----

    def _accepting(self, node: int) -> bool:
        machine = self.hotswap.machines.get(node)
        return machine is not None and machine.present

    def _node_booted(self, node: int, now: float) -> None:
        machine = self.hotswap.machines.get(node)
        if machine is not None:
            machine.notify_boot(now)

    def _node_heard(self, node: int, now: float) -> None:
        machine = self.hotswap.machines.get(node)
        if machine is not None:
            machine.notify_heard(now)

    def _node_fault(self, node: int, faults: int, raised: int) -> None:
        for joint, flag in ((0, FaultFlag.OVERLOAD_J0), (1, FaultFlag.OVERLOAD_J1)):
            if raised & flag:
                self._event(messages.Overload(timestamp_us=self.now_us, slot=node, joint=joint))
        self._report_faults(node)

    def _report_faults(self, slot: int, extra: FaultBits = FaultBits.NONE) -> None:
        image = self.can.images.get(slot)
        machine = self.hotswap.machines.get(slot)
        silent = machine is not None and machine.state is SlotState.SILENT
        bits = (image.host_faults(silent=silent) if image is not None else FaultBits.NONE) | extra
        old = self._faults_reported.get(slot, FaultBits.NONE)
        if old != bits:
            self._faults_reported[slot] = bits
            raised = bits & ~old
            if raised:
                self._faults_unstreamed[slot] = self._faults_unstreamed.get(slot, raised) | raised
            self._event(messages.Fault(timestamp_us=self.now_us, slot=slot, bits=bits))

    def _can_error(self, event: CanErrorEvent) -> None:
        self._event(
            messages.CanErrorStateChanged(
                timestamp_us=self.now_us,
                node=event.node,
                state=event.state,
                tec=min(event.tec, 0xFFFF),
                rec=min(event.rec, 0xFFFF),
            )
        )

    def _slot_event(self, event: SlotEvent) -> None:
        slot, old, new = event.slot, event.old, event.new
        if new is SlotState.OPERATIONAL and old is SlotState.BOOTING:
            settings = self.settings[slot]
            if settings.customised:
                self.can.limits(
                    slot,
                    (settings.max_current_ma[0], settings.max_current_ma[1]),
                    (settings.speed_dps[0], settings.speed_dps[1]),
                )
            self._faults_reported.pop(slot, None)
            self._faults_unstreamed.pop(slot, None)
            self._event(messages.FingerJoined(timestamp_us=self.now_us, slot=slot))
            image = self.can.images.get(slot)
            if image is not None and image.faults:
                self._report_faults(slot)
        elif new is SlotState.SILENT or (old is SlotState.SILENT and new is SlotState.OPERATIONAL):
            self._report_faults(slot)
        elif new in (SlotState.ABSENT, SlotState.FAULT):
            self._busy.discard(slot)
            if new is SlotState.FAULT:
                self._report_faults(
                    slot,
                    _SLOT_FAULT_BITS.get(event.fault, FaultBits.POWER)
                    if event.fault
                    else FaultBits.POWER,
                )
            if old in STREAMED_STATES:
                self._event(messages.FingerLeft(timestamp_us=self.now_us, slot=slot))
            self.can.forget(slot)
            if new is SlotState.ABSENT and self._faults_reported.pop(slot, FaultBits.NONE):
                self._event(
                    messages.Fault(timestamp_us=self.now_us, slot=slot, bits=FaultBits.NONE)
                )

    def _check_palm(self, now: float) -> None:
        present = self.palm is not None and self.palm.present
        if present != self._palm_present:
            self._palm_present = present
            log.info("palm board %s", "answers" if present else "silent")
            bits = FaultBits.NONE if present else FaultBits.COMM_TIMEOUT
            self._faults_reported[PALM_SLOT] = bits
            self._event(messages.Fault(timestamp_us=self.now_us, slot=PALM_SLOT, bits=bits))

    # ---- state stream and events ----

    def present_mask(self) -> int:
        """Bit n set: slot n is detected (palm: its board answers)."""
        mask = 1 if self._palm_present else 0
        for slot, machine in self.hotswap.machines.items():
            if machine.state in PRESENT_MASK_STATES:
                mask |= 1 << slot
        return mask

    def hand_state(self) -> messages.HandState:
        """One sample of the whole hand, as the stream sends it."""
        fingers = []
        for slot, machine in self.hotswap.machines.items():
            if machine.state not in STREAMED_STATES:
                continue
            image = self.can.images.get(slot)
            if image is None:
                continue
            finger = image.finger_state(slot, silent=machine.state is SlotState.SILENT)
            missed = self._faults_unstreamed.pop(slot, FaultBits.NONE)
            if missed & ~finger.faults:
                finger = dataclasses.replace(finger, faults=finger.faults | missed)
            fingers.append(finger)
        palm = self.palm.state() if self.palm is not None and self._palm_present else None
        self._sample_seq = (self._sample_seq + 1) & 0xFFFF_FFFF
        return messages.HandState(
            timestamp_us=self.now_us,
            sample_seq=self._sample_seq,
            present_mask=self.present_mask(),
            palm=palm,
            fingers=tuple(fingers),
        )

    def _report(self) -> None:
        targets = [s for s in self.sessions if s.welcomed and not s.closed]
        if not targets and not self.on_report:
            return
        state = self.hand_state()
        payload = messages.encode(state)
        for session in targets:
            session.send_payload(messages.HandState.TYPE, payload)
            self.counters.states_sent += 1
        for cb in self.on_report:
            cb(state)

    def _event(self, msg: messages.Message) -> None:
        log.info("event %s", msg)
        for session in self.sessions:
            if session.welcomed and not session.closed:
                session.send(msg)
                self.counters.events_sent += 1

    # ---- sessions, lease, watchdog ----

    def new_session(self, conn: Connection) -> HostSession:
        """The session factory the host-link servers call for each connection."""
        session = HostSession(self, conn)
        self.sessions.append(session)
        self.counters.sessions_opened += 1
        return session

    def session_closed(self, session: HostSession) -> None:
        """A host connection ended: free its lease (the watchdog keeps timing its silence)."""
        if session in self.sessions:
            self.sessions.remove(session)
        self.lease.drop(session)

    def _lease_changed(self, old: HostSession | None, new: HostSession | None) -> None:
        holder = fit_text(new.label, CLIENT_NAME_MAX_BYTES) if new is not None else ""
        for session in self.sessions:
            if session.welcomed and not session.closed:
                session.send(
                    messages.LeaseChanged(
                        timestamp_us=self.now_us, role=self.lease.role(session), holder=holder
                    )
                )
        if new is not None:
            self._feed_watchdog()

    def heard_from(self, session: HostSession) -> None:
        """Any intact frame from ``session`` (feeds the watchdog if it holds the lease)."""
        if self.lease.holder is session:
            self._feed_watchdog()

    def _feed_watchdog(self) -> None:
        if not self.watchdog_enabled:
            return
        silent_for = self.watchdog.feed(self._clock.now)
        if silent_for is not None:
            self._event(
                messages.HostReturned(
                    timestamp_us=self.now_us, silent_ms=min(round(silent_for * 1e3), 0xFFFF_FFFF)
                )
            )

    def _watchdog_fired(self) -> None:
        behaviour = self.watchdog.behaviour
        log.warning(
            "host silent for more than %.3f s: %s", self.watchdog.timeout_s, behaviour.value
        )
        if behaviour is SafeBehaviour.HOLD:
            for slot in self.hotswap.operational_slots():
                self.can.command_joints(slot, CanMode.HOLD, (0, 1))
            if self.palm is not None and self._palm_present:
                self.palm.hold((0, 1))
        else:
            self.can.stop_nodes(StopAction.RELEASE)
            if self.palm is not None and self._palm_present:
                self.palm.release()
        self._event(
            messages.WatchdogFired(
                timestamp_us=self.now_us,
                timeout_ms=min(max(1, round(self.watchdog.timeout_s * 1e3)), 0xFFFF),
                behaviour=_SAFE[behaviour],
            )
        )

    # ---- dispatch ----

    def handle(self, session: HostSession, msg: messages.Message, seq: int) -> None:
        """Carry out one host message and answer it."""
        self.counters.commands += 1
        self.heard_from(session)
        cls = type(msg)
        try:
            if msg.DIRECTION is messages.Direction.TO_HOST:
                raise Refused(
                    RejectCode.NOT_SUPPORTED,
                    f"{cls.__name__} is sent by the hand, not to it",
                )
            if cls in _LEASED:
                self._check_lease(session)
            handler = _HANDLERS.get(cls)
            if handler is None:
                raise Refused(RejectCode.NOT_SUPPORTED, f"{cls.__name__} is not handled")
            reply = handler(self, session, msg, seq)
        except Refused as refused:
            self.counters.rejects += 1
            session.reject(seq, cls.TYPE, refused.code, refused.reason)
            return
        if reply is _NO_REPLY:
            return
        if reply is None:
            self.counters.acks += 1
            session.ack(seq, cls.TYPE)
        elif isinstance(reply, messages.Message):
            session.send(reply)

    def _check_lease(self, session: HostSession) -> None:
        holder = self.lease.holder
        if holder is None:
            self.lease.give(session)
        elif holder is not session:
            raise Refused(
                RejectCode.NOT_LEASE_HOLDER,
                f"{holder.label} holds the control lease; send LeaseTakeOver to take it",
            )

    # ---- checks shared by handlers ----

    def _check_slot(self, slot: int) -> None:
        if slot == PALM_SLOT:
            if self.palm is None:
                raise Refused(RejectCode.UNKNOWN_JOINT, "this hand has no palm board")
            if not self._palm_present:
                raise Refused(RejectCode.FINGER_ABSENT, "the palm board does not answer")
            return
        machine = self.hotswap.machines.get(slot)
        if machine is None:
            fitted = ", ".join(str(s) for s in self.config.finger_slots)
            raise Refused(
                RejectCode.UNKNOWN_JOINT,
                f"slot {slot} is not fitted on the {self.config.product.name} (slots {fitted})",
            )
        if machine.state is not SlotState.OPERATIONAL:
            what = {
                SlotState.ABSENT: "is empty",
                SlotState.DETECTING: "is being detected",
                SlotState.POWERING: "is powering up",
                SlotState.BOOTING: "is booting",
                SlotState.SILENT: "does not answer",
                SlotState.FAULT: f"is in fault ({(machine.fault.value if machine.fault else '?')})",
            }[machine.state]
            raise Refused(RejectCode.FINGER_ABSENT, f"the finger in slot {slot} {what}")

    def _check_busy(self, slot: int) -> None:
        if slot in self._busy:
            raise Refused(RejectCode.BUSY, f"slot {slot} is busy with an earlier request")

    # ---- handlers (return None for an Ack, a reply message, or _NO_REPLY) ----

    def _hello(self, s: HostSession, m: messages.Hello, seq: int) -> messages.Message:
        if m.protocol_version != PROTOCOL_VERSION:
            raise Refused(
                RejectCode.BAD_VERSION,
                f"the hand speaks protocol version {PROTOCOL_VERSION}, not {m.protocol_version}",
            )
        self.lease.drop(s)
        s.client_name = m.client_name
        s.welcomed = True
        return messages.Welcome(
            ref_seq=seq,
            protocol_version=PROTOCOL_VERSION,
            product=self.config.product,
            main_version=MAIN_VERSION,
            max_payload=MAX_PAYLOAD,
            report_rate_hz=self.report_rate_hz,
            present_mask=self.present_mask(),
            lease=self.lease.role(s),
        )

    def _heartbeat(self, s: HostSession, m: messages.Heartbeat, seq: int) -> object:
        return _NO_REPLY

    def _configure_watchdog(self, s: HostSession, m: messages.ConfigureWatchdog, seq: int) -> None:
        behaviour = (
            SafeBehaviour.HOLD if m.behaviour is WatchdogBehaviour.HOLD else SafeBehaviour.STOP
        )
        if m.timeout_ms == 0:
            self.watchdog_enabled = False
            self.watchdog.disarm()
            self.watchdog.behaviour = behaviour
            return
        self.watchdog.configure(m.timeout_ms / 1e3, behaviour)
        self.watchdog_enabled = True
        self.watchdog.feed(self._clock.now)

    def _lease_acquire(self, s: HostSession, m: messages.LeaseAcquire, seq: int) -> None:
        holder = self.lease.holder
        if holder is not None and holder is not s:
            raise Refused(RejectCode.LEASE_HELD, f"{holder.label} holds the control lease")
        if m.client_name:
            s.client_name = m.client_name
        self.lease.give(s)

    def _lease_release(self, s: HostSession, m: messages.LeaseRelease, seq: int) -> None:
        if not self.lease.drop(s):
            raise Refused(RejectCode.NOT_LEASE_HOLDER, "this client does not hold the lease")

    def _lease_take_over(self, s: HostSession, m: messages.LeaseTakeOver, seq: int) -> None:
        if m.client_name:
            s.client_name = m.client_name
        self.lease.give(s)

    def _query_main_version(
        self, s: HostSession, m: messages.QueryMainVersion, seq: int
    ) -> messages.Message:
        return messages.MainVersion(ref_seq=seq, version=MAIN_VERSION)

    def _query_finger_version(
        self, s: HostSession, m: messages.QueryFingerVersion, seq: int
    ) -> messages.Message:
        self._check_slot(m.slot)
        if m.slot == PALM_SLOT:
            assert self.palm is not None
            return messages.FingerVersion(ref_seq=seq, slot=m.slot, version=self.palm.version)
        image = self.can.images[m.slot]
        return messages.FingerVersion(ref_seq=seq, slot=m.slot, version=image.firmware_text)

    def _query_config_version(
        self, s: HostSession, m: messages.QueryFingerConfigVersion, seq: int
    ) -> messages.Message:
        self._check_slot(m.slot)
        if m.slot == PALM_SLOT:
            # The pico runs on its built-in tuning (no configuration in flash): version 1, normal.
            return messages.FingerConfigVersion(
                ref_seq=seq,
                slot=m.slot,
                version_num=PICO_CONFIG_VERSION,
                version_name="pico built-in",
                state=ConfigState.NORMAL,
            )
        image = self.can.images[m.slot]
        return messages.FingerConfigVersion(
            ref_seq=seq,
            slot=m.slot,
            version_num=image.config_version,
            version_name=f"config v{image.config_version}",
            state=image.config_state,
        )

    def _query_product(
        self, s: HostSession, m: messages.QueryProductType, seq: int
    ) -> messages.Message:
        return messages.ProductTypeReply(ref_seq=seq, product=self.config.product)

    def _query_rate(
        self, s: HostSession, m: messages.QueryReportRate, seq: int
    ) -> messages.Message:
        return messages.ReportRate(ref_seq=seq, rate_hz=self.report_rate_hz)

    def _query_network(
        self, s: HostSession, m: messages.QueryNetwork, seq: int
    ) -> messages.Message:
        ip, mask, gw = self.network
        return messages.NetworkSettings(ref_seq=seq, ip=ip, netmask=mask, gateway=gw)

    def _stop(self, s: HostSession, m: messages.Stop, seq: int) -> None:
        if m.slot == ALL:
            if m.joint == ALL:
                self.can.stop_nodes(StopAction.HOLD)
                if self.palm is not None and self._palm_present:
                    self.palm.hold((0, 1))
                return
            joints: tuple[int, ...] = (m.joint,)
            for slot in self.hotswap.operational_slots():
                self.can.command_joints(slot, CanMode.HOLD, joints)
            if self.palm is not None and self._palm_present:
                self.palm.hold(joints)
            return
        self._check_slot(m.slot)
        joints = (0, 1) if m.joint == ALL else (m.joint,)
        if m.slot == PALM_SLOT:
            assert self.palm is not None
            self.palm.hold(joints)
        elif m.joint == ALL:
            self.can.stop_nodes(StopAction.HOLD, 1 << m.slot)
        else:
            self.can.command_joints(m.slot, CanMode.HOLD, joints)

    def _reset(self, s: HostSession, m: messages.Reset, seq: int) -> object:
        sent = {
            slot: self.can.command(slot, CanMode.POSITION, 0.0, 0.0)
            for slot in self.hotswap.operational_slots()
        }
        palm = self.palm is not None and self._palm_present
        if self.palm is not None and palm:
            self.palm.position(0, 0.0)
            self.palm.position(1, 0.0)
        return self._confirm(s, seq, m.TYPE, sent, palm)

    def _release(self, s: HostSession, m: messages.Release, seq: int) -> None:
        self.can.stop_nodes(StopAction.RELEASE)
        if self.palm is not None and self._palm_present:
            self.palm.release()

    def _posture_fingers(
        self, posture: Posture
    ) -> tuple[tuple[float, float], tuple[int, ...], float]:
        try:
            p = posture_for(posture, self.config.finger_slots)
        except GraspNotPossible as exc:
            raise Refused(RejectCode.NOT_SUPPORTED, str(exc)) from exc
        self._check_slot(PALM_SLOT)
        for slot in p.fingers:
            self._check_slot(slot)
        return p.palm_deg, p.fingers, p.gap_mm

    def _set_palm(self, palm_deg: tuple[float, float]) -> None:
        assert self.palm is not None
        self.palm.position(0, palm_deg[0])
        self.palm.position(1, palm_deg[1])

    def _set_posture(self, s: HostSession, m: messages.SetPosture, seq: int) -> object:
        palm_deg, _fingers, _gap = self._posture_fingers(m.posture)
        self._set_palm(palm_deg)
        return self._confirm(s, seq, m.TYPE, {}, True)

    def _grasp_distance(self, s: HostSession, m: messages.GraspDistance, seq: int) -> object:
        palm_deg, fingers, gap = self._posture_fingers(m.posture)
        try:
            q0 = closing_angle_deg(gap, m.distance_mm)
        except GraspNotPossible as exc:
            raise Refused(RejectCode.OUT_OF_RANGE, str(exc)) from exc
        self._set_palm(palm_deg)
        sent = {
            slot: self.can.command(slot, CanMode.POSITION, round(q0, 2), round(-q0, 2))
            for slot in fingers
        }
        return self._confirm(s, seq, m.TYPE, sent, True)

    def _grasp_current(self, s: HostSession, m: messages.GraspCurrent, seq: int) -> object:
        palm_deg, fingers, _gap = self._posture_fingers(m.posture)
        self._set_palm(palm_deg)
        sent = {
            slot: self.can.command(slot, CanMode.CURRENT, m.current0_ma, m.current1_ma)
            for slot in fingers
        }
        return self._confirm(s, seq, m.TYPE, sent, True)

    def _joint_control(self, s: HostSession, m: messages.JointControl, seq: int) -> object:
        for target in m.targets:  # check everything before anything moves
            self._check_slot(target.slot)
        by_slot: dict[int, dict[JointMode, dict[int, float]]] = {}
        for target in m.targets:
            by_slot.setdefault(target.slot, {}).setdefault(target.mode, {})[target.joint] = (
                target.value
            )
        sent: dict[int, int] = {}
        palm = False
        for slot, modes in by_slot.items():
            for mode, joints in modes.items():
                if slot == PALM_SLOT:
                    assert self.palm is not None
                    for joint, value in joints.items():
                        self.palm.position(joint, value)
                    palm = True
                    continue
                sent[slot] = self.can.command(
                    slot, _HOST_TO_CAN_MODE[mode], joints.get(0), joints.get(1)
                )
        return self._confirm(s, seq, m.TYPE, sent, palm)

    def _set_max_current(self, s: HostSession, m: messages.SetMaxCurrent, seq: int) -> None:
        for item in m.limits:
            self._check_slot(item.slot)
        for item in m.limits:
            self.settings[item.slot].max_current_ma[item.joint] = item.current_ma
            if item.slot == PALM_SLOT:
                assert self.palm is not None
                self.palm.set_limits(item.joint, max_current_ma=item.current_ma)
        self._send_limits({i.slot for i in m.limits})

    def _set_speed(self, s: HostSession, m: messages.SetSpeed, seq: int) -> None:
        for item in m.speeds:
            self._check_slot(item.slot)
        for item in m.speeds:
            self.settings[item.slot].speed_dps[item.joint] = item.speed_dps
            if item.slot == PALM_SLOT:
                assert self.palm is not None
                self.palm.set_limits(item.joint, speed_dps=item.speed_dps)
        self._send_limits({i.slot for i in m.speeds})

    def _send_limits(self, slots: set[int]) -> None:
        for slot in sorted(slots - {PALM_SLOT}):
            st = self.settings[slot]
            st.customised = True
            self.can.limits(
                slot,
                (st.max_current_ma[0], st.max_current_ma[1]),
                (st.speed_dps[0], st.speed_dps[1]),
            )

    def _set_report_rate(self, s: HostSession, m: messages.SetReportRate, seq: int) -> None:
        if m.rate_hz != self.report_rate_hz:
            self.report_rate_hz = m.rate_hz
            self._schedule_report()

    # -- maintenance over PARAM_REQUEST (asynchronous: the reply comes when the node answers) --

    def _finger_only(self, slot: int, what: str) -> None:
        if slot == PALM_SLOT:
            raise Refused(RejectCode.NOT_SUPPORTED, f"the palm board has no {what}")
        self._check_slot(slot)
        self._check_busy(slot)

    def _async_done(self, slot: int, s: HostSession) -> bool:
        self._busy.discard(slot)
        return not s.closed

    def _rtkp_get(self, s: HostSession, m: messages.RtkpGet, seq: int) -> object:
        self._finger_only(m.slot, "runtime key parameters")
        slot = m.slot

        def done(results: list[ParamResult] | None) -> None:
            if not self._async_done(slot, s):
                return
            problem = _param_problem(results, slot)
            if problem is not None:
                s.reject(seq, m.TYPE, *problem)
                return
            assert results is not None
            s.send(messages.RtkpReport(ref_seq=seq, slot=slot, params=_param_values(results)))

        self._busy.add(slot)
        ids = [p.id for p in catalogue.RUNTIME_KEY_PARAMETERS]
        self._read_params(slot, ParamOp.READ_RTKP, ids, done)
        return _NO_REPLY

    def _read_params(
        self,
        slot: int,
        op: ParamOp,
        ids: list[int],
        done: Callable[[list[ParamResult] | None], None],
    ) -> None:
        """Read a whole parameter set with one ``op`` request, then ask again one by one for any
        answer the bus lost (a robust master does not give up on one dropped frame)."""
        wanted = set(ids)

        def collected(results: list[ParamResult] | None) -> None:
            got = {r.param_id: r for r in results or ()}
            if any(r.status is not ParamStatus.OK for r in got.values()):
                done(list(got.values()))
                return
            missing = sorted(wanted - set(got))
            if not missing:
                done(list(got.values()))
                return
            if results is None or (not results and len(missing) == len(wanted)):
                done(None)  # the node does not answer at all
                return
            log.info("slot %d: %d answers lost; reading them one by one", slot, len(missing))

            def one(pid: int, rest: list[int]) -> None:
                def answered(r: list[ParamResult] | None) -> None:
                    if r is None:
                        done(None)
                        return
                    for item in r:
                        got[item.param_id] = ParamResult(
                            item.node, op, item.param_id, item.status, item.value
                        )
                    if rest:
                        one(rest[0], rest[1:])
                    else:
                        done(list(got.values()))

                self.can.param_request(slot, ParamOp.READ, answered, param_id=pid)

            one(missing[0], missing[1:])

        self.can.param_request(slot, op, collected, expected=len(ids), partial=True)

    def _rtkp_op(self, s: HostSession, slot: int, op: ParamOp, seq: int, msg_type: int) -> object:
        self._finger_only(slot, "runtime key parameters")

        def done(results: list[ParamResult] | None) -> None:
            if not self._async_done(slot, s):
                return
            problem = _param_problem(results, slot)
            if problem is not None:
                s.reject(seq, msg_type, *problem)
            else:
                self.counters.acks += 1
                s.ack(seq, msg_type)

        self._busy.add(slot)
        self.can.param_request(slot, op, done)
        return _NO_REPLY

    def _rtkp_record(self, s: HostSession, m: messages.RtkpRecord, seq: int) -> object:
        return self._rtkp_op(s, m.slot, ParamOp.RTKP_RECORD, seq, m.TYPE)

    def _rtkp_clear(self, s: HostSession, m: messages.RtkpClear, seq: int) -> object:
        return self._rtkp_op(s, m.slot, ParamOp.RTKP_CLEAR, seq, m.TYPE)

    def _config_read(self, s: HostSession, m: messages.ConfigRead, seq: int) -> object:
        self._finger_only(m.slot, "finger configuration")
        count = len(catalogue.PARAMETERS)
        pages = max(1, -(-count // PARAMS_PER_PAGE))
        if m.page >= pages:
            raise Refused(
                RejectCode.OUT_OF_RANGE, f"page {m.page} requested; the configuration has {pages}"
            )
        slot = m.slot

        def done(results: list[ParamResult] | None) -> None:
            if not self._async_done(slot, s):
                return
            problem = _param_problem(results, slot)
            if problem is not None:
                s.reject(seq, m.TYPE, *problem)
                return
            assert results is not None
            ordered = sorted(results, key=lambda r: r.param_id)
            page = ordered[m.page * PARAMS_PER_PAGE : (m.page + 1) * PARAMS_PER_PAGE]
            values = _param_values(page)
            s.send(
                messages.ConfigPage(
                    ref_seq=seq, slot=slot, page=m.page, page_count=pages, params=values
                )
            )

        self._busy.add(slot)
        self._read_params(slot, ParamOp.READ_ALL, [p.id for p in catalogue.PARAMETERS], done)
        return _NO_REPLY

    def _config_write(self, s: HostSession, m: messages.ConfigWrite, seq: int) -> object:
        self._finger_only(m.slot, "finger configuration")
        if not m.params and not m.commit:
            return None
        slot = m.slot
        todo = list(m.params)

        def finish(problem: tuple[RejectCode, str] | None) -> None:
            if not self._async_done(slot, s):
                return
            if problem is not None:
                s.reject(seq, m.TYPE, *problem)
            else:
                self.counters.acks += 1
                s.ack(seq, m.TYPE)

        def write_next() -> None:
            if todo:
                p = todo.pop(0)
                self.can.param_request(
                    slot,
                    ParamOp.WRITE,
                    wrote,
                    param_id=p.param_id,
                    value_type=ParamType(p.param.type),
                    value=p.value,
                )
            elif m.commit:
                self.can.param_request(slot, ParamOp.SAVE, saved, timeout_s=1.0)
            else:
                finish(None)

        def wrote(results: list[ParamResult] | None) -> None:
            problem = _param_problem(results, slot)
            if problem is not None:
                finish(problem)
            else:
                write_next()

        def saved(results: list[ParamResult] | None) -> None:
            finish(_param_problem(results, slot))

        self._busy.add(slot)
        write_next()
        return _NO_REPLY

    def _config_reset(self, s: HostSession, m: messages.ConfigReset, seq: int) -> object:
        """The board's factory image into RAM (CAN FACTORY_RESET), then flash if ``commit``."""
        self._finger_only(m.slot, "finger configuration")
        slot = m.slot

        def finish(results: list[ParamResult] | None) -> None:
            if not self._async_done(slot, s):
                return
            problem = _param_problem(results, slot)
            if problem is not None:
                s.reject(seq, m.TYPE, *problem)
            else:
                self.counters.acks += 1
                s.ack(seq, m.TYPE)

        def reset(results: list[ParamResult] | None) -> None:
            problem = _param_problem(results, slot)
            if problem is None and m.commit:
                self.can.param_request(slot, ParamOp.SAVE, finish, timeout_s=1.0)
            else:
                finish(results)

        self._busy.add(slot)
        self.can.param_request(slot, ParamOp.FACTORY_RESET, reset)
        return _NO_REPLY

    def _set_network(self, s: HostSession, m: messages.SetNetwork, seq: int) -> None:
        self.network = (m.ip, m.netmask, m.gateway)

    def _reset_network(self, s: HostSession, m: messages.ResetNetwork, seq: int) -> None:
        self.network = FACTORY_NETWORK

    # ---- confirmation of motion commands by the boards ----

    def _confirm(
        self, s: HostSession, seq: int, msg_type: int, sent: dict[int, int], palm: bool
    ) -> object:
        """Answer when every board addressed has taken its command (or refuse on timeout)."""
        if not sent and not palm:
            return None
        spi_transfers = self.palm.transfers if self.palm is not None else 0
        refusals = self.palm.refusals if self.palm is not None else 0
        self._confirms.append(
            _Confirm(
                s,
                seq,
                msg_type,
                dict(sent),
                palm,
                self._clock.now + CONFIRM_TIMEOUT_S,
                spi_transfers,
                refusals,
                self._clock.now,
            )
        )
        return _NO_REPLY

    def _node_status(self, node: int) -> None:
        if self._confirms:
            self._check_confirms(self._clock.now)

    def _check_confirms(self, now: float) -> None:
        for c in list(self._confirms):
            for slot, cmd_seq in list(c.nodes.items()):
                image = self.can.images.get(slot)
                # taken: the node's last command is this one or a later one (8-bit sequence)
                if image is not None and 0 <= (image.command_seq - cmd_seq) & 0xFF < 0x80:
                    del c.nodes[slot]
            palm_refused = False
            if c.palm and self.palm is not None:
                if self.palm.refusals > c.palm_refusals:
                    palm_refused = True
                elif self.palm.settled and self.palm.transfers >= c.palm_transfers + 2:
                    c.palm = False
            done = not c.nodes and not c.palm
            if not (done or palm_refused or now >= c.deadline):
                continue
            self._confirms.remove(c)
            if c.session.closed:
                continue
            if done and not palm_refused:
                self.counters.acks += 1
                c.session.ack(c.seq, c.msg_type)
                continue
            self.counters.rejects += 1
            code, reason = self._unconfirmed(c, palm_refused)
            c.session.reject(c.seq, c.msg_type, code, reason)

    def _unconfirmed(self, c: _Confirm, palm_refused: bool) -> tuple[RejectCode, str]:
        """Why the boards left in ``c`` did not confirm: the code and a reason naming each.

        A finger that answered (a STATUS since the command, whose command_seq is older) refused
        the command: CONFIG_BROKEN for a broken config, else OUT_OF_RANGE. A finger that said
        nothing since the command did not get it or could not answer: FINGER_ABSENT once its slot
        lost it, else TIMEOUT (silent, bus-off). Codes rank CONFIG_BROKEN, OUT_OF_RANGE,
        FINGER_ABSENT, TIMEOUT: the first is the one a host can act on.
        """
        rank = (
            RejectCode.CONFIG_BROKEN,
            RejectCode.OUT_OF_RANGE,
            RejectCode.FINGER_ABSENT,
            RejectCode.TIMEOUT,
        )
        found: list[tuple[RejectCode, str]] = []
        for slot in sorted(c.nodes):
            found.append(self._why_not_confirmed(slot, c.sent_at))
        if c.palm:
            if palm_refused:
                found.append((RejectCode.OUT_OF_RANGE, "the palm refused the command"))
            else:
                found.append((RejectCode.TIMEOUT, "the palm did not confirm the command in time"))
        code = min((f[0] for f in found), key=rank.index)
        taken = "; the other boards took it" if self._confirm_had_others(c) else ""
        return code, "; ".join(f[1] for f in found) + taken

    def _confirm_had_others(self, c: _Confirm) -> bool:
        return c.total > len(c.nodes) + int(c.palm)

    def _why_not_confirmed(self, slot: int, sent_at: float) -> tuple[RejectCode, str]:
        machine = self.hotswap.machines.get(slot)
        image = self.can.images.get(slot)
        if machine is None or not machine.present or image is None:
            return RejectCode.FINGER_ABSENT, f"slot {slot}: the finger left before confirming"
        if image.status_at > sent_at:  # it answered, with an older command_seq: refused
            if image.config_state is ConfigState.BROKEN:
                return RejectCode.CONFIG_BROKEN, f"slot {slot} refused it: its config is broken"
            if image.state is NodeState.FAULT:
                faults = image.host_faults(silent=False).name or "no flag set"
                return (
                    RejectCode.OUT_OF_RANGE,
                    f"slot {slot} refused it: stopped by a fault ({faults})",
                )
            return (
                RejectCode.OUT_OF_RANGE,
                f"slot {slot} refused it: a target outside the finger's configured limits "
                f"(see `dorahand config diff`; `dorahand config reset --slot {slot}` restores "
                "the factory ones)",
            )
        if self.can.node_error_state(slot) is CanErrorState.BUS_OFF:
            why = "its CAN controller went bus-off"
        elif machine.state is SlotState.SILENT:
            why = "it is silent on the bus"
        else:
            why = f"no STATUS within {CONFIRM_TIMEOUT_S * 1e3:.0f} ms"
        return RejectCode.TIMEOUT, f"slot {slot} did not answer the command ({why})"

    # ---- status for the emulator's API ----

    def slot_states(self) -> dict[int, SlotState]:
        """Every fitted slot's hot-swap state."""
        return {slot: m.state for slot, m in self.hotswap.machines.items()}

    def lease_role(self, session: HostSession) -> LeaseRole:
        """``session``'s lease role."""
        return self.lease.role(session)


@dataclass
class _Confirm:
    session: HostSession
    seq: int
    msg_type: int
    nodes: dict[int, int]
    palm: bool
    deadline: float
    palm_transfers: int
    palm_refusals: int
    sent_at: float
    """When the commands were queued (a STATUS after it is the node's answer)."""
    total: int = 0
    """Boards addressed (fingers and the palm)."""

    def __post_init__(self) -> None:
        self.total = len(self.nodes) + int(self.palm)


_NO_REPLY = object()
"""Handler result: the reply is sent later (or never, for a Heartbeat)."""


def _param_problem(results: list[ParamResult] | None, slot: int) -> tuple[RejectCode, str] | None:
    if results is None:
        return RejectCode.TIMEOUT, f"the finger in slot {slot} did not answer in time"
    for r in results:
        if r.status is not ParamStatus.OK:
            try:
                name = catalogue.param_by_id(r.param_id).name
            except ProtocolError:  # an id the catalogue does not know: show the number
                name = f"{r.param_id:#06x}"
            return (
                _PARAM_STATUS_CODES.get(r.status, RejectCode.INTERNAL),
                f"slot {slot}: {r.op.name.lower()} of {name} failed: {r.status.name.lower()}",
            )
    return None


def _param_values(results: list[ParamResult]) -> tuple[messages.ParamValue, ...]:
    out = []
    for r in results:
        if r.value is None:
            continue
        try:
            out.append(messages.ParamValue(r.param_id, r.value))
        except ProtocolError as exc:  # a node reporting nonsense: leave that value out
            log.warning(
                "node %d: parameter %#06x value %r dropped: %s", r.node, r.param_id, r.value, exc
            )
    return tuple(out)


_SLOT_FAULT_BITS = {
    FaultReason.WRONG_DETECTION_VOLTAGE: FaultBits.POWER,
    FaultReason.NO_POWER_GOOD: FaultBits.POWER,
    FaultReason.OVERCURRENT: FaultBits.POWER,
    FaultReason.BOOT_TIMEOUT: FaultBits.COMM_TIMEOUT,
    FaultReason.WRONG_NODE: FaultBits.CAN_ERROR,
}


_HANDLERS: dict[type[messages.Message], Callable[..., object]] = {
    messages.Hello: MainBoardFirmware._hello,
    messages.Heartbeat: MainBoardFirmware._heartbeat,
    messages.ConfigureWatchdog: MainBoardFirmware._configure_watchdog,
    messages.LeaseAcquire: MainBoardFirmware._lease_acquire,
    messages.LeaseRelease: MainBoardFirmware._lease_release,
    messages.LeaseTakeOver: MainBoardFirmware._lease_take_over,
    messages.QueryMainVersion: MainBoardFirmware._query_main_version,
    messages.QueryFingerVersion: MainBoardFirmware._query_finger_version,
    messages.QueryFingerConfigVersion: MainBoardFirmware._query_config_version,
    messages.QueryProductType: MainBoardFirmware._query_product,
    messages.QueryReportRate: MainBoardFirmware._query_rate,
    messages.QueryNetwork: MainBoardFirmware._query_network,
    messages.Stop: MainBoardFirmware._stop,
    messages.Reset: MainBoardFirmware._reset,
    messages.Release: MainBoardFirmware._release,
    messages.SetPosture: MainBoardFirmware._set_posture,
    messages.GraspDistance: MainBoardFirmware._grasp_distance,
    messages.GraspCurrent: MainBoardFirmware._grasp_current,
    messages.JointControl: MainBoardFirmware._joint_control,
    messages.SetMaxCurrent: MainBoardFirmware._set_max_current,
    messages.SetSpeed: MainBoardFirmware._set_speed,
    messages.SetReportRate: MainBoardFirmware._set_report_rate,
    messages.RtkpGet: MainBoardFirmware._rtkp_get,
    messages.RtkpRecord: MainBoardFirmware._rtkp_record,
    messages.RtkpClear: MainBoardFirmware._rtkp_clear,
    messages.ConfigRead: MainBoardFirmware._config_read,
    messages.ConfigWrite: MainBoardFirmware._config_write,
    messages.ConfigReset: MainBoardFirmware._config_reset,
    messages.SetNetwork: MainBoardFirmware._set_network,
    messages.ResetNetwork: MainBoardFirmware._reset_network,
}
"""Message class → handler (every TO_HAND message of the protocol has one)."""
