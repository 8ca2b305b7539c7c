"""The emulated hand the plugin starts when no ``--hand-url`` is given.

For the plugin a ``dorahand-sim`` child process in real time
(:class:`firmware_sim.sim_remote.RemoteHand`), served over TCP on 127.0.0.1 (a free port) and
over a pty, so the tests reach it through
:mod:`host_sdk` exactly as they reach a real hand, and nothing in the test process (pytest, the
SDK's threads) can take the emulator's 1 kHz; its fault-injection API comes over the child's
loopback control channel (:mod:`firmware_sim.sim_control`) behind proxies with the in-process
API. ``EmulatedHand.start(...)`` without ``process=True`` runs an in-process real-time
:class:`firmware_sim.assembly.hand.VirtualHand` (what ``tools.soak`` uses, so that its memory
checks see the emulator's own allocations). The
plugin starts one per test process (session scope: the hand boots once) and brings it back to
its power-up state after every test that injected faults (:meth:`EmulatedHand.restore`). Only
the public API of the emulator is used: the fault injector (``hand.faults``) and the hand's own
methods.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any, TypeVar

from firmware_sim.assembly.hand import VirtualHand

__all__ = ["BOOT_TIMEOUT_S", "EmulatedHand", "EmulatorNotReady"]

log = logging.getLogger(__name__)

T = TypeVar("T")

BOOT_TIMEOUT_S = 10.0
"""How long the hand may take to have every finger operational after power-up or a restore, s
(detection, soft-start and boot take well under a second of hand time; the margin is for a
loaded CI machine)."""

RESET_ANGLE_DEG = 85.0
"""A finger joint left beyond this angle by a test is put back to 0° by :meth:`restore`, °."""

AMBIENT_C = 25.0
"""The motors' temperature after a restore, °C (the plant's ambient)."""


class EmulatorNotReady(RuntimeError):
    """The emulated hand did not reach its power-up state in time (the message says what)."""


class EmulatedHand:
    """A running emulated hand and the helpers the HIL fixtures need.

    :param hand: a started real-time :class:`VirtualHand` or a
        :class:`~firmware_sim.sim_remote.RemoteHand` (the same methods, in another process).
    """

    def __init__(self, hand: Any) -> None:
        self.hand = hand
        self.variant = hand.config.variant
        self.plugged = tuple(hand.config.plugged_slots)
        self.restores = 0
        self.started_timing: dict[str, float] = {}
        """The real-time counters once the hand was ready (a test's window starts there at the
        latest, so the boot's own late ticks are no test's)."""

    @classmethod
    def start(
        cls, variant: str = "3f", *, seed: int = 0, pty: bool = True, process: bool = False
    ) -> EmulatedHand:
        """Start a real-time hand of ``variant`` (in this process, or with ``process=True`` a
        ``dorahand-sim`` child process: what the plugin starts) and wait until every finger is
        operational."""
        hand: Any
        if process:
            from firmware_sim.sim_remote import RemoteHand

            hand = RemoteHand.spawn(variant, seed=seed, pty=pty)
        else:
            hand = VirtualHand.start(variant, realtime=True, seed=seed, tcp="127.0.0.1:0", pty=pty)
        emu = cls(hand)
        try:
            emu.ensure_ready()
            emu.started_timing = emu.timing(window=True)
        except BaseException:
            hand.stop()
            raise
        log.info("emulated %s hand at %s", variant.upper(), hand.urls)
        return emu

    def close(self) -> None:
        """Stop the hand (idempotent)."""
        self.hand.stop()

    # ---- where and what ----

    @property
    def url(self) -> str:
        """The TCP URL (``tcp://127.0.0.1:PORT``)."""
        return self.hand.urls["tcp"]

    @property
    def serial_url(self) -> str | None:
        """The pty's URL, if one is served."""
        return self.hand.urls.get("serial")

    @property
    def faults(self) -> Any:
        """The fault-injection API (:class:`firmware_sim.faults.FaultInjector`)."""
        return self.hand.faults

    def call(self, fn: Callable[[], T]) -> T:
        """Run ``fn`` on the hand's clock thread (for the parts of the API that do not marshal
        themselves, e.g. ``faults.can``)."""
        return self.hand.call(fn)

    def sessions(self) -> list[Any]:
        """The main board's host sessions (their decoders count what each host sent)."""
        if not self.in_process:
            return list(self.hand.sessions())
        return self.call(lambda: list(self.hand.firmware.sessions))

    # ---- state ----

    def ensure_ready(self, timeout_s: float = BOOT_TIMEOUT_S) -> None:
        """Wait until the hand runs and every power-up finger is operational.

        :raises EmulatorNotReady: the clock thread died or a finger did not come up in time.
        """
        deadline = time.monotonic() + timeout_s
        while True:
            err = self.hand.clock_error
            if err is not None:
                raise EmulatorNotReady(f"the emulated hand's clock stopped: {err!r}") from err
            up = set(self.hand.operational_slots())
            if up >= set(self.plugged):
                return
            if time.monotonic() > deadline:
                states = {s: self._slot_text(s) for s in self.plugged}
                raise EmulatorNotReady(f"fingers not operational after {timeout_s:g} s: {states}")
            time.sleep(0.02)

    @property
    def in_process(self) -> bool:
        """True for an in-process :class:`VirtualHand` (False: a child process)."""
        return isinstance(self.hand, VirtualHand)

    def timing(self, window: bool = False) -> dict[str, float]:
        """The emulator's real-time counters (``count``, ``late_ticks``, ``missed_ticks``,
        ``slipped_ms``, ``max_ms``; with ``window``, ``window_max_ms``: the largest
        lateness since the previous windowed call)."""
        if not self.in_process:
            return dict(self.hand.timing(window))
        stats = self.hand.clock.lateness
        out = {
            "count": stats.count,
            "late_ticks": stats.late_ticks,
            "missed_ticks": stats.missed_ticks,
            "slipped_ms": stats.slipped_ns / 1e6,
            "max_ms": stats.max * 1e3,
        }
        if window:
            out["window_max_ms"] = self.call(stats.take_window_max) * 1e3
        return out

    def _slot_text(self, slot: int) -> str:
        if not self.in_process:
            return str(self.hand.slot_state(slot).name)
        machine = self.hand.hotswap.machines[slot]
        reason = getattr(machine, "fault", None)
        return machine.state.name + (f" ({reason.value})" if reason is not None else "")

    def _zero_joints(self, slot: int) -> None:
        """Put a finger's joints back at 0° (the operator's hand; a test set-up step)."""
        plant = getattr(self.faults.finger(slot), "plant", None)
        if plant is not None:
            self.call(lambda: [plant.set_joint_angle(j, 0.0) for j in (0, 1)])

    def _power_cycle(self, slot: int) -> None:
        f = self.faults
        finger = f.finger(slot)
        if finger is not None:
            f.unplug(slot)
        self._wait_slot_empty(slot)
        f.plug(slot, finger)

    def restore(self) -> None:
        """Back to the power-up state: every power-up finger in its own slot, no outside torque
        or contact, motors at ambient, 24 V in, no host-link corruption; then wait until ready.

        CAN faults are cancelled by the tests that inject them (their handles); a node a test
        cut off the wire is put back here.
        """
        self.restores += 1
        f = self.faults
        f.clear_host_link()
        f.supply_voltage(self.hand.config.supply_v)
        slots = sorted(self.hand.main.connectors)
        for slot in slots:
            finger = f.finger(slot)
            if slot not in self.plugged and finger is not None:
                f.unplug(slot)
        for slot in self.plugged:
            if f.finger(slot) is None:
                f.plug(slot)
        for slot in (0, *self.plugged):
            for joint in (0, 1):
                f.external_torque(slot, joint, 0.0)
                f.motor_temperature(slot, joint, AMBIENT_C)
            if slot:
                for module in (0, 1):
                    f.contact_force(slot, module, 0.011, 0.0)
        f.palm_contact(0.0, 0.0, 0.0)
        for slot in self.plugged:  # a slot the main board gave up on: pull and re-seat
            if self.hand.slot_state(slot).name == "FAULT":
                log.info(
                    "slot %s in fault after the test: re-seating its finger", self._slot_text(slot)
                )
                self._power_cycle(slot)
        self.ensure_ready()
        for slot in self._slots_needing_reset():
            log.info("slot %d: faults or a joint off its range after the test: resetting it", slot)
            self._zero_joints(slot)
            self._power_cycle(slot)
        self.ensure_ready()

    def _slots_needing_reset(self) -> list[int]:
        """Finger slots whose state shows fault flags (latched faults, a bus-off node) or a joint
        beyond :data:`RESET_ANGLE_DEG`, as a host sees them."""
        from host_sdk.hand import Hand

        names = {"left": 1, "right": 2, "middle": 3}
        with Hand.connect(self.url, control="watch", client_name="hil-restore") as watcher:
            state = watcher.state(2.0)
            state = watcher.wait_for(lambda s: s.seq > state.seq, 1.0)
            out = {names[f] for f, bits in state.faults.items() if bits and f in names}
            for joint in state.joints.values():
                finger = joint.spec.finger.label
                if finger in names and abs(joint.position_deg) > RESET_ANGLE_DEG:
                    out.add(names[finger])
            return sorted(out)

    def _wait_slot_empty(self, slot: int, timeout_s: float = 2.0) -> None:
        deadline = time.monotonic() + timeout_s
        while self.hand.slot_state(slot).name != "ABSENT" and time.monotonic() < deadline:
            time.sleep(0.01)
