"""The modelled CAN medium: a shared wire with frame timing, arbitration and fault confinement.

Every controller attached to a :class:`CanMedium` sits on one wire. The medium runs on the clock:

* **Timing** — a frame occupies the wire for its exact bit count (stuffing included, see
  :mod:`firmware_sim.bus.timing`) times the bit time; receivers get it at the end of EOF, the wire
  is free again after the 3-bit intermission.
* **Arbitration** — whenever the wire falls idle, every node with a pending frame starts together;
  the lowest arbitration field wins (:func:`~firmware_sim.bus.timing.arbitration_key`), the others
  see a lost arbitration and try again at the next idle point. Requests made at one instant all take
  part (the arbitration event runs after other work due at that instant).
* **Fault confinement** (CAN 2.0; :mod:`firmware_sim.bus.confinement`) — the medium decides each
  attempt's outcome at its start of frame and applies the counter rules at its end: success
  (TEC − 1, REC − 1), ACK error when no other active node can acknowledge (TEC + 8, not when the
  transmitter is error-passive: a lone node stops at TEC = 128), CRC and bit errors from injected
  corruption (TEC + 8, REC + 1), a node on a different bit rate that destroys frames while
  error-active, error-passive "suspend transmission", and bus-off recovery after 128 × 11 recessive
  bits (one per frame tail, ⌊idle / 11⌋ per idle stretch). An error frame occupies the wire for
  its real length.
* **Faults** — :attr:`CanMedium.faults` (:class:`BusFaults`): drop or corrupt chosen frames,
  disconnect a node, a babbling node, a stuck-dominant wire.
* **Statistics** — :attr:`CanMedium.stats`: frames, bits, load, error frames, arbitration losses,
  per-node counts.
* **Listeners** — python-can :class:`can.Listener` objects (``can.Logger`` to record .asc/.blf) or
  callables get every frame as a :class:`can.Message` and, if asked, error frames in SocketCAN's
  encoding.

Fidelity notes: the bits of a frame are not simulated; an outcome decided at start of frame does not
change if a receiver leaves mid-frame. Error-flag superposition is approximated (6 bits, plus one
echo bit when the transmitter answers the receivers' flag).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING

from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.nodes import BabblingNode
from firmware_sim.bus.port import CanController, NodeMode, TxOutcome
from firmware_sim.bus.stats import BusStatistics, NodeStatistics
from firmware_sim.bus.timing import (
    BUS_OFF_RECOVERY_SEQUENCES,
    ERROR_DELIMITER_BITS,
    ERROR_FLAG_BITS,
    IFS_BITS,
    RECESSIVE_SEQUENCE_BITS,
    SUSPEND_TRANSMISSION_BITS,
    Stuffing,
    arbitration_key,
    bit_time_ns,
    frame_bits,
    stuffed_region_bits,
)
from firmware_sim.runtime import Clock, Task

if TYPE_CHECKING:
    import can

log = logging.getLogger(__name__)

FRAME_LOG_LEVEL = 9
"""Per-frame trace level, below DEBUG (python-can's convention)."""

ARBITRATION_PRIORITY = 1000
"""Clock priority of the arbitration event: after other work due at the same instant."""
RECOVERY_PRIORITY = ARBITRATION_PRIORITY - 1

DEFAULT_BITRATE_TOLERANCE = 0.017
"""Largest relative bit-time difference a node may have and still follow the bus: the
oscillator tolerance the MCP2515 data sheet allows between nodes (DS §5.4)."""

MISMATCH_ERROR_BIT = 14
"""Bit position (from SOF) where a node on the wrong bit rate flags an error (an assumption:
somewhere in the arbitration field)."""

# SocketCAN error-frame encoding (linux/can/error.h), used for error frames given to listeners.
CAN_ERR_PROT = 0x008
CAN_ERR_ACK = 0x020
CAN_ERR_BUSERROR = 0x080
CAN_ERR_CNT = 0x200
CAN_ERR_PROT_BIT = 0x01
CAN_ERR_PROT_FORM = 0x02
CAN_ERR_PROT_STUFF = 0x04
CAN_ERR_PROT_LOC_CRC_SEQ = 0x08
CAN_ERR_PROT_LOC_ACK = 0x19


class ErrorKind(Enum):
    """Why an attempt ended in an error frame."""

    ACK = "ack"
    """No other node acknowledged (alone on the wire, or no active receiver)."""
    CRC = "crc"
    """Receivers found a CRC mismatch (a corrupted frame)."""
    BIT = "bit"
    """The transmitter read back a different bit (corruption, a collision of equal ids)."""
    BITRATE = "bitrate"
    """A node on a different bit rate flagged the frame."""
    STUCK = "stuck-dominant"
    """The wire was held dominant."""


class CorruptionKind(Enum):
    """How an injected corruption shows itself."""

    CRC = "crc"
    """A bit flipped in the data: every receiver sees a CRC error after the ACK delimiter."""
    BIT = "bit"
    """The transmitter reads back a wrong bit in the middle of the frame."""


FrameMatch = int | Callable[[CanFrame], bool] | None
"""Which frames a fault applies to: an arbitration id, a predicate, or None for every frame."""


@dataclass(eq=False)
class BusNode:
    """A controller as the medium knows it: its name, statistics and connection."""

    name: str
    controller: CanController
    stats: NodeStatistics
    medium: CanMedium
    wire: _Wire
    wants: bool = True
    suspend_until_ns: int = 0
    busoff_since_ns: int | None = None
    recovery_count: int = 0
    internal: bool = False
    mode: NodeMode = NodeMode.OFF
    """The controller's mode as of its last :meth:`request` (made on every change)."""
    bit_ns: int | None = None
    """The controller's bit time as of its last :meth:`request`."""

    def refresh(self) -> None:
        """Re-read the controller's mode and bit time."""
        ctrl = self.controller
        self.mode = ctrl.can_mode()
        self.bit_ns = ctrl.can_bit_time_ns()

    @property
    def connected(self) -> bool:
        """False while a :meth:`BusFaults.disconnect` fault cuts it off the shared wire."""
        return self.wire is self.medium._wire

    def request(self) -> None:
        """CanLink: the controller has something to send (or changed mode or bit timing)."""
        ctrl = self.controller
        self.mode = ctrl.can_mode()
        self.bit_ns = ctrl.can_bit_time_ns()
        self.wants = True
        self.wire.kick()


@dataclass(slots=True)
class _Attempt:
    frame: CanFrame
    senders: list[BusNode]
    receivers: list[BusNode]
    start_ns: int
    bits: int
    kind: ErrorKind | None
    mismatched: list[BusNode] = field(default_factory=list)
    disturbers: list[BusNode] = field(default_factory=list)
    drop_for: frozenset[str] | None = None
    task: Task | None = None


class _Wire:
    """One collision domain: the shared bus, or the stub of a disconnected node."""

    def __init__(self, medium: CanMedium, *, shared: bool) -> None:
        self.medium = medium
        self.clock = medium.clock
        self.bit_ns = medium.bit_ns
        self.shared = shared
        self.nodes: list[BusNode] = []
        self.idle_at_ns = self.clock.now_ns
        self.run_start_ns: int | None = self.clock.now_ns
        self.current: _Attempt | None = None
        self.arb_task: Task | None = None
        self.recovery_task: Task | None = None
        self.stuck: _StuckDominant | None = None
        self.bus_off_nodes = 0
        """Nodes on this wire being tracked for bus-off recovery."""

    # ---- arbitration ------------------------------------------------------------------------

    def kick(self) -> None:
        if self.arb_task is not None or self.current is not None or self.stuck is not None:
            return
        at = max(self.clock.now_ns, self.idle_at_ns)
        self.arb_task = self.clock.call_at_ns(
            at, self._arbitrate, name="can.arbitration", priority=ARBITRATION_PRIORITY
        )

    def _arbitrate(self) -> None:
        self.arb_task = None
        if self.current is not None or self.stuck is not None:
            return
        now = self.clock.now_ns
        if now < self.idle_at_ns:
            self.kick()
            return
        contenders: list[tuple[int, BusNode, CanFrame]] = []
        retry_at: int | None = None
        sleepers: list[BusNode] | None = None
        for node in self.nodes:
            if not node.wants:
                if node.mode is NodeMode.SLEEP:
                    sleepers = [node] if sleepers is None else [*sleepers, node]
                continue
            ctrl = node.controller
            if node.mode is not NodeMode.ACTIVE:
                node.wants = False  # the controller requests again when its mode changes
                if node.mode is NodeMode.SLEEP:
                    sleepers = [node] if sleepers is None else [*sleepers, node]
                continue
            if ctrl.confinement.bus_off:
                continue  # stays wanting: recovery kicks the wire
            if node.suspend_until_ns > now:
                retry_at = (
                    node.suspend_until_ns
                    if retry_at is None
                    else min(retry_at, node.suspend_until_ns)
                )
                continue
            frame = ctrl.can_next_frame()
            if frame is None:
                node.wants = False
                continue
            contenders.append((arbitration_key(frame), node, frame))
        if not contenders:
            if retry_at is not None:
                self.arb_task = self.clock.call_at_ns(
                    retry_at, self._arbitrate, name="can.arbitration", priority=ARBITRATION_PRIORITY
                )
            return
        if self.bus_off_nodes:
            self._end_recessive_run(now)
        self.run_start_ns = None
        if sleepers is not None:
            for node in sleepers:
                node.controller.can_bus_activity()
        if len(contenders) == 1:
            _key, winner, frame = contenders[0]
            self._start(frame, [winner], now, False)
            return
        best = min(c[0] for c in contenders)
        winners = [c for c in contenders if c[0] == best]
        for key, node, _frame in contenders:
            if key != best:
                node.stats.arbitration_lost += 1
                if self.shared:
                    self.medium.stats.arbitration_losses += 1
                node.controller.can_tx_outcome(TxOutcome.LOST_ARBITRATION)
                node.wants = True
        frame = winners[0][2]
        senders = [w[1] for w in winners]
        collision = any(w[2] != frame for w in winners)
        self._start(frame, senders, now, collision)

    # ---- one attempt ------------------------------------------------------------------------

    def _start(self, frame: CanFrame, senders: list[BusNode], now: int, collision: bool) -> None:
        medium = self.medium
        bit_ns = self.bit_ns
        tol = medium.bitrate_tolerance * bit_ns
        receivers: list[BusNode] = []
        mismatched: list[BusNode] = []
        disturbers: list[BusNode] = []
        any_ack = False
        for node in self.nodes:
            if node in senders:
                continue
            mode = node.mode
            if mode is not NodeMode.ACTIVE and mode is not NodeMode.LISTEN:
                continue
            conf = node.controller.confinement
            if conf.bus_off:
                continue
            bt = node.bit_ns
            if bt is not None and abs(bt - bit_ns) > tol:
                mismatched.append(node)
                if mode is NodeMode.ACTIVE and not conf.passive:
                    disturbers.append(node)
                continue
            receivers.append(node)
            if mode is NodeMode.ACTIVE:
                any_ack = True
        stuffed = stuffed_region_bits(frame) if medium.stuffing is Stuffing.EXACT else None
        full_bits = stuffed + 13 if stuffed is not None else frame_bits(frame, medium.stuffing)
        region = full_bits - 13
        kind: ErrorKind | None = None
        drop_for: frozenset[str] | None = None
        rule = medium.faults._take(frame, senders[0].name) if medium.faults._rules else None
        if collision:
            kind, bits = ErrorKind.BIT, _error_frame_bits(19 if not frame.is_extended else 39, 6)
        elif disturbers:
            kind, bits = ErrorKind.BITRATE, _error_frame_bits(MISMATCH_ERROR_BIT, 6)
        elif rule is not None and rule.action == "corrupt":
            if rule.corruption is CorruptionKind.CRC:
                kind, bits = ErrorKind.CRC, _error_frame_bits(region + 3, 1)
            else:
                kind, bits = ErrorKind.BIT, _error_frame_bits(region // 2, 6)
            if self.shared:
                medium.stats.corrupted += 1
        elif not any_ack:
            kind, bits = ErrorKind.ACK, _error_frame_bits(region + 2, 0)
        else:
            bits = full_bits
            if rule is not None:  # drop
                drop_for = rule.receivers
                if self.shared:
                    medium.stats.dropped += 1
        attempt = _Attempt(
            frame, senders, receivers, now, bits, kind, mismatched, disturbers, drop_for
        )
        self.current = attempt
        self.idle_at_ns = now + bits * bit_ns
        attempt.task = self.clock.call_at_ns(
            self.idle_at_ns - IFS_BITS * bit_ns, self._finish, name="can.eof"
        )

    def _finish(self) -> None:
        attempt = self.current
        if attempt is None:
            return
        self.current = None
        medium = self.medium
        now = self.clock.now_ns
        bit_ns = self.bit_ns
        frame = attempt.frame
        if attempt.kind is None:
            self._succeed(attempt)
        else:
            self._fail(attempt)
        if self.shared:
            stats = medium.stats
            stats.bits += attempt.bits
            stats.busy_ns += attempt.bits * bit_ns
            if attempt.kind is None:
                stats.frames += 1
            else:
                stats.error_frames += 1
        self.run_start_ns = self.idle_at_ns - RECESSIVE_SEQUENCE_BITS * bit_ns
        for node in attempt.senders:
            ctrl = node.controller
            node.wants = ctrl.can_tx_pending()
            if node.wants and node.wire is not self:  # (re)connected while its frame was out
                node.wire.kick()
            if ctrl.confinement.passive:
                node.suspend_until_ns = self.idle_at_ns + SUSPEND_TRANSMISSION_BITS * bit_ns
        if attempt.kind is not None or self.bus_off_nodes:
            self._track_bus_off(now)
        if medium._observers and self.shared:
            medium._emit(attempt, now)
        if log.isEnabledFor(FRAME_LOG_LEVEL):
            log.log(
                FRAME_LOG_LEVEL,
                "%s %s %s %s (%d bits)",
                medium.name,
                "+".join(n.name for n in attempt.senders),
                frame,
                attempt.kind.value if attempt.kind else "ok",
                attempt.bits,
            )
        if self.bus_off_nodes:
            self._schedule_recovery()
        for node in self.nodes:
            if node.wants:
                self.kick()
                break

    def _succeed(self, attempt: _Attempt) -> None:
        frame = attempt.frame
        bits = attempt.bits
        for node in attempt.senders:
            conf = node.controller.confinement
            if conf.tec:
                conf.transmit_success()
            node.stats.tx_frames += 1
            node.stats.tx_bits += bits
            node.controller.can_tx_outcome(TxOutcome.SUCCESS)
        drop_for = attempt.drop_for
        for node in attempt.receivers:
            if node.wire is not self:
                continue
            ctrl = node.controller
            mode = node.mode
            if mode is NodeMode.ACTIVE:
                conf = ctrl.confinement
                if conf.rec:
                    conf.receive_success()
            elif mode is not NodeMode.LISTEN:
                continue
            if drop_for is not None and (not drop_for or node.name in drop_for):
                node.stats.dropped += 1
                continue
            node.stats.rx_frames += 1
            ctrl.can_frame_seen(frame)
        for node in attempt.mismatched:
            self._receive_error(node)

    def _fail(self, attempt: _Attempt) -> None:
        kind = attempt.kind
        senders = attempt.senders
        if kind is ErrorKind.ACK:
            passive_flag = all(n.controller.confinement.passive for n in senders)
            for node in senders:
                node.controller.confinement.transmit_error(ack_error=True)
            for node in attempt.receivers:  # only listen-only nodes can be here
                if node.wire is not self:
                    continue
                if passive_flag:  # a passive error flag is recessive: the frame looks valid
                    node.stats.rx_frames += 1
                    node.controller.can_frame_seen(attempt.frame)
                else:
                    self._receive_error(node)
        elif kind is ErrorKind.CRC:
            active_flag = any(
                n.mode is NodeMode.ACTIVE and not n.controller.confinement.passive
                for n in attempt.receivers
            )
            for node in senders:
                node.controller.confinement.transmit_error(ack_error=not active_flag)
            for node in attempt.receivers:
                self._receive_error(node)
        else:
            for node in senders:
                node.controller.confinement.transmit_error()
            for node in attempt.receivers:
                self._receive_error(node)
            for node in attempt.mismatched:
                self._receive_error(node)
                if node in attempt.disturbers:
                    node.controller.confinement.receive_error(8)  # rule 2: the others' flags
        for node in senders:
            node.stats.tx_errors += 1
            node.controller.can_tx_outcome(TxOutcome.ERROR)

    def _receive_error(self, node: BusNode) -> None:
        if node.wire is not self:
            return
        ctrl = node.controller
        mode = node.mode
        if mode is NodeMode.ACTIVE:
            ctrl.confinement.receive_error(1)
        elif mode is not NodeMode.LISTEN:
            return
        node.stats.rx_errors += 1
        ctrl.can_rx_error()

    # ---- bus-off recovery ------------------------------------------------------------------------

    def _track_bus_off(self, now: int) -> None:
        count = 0
        for node in self.nodes:
            off = node.controller.confinement.bus_off
            if off and node.busoff_since_ns is None:
                node.busoff_since_ns = now
                node.recovery_count = 0
                log.info("%s: node %s is bus-off", self.medium.name, node.name)
            elif not off and node.busoff_since_ns is not None:
                node.busoff_since_ns = None
            if node.busoff_since_ns is not None:
                count += 1
        self.bus_off_nodes = count

    def _sequences(self, node: BusNode, until_ns: int) -> int:
        """Completed 11-bit recessive sequences node has seen in the current recessive run."""
        if self.run_start_ns is None or node.busoff_since_ns is None:
            return 0
        start = max(self.run_start_ns, node.busoff_since_ns)
        return max(0, until_ns - start) // (RECESSIVE_SEQUENCE_BITS * self.bit_ns)

    def _end_recessive_run(self, now: int) -> None:
        for node in self.nodes:
            if node.busoff_since_ns is not None:
                node.recovery_count += self._sequences(node, now)
        self.run_start_ns = None

    def _schedule_recovery(self) -> None:
        if self.recovery_task is not None:
            self.recovery_task.cancel()
            self.recovery_task = None
        if self.run_start_ns is None:
            return
        due: int | None = None
        seq_ns = RECESSIVE_SEQUENCE_BITS * self.bit_ns
        for node in self.nodes:
            if node.busoff_since_ns is None:
                continue
            start = max(self.run_start_ns, node.busoff_since_ns)
            at = start + (BUS_OFF_RECOVERY_SEQUENCES - node.recovery_count) * seq_ns
            due = at if due is None else min(due, at)
        if due is not None:
            self.recovery_task = self.clock.call_at_ns(
                due, self._recovery_check, name="can.bus-off-recovery", priority=RECOVERY_PRIORITY
            )

    def _recovery_check(self) -> None:
        self.recovery_task = None
        now = self.clock.now_ns
        recovered = False
        for node in self.nodes:
            if node.busoff_since_ns is None:
                continue
            if not node.controller.confinement.bus_off:  # reset by its firmware meanwhile
                node.busoff_since_ns = None
                continue
            if node.recovery_count + self._sequences(node, now) >= BUS_OFF_RECOVERY_SEQUENCES:
                node.busoff_since_ns = None
                node.controller.confinement.recover_from_bus_off()
                node.wants = True
                recovered = True
                log.info("%s: node %s recovered from bus-off", self.medium.name, node.name)
        self.bus_off_nodes = sum(1 for n in self.nodes if n.busoff_since_ns is not None)
        self._schedule_recovery()
        if recovered:
            self.kick()

    # ---- stuck dominant ---------------------------------------------------------------------

    def stick(self, fault: _StuckDominant) -> None:
        now = self.clock.now_ns
        self.stuck = fault
        if self.arb_task is not None:
            self.arb_task.cancel()
            self.arb_task = None
        attempt = self.current
        transmitters: list[BusNode] = []
        if attempt is not None:
            self.current = None
            if attempt.task is not None:
                attempt.task.cancel()
            transmitters = attempt.senders
            for node in transmitters:
                node.controller.confinement.transmit_error()  # bit error, then its error flag
                node.stats.tx_errors += 1
                node.controller.can_tx_outcome(TxOutcome.ERROR)
                node.wants = True
        else:
            self._end_recessive_run(now)
        self.run_start_ns = None
        fault.transmitters = transmitters
        for node in self.nodes:  # every receiver sees a stuff error after six dominant bits
            if node not in transmitters and node.mode is NodeMode.ACTIVE:
                self._receive_error(node)
        if self.shared:
            self.medium.stats.error_frames += 1
        if self.recovery_task is not None:
            self.recovery_task.cancel()
            self.recovery_task = None
        first = now + (ERROR_FLAG_BITS + 1 + 14) * self.bit_ns
        period = 8 * self.bit_ns
        fault.step_task = self.clock.call_at_ns(
            first, lambda: self._stuck_step(fault, period), name="can.stuck-dominant"
        )
        self._track_bus_off(now)

    def _stuck_step(self, fault: _StuckDominant, period_ns: int) -> None:
        """Rule 6: every 8 further dominant bits, transmitters TEC += 8, receivers REC += 8."""
        if self.stuck is not fault:
            return
        changed = False
        for node in self.nodes:
            ctrl = node.controller
            conf = ctrl.confinement
            if conf.bus_off or node.mode is not NodeMode.ACTIVE:
                continue
            before = (conf.tec, conf.rec)
            conf.dominant_bits_error(transmitter=node in fault.transmitters)
            changed = changed or (conf.tec, conf.rec) != before
        now = self.clock.now_ns
        self._track_bus_off(now)
        if changed:
            fault.step_task = self.clock.call_at_ns(
                now + period_ns,
                lambda: self._stuck_step(fault, period_ns),
                name="can.stuck-dominant",
            )
        else:
            fault.step_task = None  # every counter has saturated: nothing more can change

    def release(self, fault: _StuckDominant) -> None:
        if self.stuck is not fault:
            return
        self.stuck = None
        if fault.step_task is not None:
            fault.step_task.cancel()
        now = self.clock.now_ns
        self.run_start_ns = now
        self.idle_at_ns = now + RECESSIVE_SEQUENCE_BITS * self.bit_ns  # bus integration
        self._schedule_recovery()
        for node in self.nodes:
            node.wants = True
        self.kick()


def _error_frame_bits(error_at: int, echo: int) -> int:
    """Bits of an attempt cut by an error flag starting at bit ``error_at`` (from SOF)."""
    return error_at + ERROR_FLAG_BITS + echo + ERROR_DELIMITER_BITS + IFS_BITS


# ---- faults --------------------------------------------------------------------------------


class FaultHandle:
    """An injected fault; :meth:`cancel` ends it. ``hits`` counts the frames it affected."""

    def __init__(self, description: str, on_cancel: Callable[[], None]) -> None:
        self.description = description
        self._on_cancel: Callable[[], None] | None = on_cancel
        self.hits = 0

    @property
    def active(self) -> bool:
        """True until cancelled (or, for a counted frame fault, used up)."""
        return self._on_cancel is not None

    def cancel(self) -> None:
        """End the fault (idempotent)."""
        if self._on_cancel is not None:
            cb, self._on_cancel = self._on_cancel, None
            cb()

    def __repr__(self) -> str:
        return f"<FaultHandle {self.description} hits={self.hits} active={self.active}>"


@dataclass
class _FrameRule:
    action: str  # "drop" | "corrupt"
    match: FrameMatch
    sender: str | None
    remaining: int | None
    handle: FaultHandle
    receivers: frozenset[str] | None = None
    corruption: CorruptionKind = CorruptionKind.CRC

    def matches(self, frame: CanFrame, sender: str) -> bool:
        if self.sender is not None and self.sender != sender:
            return False
        m = self.match
        if m is None:
            return True
        if isinstance(m, int):
            return frame.arbitration_id == m
        return bool(m(frame))


@dataclass
class _StuckDominant:
    handle: FaultHandle | None = None
    transmitters: list[BusNode] = field(default_factory=list)
    step_task: Task | None = None


class BusFaults:
    """Fault injection on a :class:`CanMedium`, callable from tests.

    Frame faults apply to the next matching frames in the order they were added; each is used up
    after ``count`` frames (None: until cancelled).
    """

    def __init__(self, medium: CanMedium) -> None:
        self._medium = medium
        self._rules: list[_FrameRule] = []

    def _take(self, frame: CanFrame, sender: str) -> _FrameRule | None:
        for rule in self._rules:
            if rule.matches(frame, sender):
                rule.handle.hits += 1
                if rule.remaining is not None:
                    rule.remaining -= 1
                    if rule.remaining <= 0:
                        rule.handle.cancel()
                return rule
        return None

    def _add(self, rule: _FrameRule) -> FaultHandle:
        self._rules.append(rule)
        return rule.handle

    def _remover(self, holder: list[_FrameRule]) -> Callable[[], None]:
        def remove() -> None:
            if holder[0] in self._rules:
                self._rules.remove(holder[0])

        return remove

    def drop(
        self,
        match: FrameMatch = None,
        *,
        sender: str | None = None,
        count: int | None = 1,
        receivers: list[str] | None = None,
    ) -> FaultHandle:
        """Let matching frames complete on the wire but keep them from ``receivers`` (all when
        None): the sender sees success, those receivers never get the frame.

        Real CAN does not lose a frame silently (every receiver must accept it or flag an error);
        this models loss above the controller — a gateway, a full software queue — for testing
        firmware timeouts. Use :meth:`corrupt` for what the wire itself does.
        """
        holder: list[_FrameRule] = []
        handle = FaultHandle(f"drop {match!r}", self._remover(holder))
        rule = _FrameRule(
            "drop",
            match,
            sender,
            count,
            handle,
            receivers=frozenset(receivers) if receivers is not None else frozenset(),
        )
        holder.append(rule)
        return self._add(rule)

    def corrupt(
        self,
        match: FrameMatch = None,
        *,
        sender: str | None = None,
        count: int | None = 1,
        kind: CorruptionKind = CorruptionKind.CRC,
    ) -> FaultHandle:
        """Corrupt matching frames on the wire: the attempt ends in an error frame, error counters
        move (transmitter TEC + 8, receivers REC + 1) and the sender retries — no receiver ever
        sees a wrong frame."""
        holder: list[_FrameRule] = []
        handle = FaultHandle(f"corrupt {match!r}", self._remover(holder))
        rule = _FrameRule("corrupt", match, sender, count, handle, corruption=kind)
        holder.append(rule)
        return self._add(rule)

    def disconnect(self, name: str) -> None:
        """Cut node ``name`` off the shared wire (a pulled connector).

        It no longer sees the others' frames, and its own attempts go unacknowledged: ACK errors,
        TEC climbs to 128 and stays there, error-passive."""
        medium = self._medium
        node = medium.node(name)
        if not node.connected:
            return
        medium._wire.nodes.remove(node)
        stub = _Wire(medium, shared=False)
        stub.nodes.append(node)
        node.wire = stub
        log.info("%s: node %s disconnected", medium.name, name)
        stub.kick()

    def reconnect(self, name: str) -> None:
        """Put node ``name`` back on the shared wire."""
        medium = self._medium
        node = medium.node(name)
        if node.connected:
            return
        stub = node.wire
        stub.nodes.remove(node)
        for task in (stub.arb_task, stub.recovery_task):
            if task is not None:
                task.cancel()
        node.wire = medium._wire
        medium._wire.nodes.append(node)
        node.wants = True
        log.info("%s: node %s reconnected", medium.name, name)
        medium._wire.kick()

    def babble(
        self,
        arbitration_id: int = 0x000,
        data: bytes = bytes(8),
        *,
        extended: bool = False,
        name: str = "babbler",
    ) -> FaultHandle:
        """Attach a babbling idiot that sends ``arbitration_id`` back to back until cancelled."""
        medium = self._medium
        babbler = BabblingNode(CanFrame(arbitration_id, data, extended), name)
        medium.attach(babbler, name=name, internal=True)
        handle = FaultHandle(f"babble 0x{arbitration_id:X}", lambda: medium.detach(name))
        return handle

    def stick_dominant(self, duration_s: float | None = None) -> FaultHandle:
        """Hold the shared wire dominant (a transceiver with TXD stuck low) for ``duration_s``
        (None: until cancelled).

        The frame on the wire is destroyed; every active node flags errors; from then on each 8
        dominant bits add 8 to every transmitter's TEC and every receiver's REC (CAN 2.0 rule 6), so
        a transmitting node goes bus-off within about 260 bit times and receivers go error-passive.
        No frame can start until the wire is released; bus-off nodes recover only afterwards.
        """
        wire = self._medium._wire
        if wire.stuck is not None:
            raise RuntimeError("the wire is already stuck dominant")
        fault = _StuckDominant()
        handle = FaultHandle("stuck dominant", lambda: wire.release(fault))
        fault.handle = handle
        wire.stick(fault)
        if duration_s is not None:
            self._medium.clock.call_later(duration_s, handle.cancel, name="can.stuck-release")
        return handle

    def clear(self) -> None:
        """Cancel every frame fault (disconnected nodes stay disconnected)."""
        for rule in list(self._rules):
            rule.handle.cancel()


# ---- the medium ----------------------------------------------------------------------------


class CanMedium:
    """A modelled CAN bus that controllers attach to.

    :param clock: the simulation clock.
    :param bitrate: nominal bit rate in bit/s (every attached controller should be configured for
        it; one that is not disturbs the bus as real hardware does).
    :param name: the bus name (python-can ``channel`` of the messages given to listeners).
    :param stuffing: how frame lengths count stuff bits (exact by default).
    :param bitrate_tolerance: relative bit-time mismatch a node may have and still follow.
    :param epoch_s: added to clock time for the timestamps of messages given to listeners.

    Not thread-safe: attach, send and inject from the clock's thread (on a
    :class:`~firmware_sim.runtime.RealTimeClock`, other threads hand work over with
    ``call_soon_threadsafe``).
    """

    def __init__(
        self,
        clock: Clock,
        bitrate: int = 500_000,
        *,
        name: str = "can0",
        stuffing: Stuffing = Stuffing.EXACT,
        bitrate_tolerance: float = DEFAULT_BITRATE_TOLERANCE,
        epoch_s: float = 0.0,
    ) -> None:
        self.clock = clock
        self.bitrate = bitrate
        self.bit_ns = bit_time_ns(bitrate)
        self.name = name
        self.stuffing = stuffing
        self.bitrate_tolerance = bitrate_tolerance
        self.epoch_s = epoch_s
        self._nodes: dict[str, BusNode] = {}
        self._wire = _Wire(self, shared=True)
        self.stats = BusStatistics(started_ns=clock.now_ns)
        self.faults = BusFaults(self)
        self._observers: list[Callable[[BusEvent], None]] = []

    # ---- attaching --------------------------------------------------------------------------

    def attach(
        self, controller: CanController, *, name: str | None = None, internal: bool = False
    ) -> BusNode:
        """Put ``controller`` on the wire under ``name`` (default: its ``name`` attribute).

        :raises ValueError: for a name already on this medium.
        """
        if name is None:
            name = getattr(controller, "name", None) or f"node{len(self._nodes)}"
        if name in self._nodes:
            raise ValueError(f"a node called {name!r} is already attached to {self.name}")
        stats = self.stats.per_node.setdefault(name, NodeStatistics())
        node = BusNode(name, controller, stats, self, self._wire, internal=internal)
        self._nodes[name] = node
        self._wire.nodes.append(node)
        controller.can_link(node)
        node.refresh()
        self._wire.kick()
        return node

    def detach(self, name: str) -> None:
        """Take node ``name`` off the medium (its frame on the wire, if any, still completes)."""
        node = self._nodes.pop(name)
        if node in node.wire.nodes:
            node.wire.nodes.remove(node)
        node.controller.can_link(None)

    def node(self, name: str) -> BusNode:
        """The attached node called ``name``.

        :raises KeyError: naming the nodes that are attached.
        """
        try:
            return self._nodes[name]
        except KeyError:
            raise KeyError(
                f"no node {name!r} on {self.name}; attached: {', '.join(self._nodes) or 'none'}"
            ) from None

    @property
    def nodes(self) -> dict[str, BusNode]:
        """Attached nodes by name."""
        return dict(self._nodes)

    # ---- state ------------------------------------------------------------------------------

    @property
    def idle(self) -> bool:
        """True while nothing is on the shared wire."""
        w = self._wire
        return w.current is None and w.stuck is None and self.clock.now_ns >= w.idle_at_ns

    @property
    def load(self) -> float:
        """Bus load since the statistics were last reset (0..1)."""
        return self.stats.load(self.clock.now_ns)

    def reset_stats(self) -> None:
        """Start the statistics afresh now."""
        self.stats.reset(self.clock.now_ns)

    # ---- listeners --------------------------------------------------------------------------

    def on_event(self, observer: Callable[[BusEvent], None]) -> Callable[[], None]:
        """Call ``observer(event)`` for every frame and error frame on the shared wire.

        Returns a function that removes the observer.
        """
        self._observers.append(observer)

        def remove() -> None:
            if observer in self._observers:
                self._observers.remove(observer)

        return remove

    def add_listener(
        self,
        listener: object,
        *,
        error_frames: bool = False,
        exclude_senders: frozenset[str] | set[str] = frozenset(),
    ) -> Callable[[], None]:
        """Give ``listener`` every frame that completes on the wire, as a :class:`can.Message`.

        ``listener`` is a python-can :class:`can.Listener` (e.g. ``can.Logger("run.blf")``,
        ``can.Printer()``, ``can.BufferedReader()``) or a callable taking a message. With
        ``error_frames`` it also gets error frames, encoded as SocketCAN does
        (``is_error_frame``, class bits in the id, TEC/REC of the transmitter in bytes 6 and 7).
        Frames sent by the nodes named in ``exclude_senders`` are left out (a bridge does not echo
        back what it injected). Timestamps are clock time plus :attr:`epoch_s`.
        Returns a function that removes the listener.
        """
        fn: Callable[[can.Message], None]
        on_message = getattr(listener, "on_message_received", None)
        if callable(on_message):
            fn = on_message
        elif callable(listener):
            fn = listener
        else:
            raise TypeError(f"{listener!r} is neither a can.Listener nor a callable")
        excluded = frozenset(exclude_senders)
        channel = self.name

        def observer(event: BusEvent) -> None:
            if event.error is not None and not error_frames:
                return
            if excluded and excluded.intersection(event.senders):
                return
            fn(event.to_message(self.epoch_s, channel))

        return self.on_event(observer)

    def _emit(self, attempt: _Attempt, now_ns: int) -> None:
        conf = attempt.senders[0].controller.confinement
        event = BusEvent(
            now_ns,
            attempt.frame,
            tuple(n.name for n in attempt.senders),
            attempt.kind,
            min(conf.tec, 255),
            min(conf.rec, 255),
        )
        for observer in tuple(self._observers):
            observer(event)

    def __repr__(self) -> str:
        return (
            f"<CanMedium {self.name} {self.bitrate} bit/s, {len(self._nodes)} nodes, "
            f"{self.stats.frames} frames>"
        )


@dataclass(frozen=True, slots=True)
class BusEvent:
    """A frame (``error`` None) or an error frame that occupied the shared wire.

    ``time_ns``: end of the frame (EOF) or of the error frame; ``senders``: the transmitting
    node(s); ``tec``/``rec``: the first sender's counters afterwards.
    """

    time_ns: int
    frame: CanFrame
    senders: tuple[str, ...]
    error: ErrorKind | None
    tec: int
    rec: int

    def to_message(self, epoch_s: float = 0.0, channel: str | None = None) -> can.Message:
        """As a python-can message: the frame, or a SocketCAN-style error frame."""
        ts = epoch_s + self.time_ns / 1e9
        if self.error is None:
            return self.frame.to_message(timestamp=ts, channel=channel)
        return _error_message(self.error, self.tec, self.rec, ts, channel)


def _error_message(
    kind: ErrorKind, tec: int, rec: int, timestamp: float, channel: str | None
) -> can.Message:
    import can

    data = bytearray(8)
    ident = CAN_ERR_BUSERROR | CAN_ERR_CNT
    if kind is ErrorKind.ACK:
        ident |= CAN_ERR_ACK
        data[3] = CAN_ERR_PROT_LOC_ACK
    else:
        ident |= CAN_ERR_PROT
        if kind is ErrorKind.CRC:
            data[2] = CAN_ERR_PROT_FORM
            data[3] = CAN_ERR_PROT_LOC_CRC_SEQ
        elif kind is ErrorKind.BIT:
            data[2] = CAN_ERR_PROT_BIT
        else:
            data[2] = CAN_ERR_PROT_STUFF
    data[6] = tec
    data[7] = rec
    return can.Message(
        timestamp=timestamp,
        arbitration_id=ident,
        is_error_frame=True,
        is_extended_id=False,
        dlc=8,
        data=bytes(data),
        channel=channel,
        check=False,
    )
