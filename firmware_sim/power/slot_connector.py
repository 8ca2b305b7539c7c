"""A finger slot on the palm: pogo-pin connector, detection circuit and the finger's supply.

The detection circuit (seed 3.3.2: "when a finger is connected, the detection voltage can be
measured at the finger position ... when not connected, the circuit remains open. Different
detection voltages are enabled for each finger position"). The seed gives no circuit or values;
the model is a divider that only a finger closes::

    3.3 V ref ──R_top(slot)──► pogo pin A ═╗
                                            ║  a loop-back link inside every finger (identical)
    ADC input ◄─────────────── pogo pin B ═╝
        └──R_bottom── GND

With no finger the ADC input is pulled to 0 V through ``R_bottom`` (the circuit is open); with a
finger it reads ``3.3 V · R_bottom / (R_top(slot) + R_bottom)``, a value that belongs to the slot,
not the finger: any finger plugged into slot *n* presents slot *n*'s voltage, which is how the
main board (and the finger itself) knows the position. The per-slot nominal voltages live in
:mod:`firmware_sim.assembly.slots`; this model takes the slot's value as a parameter.

Insertion bounces: for :data:`CONTACT_BOUNCE_S` after a plug the pins make and break contact at
random (seeded) intervals; the main board's debouncing has to ride that out. Removal is clean (the
pins leave together).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from mypy_extensions import mypyc_attr

from firmware_sim.power.soft_start import SlotPowerSwitch
from firmware_sim.runtime.clock import Clock

CONTACT_BOUNCE_S = 0.005
"""How long pogo pins chatter after insertion, in s. Assumption: spring-loaded contacts settle
within a few ms; 5 ms is a pessimistic figure for a hand-inserted module."""

BOUNCE_INTERVAL_S = (0.0002, 0.0012)
"""Range of the random intervals between make/break edges while bouncing, in s. Assumption."""


@dataclass(frozen=True)
class _Edge:
    t: float
    closed: bool


class SlotConnector:
    """One finger position: what is plugged in, what its detection pin reads, what it is fed.

    :param slot: the slot number (as in :mod:`firmware_sim.assembly.slots`).
    :param detection_v: the slot's nominal detection voltage in V (what a connected finger makes the
        divider read).
    :param switch: the slot's soft-start supply switch on the main board.
    :param clock: time source.
    :param rng: random source for the contact bounce (use ``clock.child_rng(f"slot{n}")``).
    """

    def __init__(
        self,
        slot: int,
        detection_v: float,
        switch: SlotPowerSwitch,
        clock: Clock,
        rng: np.random.Generator,
        *,
        bounce_s: float = CONTACT_BOUNCE_S,
    ) -> None:
        self.slot = slot
        self.detection_v = detection_v
        self.switch = switch
        self._clock = clock
        self._rng = rng
        self.bounce_s = bounce_s
        self._module: object | None = None
        self._edges: list[_Edge] = []
        self._settled_at = 0.0
        self._on_change: list[Callable[[SlotConnector], None]] = []
        self.comm_enabled = False
        """The slot's CAN bus switch, driven by the main board: the finger's transceiver reaches
        the bus only while this is True (and it is powered)."""

    # ---- the mechanical side (fault injection / assembly) ----

    @property
    def module(self) -> object | None:
        """What is plugged in (a finger board object), or None."""
        return self._module

    @property
    def occupied(self) -> bool:
        """True while something is mechanically in the slot (even while its pins still bounce)."""
        return self._module is not None

    def plug(self, module: object) -> None:
        """Insert ``module`` at ``clock.now``; its pins bounce for :attr:`bounce_s`.

        :raises SlotOccupied: when the slot already holds a module.
        """
        if self._module is not None:
            raise SlotOccupied(f"slot {self.slot} already holds {self._module!r}; unplug it first")
        self._module = module
        now = self._clock.now
        edges: list[_Edge] = []
        t = now
        closed = True
        lo, hi = BOUNCE_INTERVAL_S
        while self.bounce_s > 0 and t < now + self.bounce_s:
            edges.append(_Edge(t, closed))
            t += float(self._rng.uniform(lo, hi))
            closed = not closed
        edges.append(_Edge(max(t, now), True))
        self._edges = edges
        self._settled_at = edges[-1].t
        self._notify()

    def unplug(self) -> object | None:
        """Pull the module out at ``clock.now`` and return it (None if the slot was empty)."""
        module, self._module = self._module, None
        self._edges = []
        if module is not None:
            self._notify()
        return module

    def on_change(self, callback: Callable[[SlotConnector], None]) -> None:
        """Call ``callback(self)`` after every plug and unplug (used by the assembly)."""
        self._on_change.append(callback)

    def _notify(self) -> None:
        for cb in self._on_change:
            cb(self)

    # ---- the electrical side ----

    @property
    def contact(self) -> bool:
        """True while the pins touch (False when empty and during the open phases of a bounce)."""
        if self._module is None:
            return False
        now = self._clock.now
        if now >= self._settled_at:
            return True
        state = False
        for edge in self._edges:
            if edge.t > now:
                break
            state = edge.closed
        return state

    @property
    def detection_voltage(self) -> float:
        """The analog voltage in V at the main board's detection ADC input (0.0 when open)."""
        return self.detection_v if self.contact else 0.0

    @property
    def supply_voltage(self) -> float:
        """The supply in V the plugged module sees on its power pins."""
        return self.switch.output_voltage if self.contact else 0.0

    @property
    def bus_connected(self) -> bool:
        """True while the module's CAN lines reach the bus (contact, power good, switch closed)."""
        return self.contact and self.comm_enabled and self.switch.power_good

    def __repr__(self) -> str:
        what = "empty" if self._module is None else f"holds {self._module!r}"
        return f"<SlotConnector {self.slot} {what}, {self.detection_voltage:.3f} V>"


@mypyc_attr(native_class=False)
class SlotOccupied(RuntimeError):
    """A module was plugged into a slot that already holds one."""
