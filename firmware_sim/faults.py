"""Fault injection into a running virtual hand: everything a HIL test does to real hardware.

``hand.faults`` (a :class:`FaultInjector`) is the one public way in. Every fault goes where it
would on the bench — the slot connector, the plant, the CAN wire, the host link — never into a
board's firmware::

    finger = hand.faults.unplug(2)            # pull the finger out of slot 2 (returns it)
    hand.faults.plug(3, finger)               # … and push it into slot 3 (if it is empty)
    hand.faults.plug(2)                       # a fresh finger into slot 2
    hand.faults.external_torque(1, 0, 0.8)    # 0.8 N·m on slot 1's joint 0
    hand.faults.contact_force(3, 1, 0.010, 5.0)     # 5 N at 10 mm on slot 3's distal module
    hand.faults.palm_contact(0.005, -0.004, 12.0)   # 12 N on the palm module at (y, z)
    hand.faults.motor_temperature(1, 1, 85.0)
    hand.faults.place_object("cylinder", diameter_mm=62)   # the seed's 62 mm cylinder in the hand
    hand.faults.remove_object()
    hand.faults.supply_voltage(17.0)          # brown-out of the 24 V input
    hand.faults.can.corrupt(sender="slot1", count=20)  # the CAN medium's faults (bus)
    hand.faults.corrupt_host_link(bit_error_rate=1e-3)
    hand.faults.disconnect_host("tcp")        # cut every TCP client (or "pty": a USB unplug)

On a real-time hand each call runs on the hand's clock thread (and waits for it), so a test thread
never races the simulation.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from firmware_sim.hostlink import Connection, PtyServer
from firmware_sim.plant.grasp_object import (
    DEFAULT_HEIGHT_M,
    OBJECT_DAMPING_N_S_PER_M,
    OBJECT_STIFFNESS_N_PER_M,
    Cylinder,
    CylinderContact,
)

if TYPE_CHECKING:
    from firmware_sim.assembly.finger_board import FingerBoard
    from firmware_sim.assembly.hand import FingerPlug, VirtualHand
    from firmware_sim.bus.medium import BusFaults
    from firmware_sim.power import SlotConnector

log = logging.getLogger(__name__)


class FaultError(ValueError):
    """A fault that cannot be applied as asked (the message says why)."""


class ByteCorruptor:
    """Corrupts a byte stream: random bit flips and dropped bytes, for a while or until removed.

    :param rng: random source.
    :param bit_error_rate: probability of each bit being flipped.
    :param drop_rate: probability of each byte being lost.
    :param until_s: clock time after which it passes bytes untouched (None: until removed).
    :param now: the clock's time source.
    """

    def __init__(
        self,
        rng: np.random.Generator,
        *,
        bit_error_rate: float,
        drop_rate: float,
        until_s: float | None,
        now: Callable[[], float],
    ) -> None:
        if not (0.0 <= bit_error_rate <= 1.0 and 0.0 <= drop_rate <= 1.0):
            raise FaultError("bit_error_rate and drop_rate are probabilities (0…1)")
        self._rng = rng
        self.bit_error_rate = bit_error_rate
        self.drop_rate = drop_rate
        self.until_s = until_s
        self._now = now
        self.bits_flipped = 0
        self.bytes_dropped = 0

    def __call__(self, data: bytes) -> bytes:
        if self.until_s is not None and self._now() > self.until_s:
            return data
        arr = np.frombuffer(data, dtype=np.uint8).copy()
        if self.bit_error_rate > 0:
            flips = self._rng.random((arr.size, 8)) < self.bit_error_rate
            if flips.any():
                masks = np.packbits(flips, axis=1).reshape(-1)
                arr ^= masks
                self.bits_flipped += int(flips.sum())
        if self.drop_rate > 0:
            keep = self._rng.random(arr.size) >= self.drop_rate
            self.bytes_dropped += int(arr.size - keep.sum())
            arr = arr[keep]
        return arr.tobytes()


class FaultInjector:
    """The fault-injection API of one :class:`~firmware_sim.assembly.hand.VirtualHand`."""

    def __init__(self, hand: VirtualHand) -> None:
        self._hand = hand
        self._rng = hand.clock.child_rng("faults")
        self.spare: list[FingerBoard] = []
        """Fingers pulled out and not plugged in again (the last one is reused by ``plug``)."""
        self._fingers: dict[int, FingerBoard] = {}
        self._corruptors: list[tuple[Connection, str]] = []
        self._made = 0
        self._plugs: dict[int, FingerPlug] = {}
        self._object: Cylinder | None = None
        self._object_contacts: dict[int, CylinderContact] = {}

    def _plug_of(self, finger: FingerBoard) -> FingerPlug:
        plug = self._plugs.get(id(finger))
        if plug is None:
            raise FaultError(
                f"{finger!r} was not made by this hand's fault API (use hand.faults.new_finger())"
            )
        return plug

    # ---- slots and fingers ----

    def _connector(self, slot: int) -> SlotConnector:
        connectors = self._hand.main.connectors
        if slot not in connectors:
            raise FaultError(
                f"the {self._hand.config.variant} hand has no finger slot {slot} "
                f"(slots {sorted(connectors)})"
            )
        return connectors[slot]

    def finger(self, slot: int) -> FingerBoard | None:
        """The finger board plugged into ``slot`` (None if empty)."""
        return self._fingers.get(slot)

    def new_finger(self) -> FingerBoard:
        """A fresh finger module (not plugged in), seeded from the hand's seed."""
        from firmware_sim.assembly.finger_board import FingerBoard
        from firmware_sim.assembly.hand import FingerPlug

        self._made += 1
        hand = self._hand
        seed = int(hand.clock.child_rng(f"finger{self._made}").integers(1 << 31))
        plug = FingerPlug()
        finger = FingerBoard(
            hand.clock,
            None,
            slot_voltage=plug.detection,
            supply=plug.supply,
            trigger=hand.main.trigger_line,
            seed=seed,
            name=f"finger{self._made}",
            bitrate=hand.medium.bitrate,
        )
        self._plugs[id(finger)] = plug
        return finger

    def _plug_initial(self) -> None:
        for slot in self._hand.config.plugged_slots:
            self._plug(slot, self.new_finger())

    def plug(self, slot: int, finger: FingerBoard | None = None) -> FingerBoard:
        """Push a finger into ``slot``: ``finger`` (e.g. one pulled from another slot), else the
        last one unplugged, else a new one. Returns it.

        :raises FaultError: for a slot the variant lacks, or one already holding a finger.
        """
        return self._hand.call(lambda: self._plug(slot, finger))

    def _plug(self, slot: int, finger: FingerBoard | None) -> FingerBoard:
        connector = self._connector(slot)
        if connector.occupied:
            raise FaultError(f"slot {slot} already holds a finger; unplug it first")
        if finger is None:
            finger = self.spare.pop() if self.spare else self.new_finger()
        elif finger in self._fingers.values():
            raise FaultError(f"{finger!r} is plugged into another slot; unplug it first")
        if finger in self.spare:
            self.spare.remove(finger)
        self._fingers[slot] = finger
        self._hand.main.wiring[slot].insert(finger, self._plug_of(finger))
        self._attach_object(finger)
        log.info("finger %s plugged into slot %d", finger, slot)
        return finger

    def unplug(self, slot: int) -> FingerBoard:
        """Pull the finger out of ``slot`` and return it (for :meth:`plug` elsewhere).

        :raises FaultError: for an empty slot.
        """
        return self._hand.call(lambda: self._unplug(slot))

    def _unplug(self, slot: int) -> FingerBoard:
        self._connector(slot)
        finger = self._fingers.pop(slot, None)
        if finger is None:
            raise FaultError(f"slot {slot} is empty")
        self._hand.main.wiring[slot].remove(self._plug_of(finger))
        self._detach_object(finger)
        self.spare.append(finger)
        log.info("finger %s pulled out of slot %d", finger, slot)
        return finger

    # ---- the plant ----

    def _plugged(self, slot: int) -> FingerBoard:
        self._connector(slot)
        finger = self._fingers.get(slot)
        if finger is None:
            raise FaultError(f"slot {slot} is empty")
        return finger

    def external_torque(self, slot: int, joint: int, nm: float) -> None:
        """Hold an outside torque (N·m, + = flexion) on a joint until changed (0 removes it).

        ``slot`` 0 is the palm (joint 0 left base, 1 right base).
        """

        def run() -> None:
            if slot == 0:
                self._hand.main.pico.plant.apply_external_torque(joint, nm)
            else:
                self._plugged(slot).plant.apply_external_torque(joint, nm)

        self._hand.call(run)

    def contact_force(self, slot: int, module: int, position_m: float, force_n: float) -> None:
        """Press ``force_n`` N on a finger's knuckle module (0 proximal, 1 distal) at
        ``position_m`` from its first strut; 0 N removes it."""
        self._hand.call(
            lambda: self._plugged(slot).plant.apply_contact(module, position_m, force_n)
        )

    def palm_contact(self, y_m: float, z_m: float, force_n: float) -> None:
        """Press ``force_n`` N on the palm module at (y, z) m (eq. 3.4's frame); 0 N removes it."""
        self._hand.call(lambda: self._hand.main.pico.plant.apply_contact(y_m, z_m, force_n))

    # ---- an object in the hand ----

    OBJECT_KINDS = ("cylinder",)
    """What :meth:`place_object` can place."""

    MAX_PLACEMENT_PENETRATION_M = 0.001
    """:meth:`place_object` refuses an object that a finger already reaches into by more (m)."""

    def place_object(
        self,
        kind: str = "cylinder",
        *,
        diameter_mm: float = 62.0,
        height_mm: float = DEFAULT_HEIGHT_M * 1e3,
        stiffness_n_per_m: float = OBJECT_STIFFNESS_N_PER_M,
        damping_n_s_per_m: float = OBJECT_DAMPING_N_S_PER_M,
    ) -> Cylinder:
        """Hold a rigid object between the fingers (replacing any earlier one): closing fingers
        press on it with their knuckle plates, the films measure it, the joints stop at it
        (:mod:`firmware_sim.plant.grasp_object`). ``height_mm``: its axis above the joint-0
        axes. Fingers plugged in later touch it too; a finger pulled out leaves it.

        :raises FaultError: for an unknown kind, a size that does not fit between the fingers,
            or a finger that is where the object would be (open the hand first).
        """
        if kind not in self.OBJECT_KINDS:
            raise FaultError(f"unknown object kind {kind!r}; kinds: {', '.join(self.OBJECT_KINDS)}")
        try:
            cylinder = Cylinder(
                diameter_m=diameter_mm / 1e3,
                height_m=height_mm / 1e3,
                stiffness_n_per_m=stiffness_n_per_m,
                damping_n_s_per_m=damping_n_s_per_m,
            )
        except ValueError as exc:
            raise FaultError(f"cannot place the {kind}: {exc}") from None

        def run() -> Cylinder:
            for slot, finger in sorted(self._fingers.items()):
                q0, q1 = (j.angle_rad for j in finger.plant.joints)
                for module in (0, 1):
                    depth = cylinder.penetration(finger.plant, module, q0, q1)[0]
                    if depth > self.MAX_PLACEMENT_PENETRATION_M:
                        raise FaultError(
                            f"the finger in slot {slot} is where the {kind} would be "
                            f"({depth * 1e3:.1f} mm inside it); open the hand first"
                        )
            self._remove_object()
            self._object = cylinder
            for finger in self._fingers.values():
                self._attach_object(finger)
            log.info("%s of %.1f mm placed in the hand", kind, diameter_mm)
            return cylinder

        return self._hand.call(run)

    def remove_object(self) -> None:
        """Take the object out of the hand (no error if there is none)."""
        self._hand.call(self._remove_object)

    @property
    def object(self) -> Cylinder | None:
        """The object in the hand, if any."""
        return self._object

    def _remove_object(self) -> None:
        for finger in list(self._fingers.values()):
            self._detach_object(finger)
        self._object = None

    def _attach_object(self, finger: FingerBoard) -> None:
        if self._object is not None and id(finger) not in self._object_contacts:
            source = CylinderContact(self._object)
            self._object_contacts[id(finger)] = source
            finger.plant.add_contact_source(source)

    def _detach_object(self, finger: FingerBoard) -> None:
        source = self._object_contacts.pop(id(finger), None)
        if source is not None:
            finger.plant.remove_contact_source(source)

    def motor_temperature(self, slot: int, joint: int, celsius: float) -> None:
        """Set a motor winding's temperature now (it then follows its thermal model)."""
        if not math.isfinite(celsius):
            raise FaultError(f"temperature must be finite, got {celsius!r}")

        def run() -> None:
            plant: Any = self._hand.main.pico.plant if slot == 0 else self._plugged(slot).plant
            plant.joints[joint].thermal.temperature_c = celsius

        self._hand.call(run)

    def supply_voltage(self, volts: float) -> None:
        """Change the hand's 24 V input (a brown-out below 18 V shuts the rails down)."""
        self._hand.call(lambda: self._hand.main.power.set_input_voltage(volts))

    # ---- CAN ----

    @property
    def can(self) -> BusFaults:
        """The CAN medium's fault injection (drop / corrupt frames, disconnect a node, babble,
        stuck-dominant wire): see :class:`firmware_sim.bus.medium.BusFaults`."""
        return self._hand.medium.faults

    # ---- host link ----

    def _connections(self, transport: str) -> list[Connection]:
        if transport not in ("tcp", "pty", "all"):
            raise FaultError(f"transport must be 'tcp', 'pty' or 'all', not {transport!r}")
        out: list[Connection] = []
        for server in (self._hand.tcp_server, self._hand.pty_server):
            if server is not None and transport in ("all", server.transport):
                out.extend(server.connections)
        return out

    def corrupt_host_link(
        self,
        transport: str = "all",
        *,
        direction: str = "both",
        bit_error_rate: float = 1e-3,
        drop_rate: float = 0.0,
        duration_s: float | None = None,
    ) -> ByteCorruptor:
        """Corrupt the bytes of the open host connections (``direction``: ``"to_host"``,
        ``"to_hand"`` or ``"both"``) for ``duration_s`` (None: until :meth:`clear_host_link`).

        :returns: the corruptor (its counters tell how much it did).
        """
        if direction not in ("to_host", "to_hand", "both"):
            raise FaultError("direction must be 'to_host', 'to_hand' or 'both'")

        def run() -> ByteCorruptor:
            clock = self._hand.clock
            until = None if duration_s is None else clock.now + duration_s
            corruptor = ByteCorruptor(
                self._rng,
                bit_error_rate=bit_error_rate,
                drop_rate=drop_rate,
                until_s=until,
                now=lambda: clock.now,
            )
            for conn in self._connections(transport):
                if direction in ("to_host", "both"):
                    conn.tx_filter = corruptor
                if direction in ("to_hand", "both"):
                    conn.rx_filter = corruptor
                self._corruptors.append((conn, direction))
            return corruptor

        return self._hand.call(run)

    def clear_host_link(self) -> None:
        """Stop every host-link corruption."""

        def run() -> None:
            for conn, _direction in self._corruptors:
                conn.tx_filter = None
                conn.rx_filter = None
            self._corruptors.clear()

        self._hand.call(run)

    def disconnect_host(self, transport: str = "tcp") -> int:
        """Cut the host link: close every TCP connection (the hand keeps listening), or for
        ``"pty"`` unplug the emulated USB device: the pty closes and a new one (new slave path,
        the stable link re-pointed) appears, as a re-enumerated CDC device does.

        :returns: how many connections were cut.
        """

        def run() -> int:
            hand = self._hand
            count = 0
            if transport in ("tcp", "all") and hand.tcp_server is not None:
                for conn in hand.tcp_server.connections:
                    conn.request_close()
                    count += 1
                hand.tcp_server.poll()
            if transport in ("pty", "all") and hand.pty_server is not None:
                old = hand.pty_server
                count += len(old.connections)
                old.close()
                hand.pty_server = PtyServer(
                    hand.main.firmware.new_session, hand.clock, link=old.link
                )
                hand.pty_server.start()
            if transport not in ("tcp", "pty", "all"):
                raise FaultError(f"transport must be 'tcp', 'pty' or 'all', not {transport!r}")
            return count

        return self._hand.call(run)

    def _close(self) -> None:
        for finger in list(self._fingers.values()) + self.spare:
            close = getattr(finger, "close", None)
            if callable(close):
                close()
