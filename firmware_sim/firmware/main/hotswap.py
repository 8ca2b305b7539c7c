"""The main board's hot-swap manager: one explicit state machine per finger slot (seed 3.3.2).

The seed's sequence: a connected finger makes its slot's detection voltage appear; the main board
measures it, ramps the finger's supply up gradually, and only then starts communication; with no
finger the slot's power and communication are off. Each slot runs this life cycle::

            detection voltage seen                stable for DETECT_DEBOUNCE_S,
    ABSENT ───────────────────────► DETECTING ───in this slot's window──────► POWERING
      ▲  ▲                              │                                  (soft start:
      │  └──── voltage gone ────────────┘                                   EN high)
      │                                                                        │ PG high
      │                                          boot-up frame                 ▼
      │   (any state) detection lost         OPERATIONAL ◄────────────────── BOOTING
      └──────────────────────────────────       │   ▲                     (CAN switch on)
             for UNPLUG_DEBOUNCE_S:             │   │ heartbeat again
             EN low, CAN switch off             ▼   │
                                               SILENT  (no heartbeat for the timeout: reported)

    FAULT: from DETECTING (a stable voltage outside the slot's window), POWERING (no power good in
    time, or the switch's over-current pin), BOOTING (no boot-up frame in time), OPERATIONAL/SILENT
    (over-current). Power and CAN switch are off; the slot stays in FAULT until the finger is
    unplugged or :meth:`HotSwapManager.retry` is called (the host's reset command).

Every transition is checked against :data:`ALLOWED` (a guard, in the labgrid manner: an illegal
transition raises :class:`IllegalTransition`, a firmware bug, never silently ignored) and reported
to the listeners as a :class:`SlotEvent`; the main board turns those into host-link events.

The manager is firmware: it sees the hardware only through :class:`SlotHardware` (the ADC code of
the detection input, the switch's EN / PG / FLT pins and the slot's CAN bus switch) and is driven by
the main board's tick (:meth:`HotSwapManager.tick`, 1 kHz).
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

from mypy_extensions import mypyc_attr

from firmware_sim.assembly.slots import OPEN_BELOW_V

log = logging.getLogger(__name__)

DETECT_DEBOUNCE_S = 0.050
"""How long the detection voltage must stay inside the slot's window before the supply is switched
on, in s. Assumption: not given; long against the pogo pins' bounce (a few ms) and short against a
person inserting a finger."""

UNPLUG_DEBOUNCE_S = 0.002
"""How long the detection voltage must stay below :data:`OPEN_THRESHOLD_V` before the slot is taken
as empty and cut off, in s. Assumption: short, so that a pulled finger's supply is cut within a
few ms (the pins leave together on removal, so there is no bounce to ride out)."""

OPEN_THRESHOLD_V = OPEN_BELOW_V
"""A detection reading below this is an open circuit (no finger), in V: the slot table's
:data:`~firmware_sim.assembly.slots.OPEN_BELOW_V`."""

POWER_GOOD_TIMEOUT_S = 0.050
"""How long after EN the switch must report power good, in s (5× the 10 ms soft-start ramp).
Assumption."""

BOOT_TIMEOUT_S = 0.500
"""How long after power good (and the CAN switch closing) the finger must send its boot-up frame,
in s. Assumption: a small MCU boots in tens of ms."""

HEARTBEAT_TIMEOUT_S = 0.100
"""An operational finger with no heartbeat (or any other frame) for this long is reported silent,
in s. Assumption: several heartbeat periods of the finger boards."""


class SlotState(enum.Enum):
    """Where a finger slot is in its life cycle."""

    ABSENT = "absent"
    DETECTING = "detecting"
    POWERING = "powering"
    BOOTING = "booting"
    OPERATIONAL = "operational"
    SILENT = "silent"
    FAULT = "fault"


S = SlotState
ALLOWED: Mapping[SlotState, frozenset[SlotState]] = {
    S.ABSENT: frozenset({S.DETECTING}),
    S.DETECTING: frozenset({S.ABSENT, S.POWERING, S.FAULT}),
    S.POWERING: frozenset({S.ABSENT, S.BOOTING, S.FAULT}),
    S.BOOTING: frozenset({S.ABSENT, S.OPERATIONAL, S.FAULT}),
    S.OPERATIONAL: frozenset({S.ABSENT, S.SILENT, S.FAULT}),
    S.SILENT: frozenset({S.ABSENT, S.OPERATIONAL, S.FAULT}),
    S.FAULT: frozenset({S.ABSENT}),
}
"""The legal transitions of :class:`SlotState` (the guard of :meth:`SlotMachine._go`)."""

POWERED_STATES = frozenset({S.POWERING, S.BOOTING, S.OPERATIONAL, S.SILENT})
"""States in which the slot's supply switch is enabled."""

PRESENT_STATES = frozenset({S.BOOTING, S.OPERATIONAL, S.SILENT})
"""States in which the slot's CAN switch is closed and the finger counts as present."""


@mypyc_attr(native_class=False)
class IllegalTransition(RuntimeError):
    """A slot was asked to move between states that :data:`ALLOWED` does not connect (a bug)."""


class FaultReason(enum.Enum):
    """Why a slot went to :attr:`SlotState.FAULT` (data for the host-link event)."""

    WRONG_DETECTION_VOLTAGE = "wrong_detection_voltage"
    NO_POWER_GOOD = "no_power_good"
    OVERCURRENT = "overcurrent"
    BOOT_TIMEOUT = "boot_timeout"
    WRONG_NODE = "wrong_node"


@dataclass(frozen=True)
class SlotEvent:
    """One transition of one slot.

    ``detection_v`` is the debounced reading that led to it (V); ``reason`` says why for FAULT and
    SILENT transitions; ``t`` is the clock time in s.
    """

    slot: int
    old: SlotState
    new: SlotState
    t: float
    detection_v: float
    reason: str = ""
    fault: FaultReason | None = None


class SlotHardware(Protocol):
    """What the main board firmware sees of one slot (ADC input and GPIO pins)."""

    def read_detection_v(self) -> float:
        """Sample the slot's detection ADC channel, converted to volts by the ADC driver."""
        ...

    def set_power_enable(self, on: bool) -> None:
        """Drive the soft-start switch's EN pin."""
        ...

    def power_good(self) -> bool:
        """Read the switch's PG pin."""
        ...

    def power_fault(self) -> bool:
        """Read the switch's FLT pin (over-current trip)."""
        ...

    def set_comm_enable(self, on: bool) -> None:
        """Drive the slot's CAN bus switch."""
        ...


VoltageLookup = Callable[[float], int | None]
"""``slot_for_voltage(v)``: the slot whose detection window contains ``v``, or None."""

Listener = Callable[[SlotEvent], None]


class SlotMachine:
    """The life cycle of one slot. Driven by :class:`HotSwapManager`; see the module docstring."""

    def __init__(
        self,
        slot: int,
        hw: SlotHardware,
        slot_for_voltage: VoltageLookup,
        emit: Listener,
        *,
        detect_debounce_s: float = DETECT_DEBOUNCE_S,
        unplug_debounce_s: float = UNPLUG_DEBOUNCE_S,
        power_good_timeout_s: float = POWER_GOOD_TIMEOUT_S,
        boot_timeout_s: float = BOOT_TIMEOUT_S,
        heartbeat_timeout_s: float = HEARTBEAT_TIMEOUT_S,
    ) -> None:
        self.slot = slot
        self._hw = hw
        self._lookup = slot_for_voltage
        self._emit = emit
        self.detect_debounce_s = detect_debounce_s
        self.unplug_debounce_s = unplug_debounce_s
        self.power_good_timeout_s = power_good_timeout_s
        self.boot_timeout_s = boot_timeout_s
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.state = S.ABSENT
        self.entered_at = 0.0
        """Clock time (s) at which the slot entered its present state."""
        self.detection_v = 0.0
        """The latest detection reading in V."""
        self.fault: FaultReason | None = None
        self._stable_since: float | None = None  # since when the reading is "closed" and steady
        self._open_since: float | None = None  # since when the reading is "open"
        self._last_heard: float = 0.0
        self._booted = False
        self.plug_count = 0
        """How often a finger was taken into service (BOOTING → OPERATIONAL) in this slot."""

    # ---- inputs from the CAN side ----

    def notify_boot(self, now: float) -> None:
        """The finger in this slot sent its boot-up frame."""
        self._booted = True
        self._last_heard = now

    def notify_heard(self, now: float) -> None:
        """Any frame (heartbeat, telemetry) arrived from the finger in this slot."""
        self._last_heard = now

    # ---- the machine ----

    def _go(self, new: SlotState, now: float, reason: str = "") -> None:
        old = self.state
        if new not in ALLOWED[old]:
            raise IllegalTransition(f"slot {self.slot}: {old.value} → {new.value} is not allowed")
        self.state = new
        self.entered_at = now
        # Outputs follow the state: power in POWERED_STATES, CAN only once the finger is present.
        self._hw.set_comm_enable(new in PRESENT_STATES)
        self._hw.set_power_enable(new in POWERED_STATES)
        log.info("slot %d: %s → %s %s", self.slot, old.value, new.value, reason)
        self._emit(
            SlotEvent(
                self.slot,
                old,
                new,
                now,
                self.detection_v,
                reason,
                self.fault if new is S.FAULT else None,
            )
        )

    def _to_fault(self, fault: FaultReason, now: float, reason: str) -> None:
        self.fault = fault
        self._go(S.FAULT, now, reason)

    def retry(self, now: float) -> None:
        """Leave FAULT (the host's reset): the slot starts over from ABSENT and re-detects."""
        if self.state is S.FAULT:
            self.fault = None
            self._stable_since = None
            self._go(S.ABSENT, now, "retry")

    def tick(self, now: float) -> None:
        """One sample of the detection input and one step of the machine."""
        v = self._hw.read_detection_v()
        self.detection_v = v
        is_open = v < OPEN_THRESHOLD_V
        if is_open:
            self._stable_since = None
            if self._open_since is None:
                self._open_since = now
        else:
            self._open_since = None
            if self._stable_since is None:
                self._stable_since = now

        state = self.state
        if state is S.ABSENT:
            if not is_open:
                self._go(S.DETECTING, now, f"{v:.3f} V")
            return

        # Removal, from any other state.
        if (
            is_open
            and self._open_since is not None
            and now - self._open_since >= self.unplug_debounce_s - 1e-9
        ):
            self.fault = None
            self._go(S.ABSENT, now, "detection voltage gone")
            return

        if state is S.DETECTING:
            self._tick_detecting(now, v)
        elif state is S.POWERING:
            if self._hw.power_fault():
                self._to_fault(FaultReason.OVERCURRENT, now, "supply switch over-current")
            elif self._hw.power_good():
                self._booted = False
                self._go(S.BOOTING, now, "power good")
            elif now - self.entered_at > self.power_good_timeout_s:
                self._to_fault(FaultReason.NO_POWER_GOOD, now, "no power good after soft start")
        elif state is S.BOOTING:
            if self._hw.power_fault():
                self._to_fault(FaultReason.OVERCURRENT, now, "supply switch over-current")
            elif self._booted:
                self.plug_count += 1
                self._go(S.OPERATIONAL, now, "boot-up frame")
            elif now - self.entered_at > self.boot_timeout_s:
                self._to_fault(FaultReason.BOOT_TIMEOUT, now, "no boot-up frame from the finger")
        elif state in (S.OPERATIONAL, S.SILENT):
            if self._hw.power_fault():
                self._to_fault(FaultReason.OVERCURRENT, now, "supply switch over-current")
            elif state is S.OPERATIONAL and now - self._last_heard > self.heartbeat_timeout_s:
                self._go(S.SILENT, now, f"no frame for {now - self._last_heard:.3f} s")
            elif state is S.SILENT and now - self._last_heard <= self.heartbeat_timeout_s:
                self._go(S.OPERATIONAL, now, "heard again")

    def _tick_detecting(self, now: float, v: float) -> None:
        if self._stable_since is None:  # a bounce opened the circuit: wait (unplug rule applies)
            return
        if now - self._stable_since < self.detect_debounce_s - 1e-9:
            return
        owner = self._lookup(v)
        if owner == self.slot:
            self._go(S.POWERING, now, f"{v:.3f} V stable for {self.detect_debounce_s * 1e3:.0f} ms")
        else:
            where = "no slot" if owner is None else f"slot {owner}"
            self._to_fault(
                FaultReason.WRONG_DETECTION_VOLTAGE,
                now,
                f"{v:.3f} V belongs to {where}, not slot {self.slot}",
            )

    def wrong_node(self, now: float, reason: str) -> None:
        """The CAN side saw a boot-up from a node id that does not belong to this slot."""
        if self.state in PRESENT_STATES:
            self._to_fault(FaultReason.WRONG_NODE, now, reason)

    @property
    def present(self) -> bool:
        """True while a finger is in service or being brought up (BOOTING, OPERATIONAL, SILENT)."""
        return self.state in PRESENT_STATES

    def __repr__(self) -> str:
        return f"<SlotMachine {self.slot} {self.state.value}>"


class HotSwapManager:
    """All slots' machines, ticked together by the main board (seed 3.3.2).

    :param slots: slot number → its hardware.
    :param slot_for_voltage: the detection-window lookup of :mod:`firmware_sim.assembly.slots`.
    :param timing: keyword overrides of :class:`SlotMachine`'s timing parameters.
    """

    def __init__(
        self,
        slots: Mapping[int, SlotHardware],
        slot_for_voltage: VoltageLookup,
        **timing: float,
    ) -> None:
        self._listeners: list[Listener] = []
        self.events: list[SlotEvent] = []
        """Every event so far, oldest first (bounded to the last :attr:`EVENT_HISTORY`)."""
        self.machines: dict[int, SlotMachine] = {
            n: SlotMachine(n, hw, slot_for_voltage, self._emit, **timing)
            for n, hw in sorted(slots.items())
        }
        for hw in slots.values():
            hw.set_comm_enable(False)
            hw.set_power_enable(False)

    EVENT_HISTORY = 1000

    def add_listener(self, listener: Listener) -> None:
        """Call ``listener(event)`` on every slot transition."""
        self._listeners.append(listener)

    def _emit(self, event: SlotEvent) -> None:
        self.events.append(event)
        if len(self.events) > self.EVENT_HISTORY:
            del self.events[: len(self.events) - self.EVENT_HISTORY]
        for listener in self._listeners:
            listener(event)

    def tick(self, now: float) -> None:
        """Sample every slot and step its machine (call at the main board's 1 kHz)."""
        for machine in self.machines.values():
            machine.tick(now)

    def state(self, slot: int) -> SlotState:
        """The slot's present state.

        :raises KeyError: for a slot the hand does not have.
        """
        return self.machines[slot].state

    def present_slots(self) -> list[int]:
        """Slots whose finger is in service or being brought up."""
        return [n for n, m in self.machines.items() if m.present]

    def operational_slots(self) -> list[int]:
        """Slots whose finger is OPERATIONAL."""
        return [n for n, m in self.machines.items() if m.state is S.OPERATIONAL]
