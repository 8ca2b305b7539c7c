"""The main board as CAN master: SYNC / trigger, telemetry collection, commands, supervision.

Everything goes through the main board's own MCP2515 (reached through :class:`CanPort`, the
firmware's driver interface) and the frame layouts of :mod:`protocol.can`:

* **SYNC** at :attr:`CanMaster.sync_rate_hz` (default 100 Hz, the fingers' default
  ``comm.telemetry_rate_hz``): every node answers with one telemetry set, sampled on the
  hardware trigger line (seed 3.3.3) that the main board drives at 1 kHz beside it;
* **telemetry** from every node lands in its
  :class:`~firmware_sim.firmware.main.node_image.FingerImage`;
* **commands** (COMMAND, LIMITS, STOP, PARAM_REQUEST) wait in a software queue ordered like the bus
  (lower id first) and go to the controller's three TX buffers as they free up, so a burst of
  commands never overruns the chip;
* **supervision**: every frame from a node counts as a sign of life for the hot-swap manager
  (boot announcements separately); a node's FAULT frames and the main board's own error counters
  are watched, and each change of CAN error state and every bus-off is counted and reported.

Frames that do not decode (unknown id, bad length, a value out of range) are counted in
:attr:`CanMaster.bad_frames` and dropped: a bad frame never crashes the main board.
"""

from __future__ import annotations

import heapq
import itertools
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from firmware_sim.firmware.main.node_image import FingerImage
from firmware_sim.runtime import Clock, Task
from protocol import can
from protocol.can import MAIN_NODE, NodeState, ParamOp, ParamStatus, ParamType, StopAction
from protocol.can import JointMode as CanMode
from protocol.errors import ProtocolError
from protocol.host import CanErrorState

log = logging.getLogger(__name__)
TRACE = 5
"""Per-frame log level (below DEBUG, so a 100 Hz bus cannot flood the log)."""

SYNC_RATE_HZ = 100.0
"""SYNC rate: the fingers' default ``comm.telemetry_rate_hz`` (protocol.params)."""

MAIN_HEARTBEAT_PERIOD_S = 1.0
"""The main board's own HEARTBEAT period (the fingers' default ``comm.heartbeat_period_ms``)."""

PARAM_TIMEOUT_S = 0.2
"""How long the main board waits for a PARAM_RESPONSE before it gives up, in s. Assumption: a
node answers within a few ms; flash writes take longer."""

FIRMWARE_VERSION = (1, 0, 0)
"""The main board firmware's version (major, minor, patch)."""

TX_QUEUE_LIMIT = 256
"""Frames the software TX queue holds (about 0.3 s of the hand's traffic); beyond it the
lowest-priority frame is dropped and counted, so a bus that takes nothing (no bus, bus-off) never
makes the main board's memory grow."""

ALL_NODES_MASK = 0xFFFE
"""STOP.node_mask addressing every node (bit 0, the main board itself, is clear)."""


class CanPort(Protocol):
    """The main board firmware's view of its CAN controller driver."""

    def send(self, arbitration_id: int, data: bytes) -> bool:
        """Load a frame into a free TX buffer and request transmission; False if none is free."""
        ...

    def receive(self) -> list[tuple[int, bytes]]:
        """Every frame waiting in the RX buffers, oldest first (empties them)."""
        ...

    @property
    def tec(self) -> int:
        """Transmit error counter."""
        ...

    @property
    def rec(self) -> int:
        """Receive error counter."""
        ...

    @property
    def error_state(self) -> CanErrorState:
        """ISO 11898-1 fault-confinement state of the controller."""
        ...


@dataclass(frozen=True)
class ParamResult:
    """One PARAM_RESPONSE: what was asked, the outcome and the value (None unless OK)."""

    node: int
    op: ParamOp
    param_id: int
    status: ParamStatus
    value: float | None


ParamCallback = Callable[[list[ParamResult] | None], None]
"""Called with the responses (None on timeout)."""


@dataclass
class _PendingParam:
    node: int
    op: ParamOp
    param_id: int
    expected: int
    callback: ParamCallback
    partial: bool = False
    results: list[ParamResult] = field(default_factory=list)
    timer: Task | None = None


@dataclass(frozen=True)
class CanErrorEvent:
    """A CAN node's error state changed (node 0 is the main board)."""

    node: int
    state: CanErrorState
    tec: int
    rec: int


@dataclass
class CanCounters:
    """CAN statistics of the main board."""

    tx_frames: int = 0
    rx_frames: int = 0
    bad_frames: int = 0
    tx_queue_max: int = 0
    tx_dropped: int = 0
    """Frames dropped because the TX queue was full (the bus took nothing for a while)."""
    error_state_changes: int = 0
    bus_off_events: int = 0
    node_bus_off_events: dict[int, int] = field(default_factory=dict)


class CanMaster:
    """The main board's CAN application layer.

    :param clock: the board's clock.
    :param port: the MCP2515 driver.
    :param sync_rate_hz: SYNC rate.
    """

    def __init__(
        self,
        clock: Clock,
        port: CanPort,
        *,
        sync_rate_hz: float = SYNC_RATE_HZ,
    ) -> None:
        self._clock = clock
        self.port = port
        self.sync_rate_hz = sync_rate_hz
        self.images: dict[int, FingerImage] = {}
        self.counters = CanCounters()
        self._txq: list[tuple[int, int, bytes]] = []
        self._txseq = itertools.count()
        self._sync_seq = 0
        self._cmd_seq: dict[int, int] = {}
        self._pending: list[_PendingParam] = []
        self._own_state = CanErrorState.ERROR_ACTIVE
        self._node_state: dict[int, CanErrorState] = {}
        self.on_boot: list[Callable[[int, float], None]] = []
        """Called with (node, now) for a node's boot announcement (HEARTBEAT with boot set)."""
        self.on_heard: list[Callable[[int, float], None]] = []
        """Called with (node, now) for every frame a node sends."""
        self.on_fault: list[Callable[[int, int, int], None]] = []
        """Called with (node, faults, raised) for every FAULT frame."""
        self.on_status: list[Callable[[int], None]] = []
        """Called with (node) after a STATUS frame changed the image."""
        self.on_can_error: list[Callable[[CanErrorEvent], None]] = []
        """Called on every change of a node's (or the main board's) CAN error state."""
        self.accepting: Callable[[int], bool] = lambda node: True
        """Whether frames from ``node`` are taken (the main board ignores slots it has not
        brought up; set by the firmware)."""
        self._sync_task: Task | None = None
        self._hb_task: Task | None = None
        self._t0 = clock.now
        self._in_isr = False
        self._isr_again = False
        self.nodes_present: Callable[[], bool] = lambda: True
        """Whether any node is on the bus to talk to (set by the firmware): SYNC and the main
        board's heartbeat are not sent to an empty bus, where every frame would only count up
        the transmit error counter for want of an acknowledgement."""

    # ---- life cycle ----

    def start(self) -> None:
        """Start SYNC and the main board's heartbeat."""
        self._sync_task = self._clock.call_every(
            1.0 / self.sync_rate_hz, self._sync, name="main-can-sync", priority=-5
        )
        self._hb_task = self._clock.call_every(
            MAIN_HEARTBEAT_PERIOD_S, self._heartbeat, name="main-can-heartbeat"
        )
        self._heartbeat(boot=True)

    def stop(self) -> None:
        """Stop the periodic frames (the hand is shutting down)."""
        for task in (self._sync_task, self._hb_task):
            if task is not None:
                task.cancel()

    # ---- transmit ----

    def queue(self, name: str, signals: dict[str, float], node: int | None = None) -> None:
        """Encode a frame of the catalogue and queue it (bus priority order); sent on the tick.

        :raises protocol.errors.RangeError: for a signal outside the catalogue's range (a bug in
            the caller: host values are range-checked before they get here).
        """
        arb_id, data = can.encode(name, signals, node)
        heapq.heappush(self._txq, (arb_id, next(self._txseq), data))
        if len(self._txq) > TX_QUEUE_LIMIT:
            worst = max(self._txq)
            self._txq.remove(worst)
            heapq.heapify(self._txq)
            self.counters.tx_dropped += 1
        self.counters.tx_queue_max = max(self.counters.tx_queue_max, len(self._txq))
        self._flush_tx()

    def _flush_tx(self) -> None:
        while self._txq:
            arb_id, _, data = self._txq[0]
            if not self.port.send(arb_id, data):
                return
            heapq.heappop(self._txq)
            self.counters.tx_frames += 1
            log.log(TRACE, "CAN tx %03x %s", arb_id, data.hex())

    @property
    def tx_backlog(self) -> int:
        """Frames waiting for a free TX buffer."""
        return len(self._txq)

    def _sync(self) -> None:
        if not self.nodes_present():
            return
        self._sync_seq = (self._sync_seq + 1) & 0xFFFF
        t_us = round((self._clock.now - self._t0) * 1e6) & 0xFFFF_FFFF
        self.queue("SYNC", {"sequence": self._sync_seq, "time_us": t_us})

    def _heartbeat(self, boot: bool = False) -> None:
        if not self.nodes_present():
            return
        major, minor, patch = FIRMWARE_VERSION
        self.queue(
            "HEARTBEAT",
            {
                "firmware_major": major,
                "firmware_minor": minor,
                "firmware_patch": patch,
                "state": int(NodeState.OPERATIONAL),
                "config_state": 2,
                "boot": int(boot),
                "config_version": 1,
                "uptime": int(self._clock.now - self._t0) & 0xFFFF,
            },
            MAIN_NODE,
        )

    def command(
        self, node: int, mode: CanMode, j0: float | None = None, j1: float | None = None
    ) -> int:
        """Queue a COMMAND to ``node``: ``mode`` for the joints given (None: left alone).

        HOLD and OFF take no target values (pass 0.0 or None for the joints they apply to; use
        :meth:`command_joints`). :returns: the command's sequence number.
        """
        seq = (self._cmd_seq.get(node, 0) + 1) & 0xFF
        self._cmd_seq[node] = seq
        signals: dict[str, float] = {
            "mode": int(mode),
            "apply_j0": int(j0 is not None),
            "apply_j1": int(j1 is not None),
            "seq": seq,
        }
        prefix = {
            CanMode.POSITION: "target_angle",
            CanMode.CURRENT: "target_current",
            CanMode.VELOCITY: "target_velocity",
            CanMode.FORCE: "target_force",
        }.get(mode)
        if prefix is not None:
            signals[f"{prefix}_j0"] = 0.0 if j0 is None else j0
            signals[f"{prefix}_j1"] = 0.0 if j1 is None else j1
        self.queue("COMMAND", signals, node)
        return seq

    def command_joints(self, node: int, mode: CanMode, joints: tuple[int, ...]) -> int:
        """Queue a target-less COMMAND (HOLD or OFF) for the given joints of ``node``."""
        return self.command(node, mode, 0.0 if 0 in joints else None, 0.0 if 1 in joints else None)

    def limits(
        self,
        node: int,
        max_current_ma: tuple[float, float],
        max_speed_dps: tuple[float, float],
    ) -> None:
        """Queue a LIMITS frame (runtime current and speed limits of both joints)."""
        self.queue(
            "LIMITS",
            {
                "max_current_j0": max_current_ma[0],
                "max_current_j1": max_current_ma[1],
                "max_speed_j0": max_speed_dps[0],
                "max_speed_j1": max_speed_dps[1],
            },
            node,
        )

    def stop_nodes(self, action: StopAction, node_mask: int = ALL_NODES_MASK) -> None:
        """Queue a STOP broadcast (highest priority on the bus)."""
        self.queue("STOP", {"action": int(action), "node_mask": node_mask & 0xFFFF})

    def param_request(
        self,
        node: int,
        op: ParamOp,
        callback: ParamCallback,
        *,
        param_id: int = 0,
        value_type: ParamType = ParamType.UINT32,
        value: float = 0,
        expected: int = 1,
        timeout_s: float = PARAM_TIMEOUT_S,
        partial: bool = False,
    ) -> None:
        """Send a PARAM_REQUEST and call ``callback`` with the ``expected`` responses (or None).

        A response with a status other than OK ends the wait early. With ``partial``, a timeout
        hands over the responses that did arrive (possibly none) instead of None, so the caller
        can ask again for what is missing.
        """
        signals: dict[str, float] = {
            "op": int(op),
            "value_type": int(value_type),
            "param_id": param_id,
            {
                ParamType.UINT32: "value_u32",
                ParamType.INT32: "value_i32",
                ParamType.FLOAT32: "value_f32",
            }[value_type]: value,
        }
        pending = _PendingParam(node, op, param_id, expected, callback, partial)
        pending.timer = self._clock.call_later(
            timeout_s, lambda: self._param_timeout(pending), name="main-param-timeout"
        )
        self._pending.append(pending)
        self.queue("PARAM_REQUEST", signals, node)

    def _param_timeout(self, pending: _PendingParam) -> None:
        if pending in self._pending:
            self._pending.remove(pending)
            log.info(
                "node %d: %d of %d answers to PARAM_REQUEST %s",
                pending.node,
                len(pending.results),
                pending.expected,
                pending.op.name,
            )
            pending.callback(pending.results if pending.partial else None)

    def cancel_requests(self, node: int) -> None:
        """Fail every pending parameter request to ``node`` (it was unplugged)."""
        for pending in [p for p in self._pending if p.node == node]:
            self._pending.remove(pending)
            if pending.timer is not None:
                pending.timer.cancel()
            pending.callback(None)

    # ---- receive ----

    def on_interrupt(self) -> None:
        """The CAN controller's interrupt service routine (INT asserted): drain the RX buffers at
        once (the MCP2515 holds only two frames), book finished transmissions and refill the TX
        buffers. Safe against re-entry from the chip's INT line."""
        if self._in_isr:
            self._isr_again = True
            return
        self._in_isr = True
        try:
            while True:
                self._isr_again = False
                for arb_id, data in self.port.receive():
                    self._on_frame(arb_id, data)
                self._flush_tx()
                if not self._isr_again:
                    break
        finally:
            self._in_isr = False
        self._watch_error_state()

    def tick(self) -> None:
        """The 1 kHz housekeeping: anything the ISR left, TX backlog, the error state."""
        self.on_interrupt()

    def _watch_error_state(self) -> None:
        state = self.port.error_state
        if state != self._own_state:
            self._own_state = state
            self.counters.error_state_changes += 1
            if state is CanErrorState.BUS_OFF:
                self.counters.bus_off_events += 1
            log.warning("main board CAN controller: %s", state.name)
            self._emit_can_error(CanErrorEvent(MAIN_NODE, state, self.port.tec, self.port.rec))

    def _emit_can_error(self, event: CanErrorEvent) -> None:
        for cb in self.on_can_error:
            cb(event)

    def _on_frame(self, arb_id: int, data: bytes) -> None:
        self.counters.rx_frames += 1
        try:
            frame = can.decode(arb_id, data)
        except ProtocolError as exc:
            self.counters.bad_frames += 1
            log.debug("CAN rx %03x %s dropped: %s", arb_id, data.hex(), exc)
            return
        if log.isEnabledFor(TRACE):  # one frame per node every few ms: no call when off
            log.log(TRACE, "CAN rx %s node %s %s", frame.name, frame.node, frame.signals)
        node = frame.node
        if node is None or node == MAIN_NODE:
            return  # a broadcast (another master?) or our own id: nothing to take in
        if not self.accepting(node):
            return
        now = self._clock.now
        image = self.images.get(node)
        if image is None:
            image = self.images[node] = FingerImage(node)
        image.apply(frame.name, frame.signals, now)
        for heard in self.on_heard:
            heard(node, now)
        name = frame.name
        if name == "HEARTBEAT" and frame.signals.get("boot"):
            for booted in self.on_boot:
                booted(node, now)
        elif name == "FAULT":
            self._node_error_state(node, image.faults, image.tec, image.rec)
            for faulted in self.on_fault:
                faulted(node, image.faults, int(frame.signals["raised"]))
        elif name == "STATUS":
            for status in self.on_status:
                status(node)
        elif name == "PARAM_RESPONSE":
            self._param_response(node, frame.signals)

    def _node_error_state(self, node: int, faults: int, tec: int, rec: int) -> None:
        if faults & can.FaultFlag.CAN_BUS_OFF:
            state = CanErrorState.BUS_OFF
        elif faults & can.FaultFlag.CAN_ERROR_PASSIVE:
            state = CanErrorState.ERROR_PASSIVE
        elif faults & can.FaultFlag.CAN_ERROR_WARNING:
            state = CanErrorState.ERROR_WARNING
        else:
            state = CanErrorState.ERROR_ACTIVE
        old = self._node_state.get(node, CanErrorState.ERROR_ACTIVE)
        if state != old:
            self._node_state[node] = state
            self.counters.error_state_changes += 1
            if state is CanErrorState.BUS_OFF:
                bo = self.counters.node_bus_off_events
                bo[node] = bo.get(node, 0) + 1
            self._emit_can_error(CanErrorEvent(node, state, tec, rec))

    def _param_response(self, node: int, s: dict[str, float]) -> None:
        op = ParamOp(int(s["op"]))
        status = ParamStatus(int(s["status"]))
        pid = int(s["param_id"])
        value = None
        for key in ("value_u32", "value_i32", "value_f32"):
            if key in s:
                value = s[key]
        for pending in self._pending:
            if pending.node != node or pending.op != op:
                continue
            if pending.expected == 1 and pending.param_id and pending.param_id != pid:
                continue
            pending.results.append(
                ParamResult(node, op, pid, status, value if status is ParamStatus.OK else None)
            )
            if len(pending.results) >= pending.expected or status is not ParamStatus.OK:
                self._pending.remove(pending)
                if pending.timer is not None:
                    pending.timer.cancel()
                pending.callback(pending.results)
            return
        log.debug("node %d: unsolicited PARAM_RESPONSE %s %#06x", node, op.name, pid)

    def forget(self, node: int) -> None:
        """Drop a node's image and pending requests (its slot went absent)."""
        self.images.pop(node, None)
        self._node_state.pop(node, None)
        self.cancel_requests(node)

    def node_error_state(self, node: int) -> CanErrorState:
        """``node``'s CAN error state as its FAULT frames last reported it."""
        return self._node_state.get(node, CanErrorState.ERROR_ACTIVE)

    @property
    def own_error_state(self) -> CanErrorState:
        """The main board controller's error state as last seen."""
        return self._own_state
