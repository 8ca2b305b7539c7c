"""``python -m tools.soak --minutes N [--seed S]``: a long, seeded mix of everything at once.

Against an emulated hand in real time (the one the HIL plugin starts: a ``VirtualHand`` served
over TCP) and through :class:`host_sdk.Hand` like any script, it runs a seeded random mix of

* commands: position moves, current and velocity commands, stop, reset, grasps, queries, report
  rate changes;
* faults: hot swaps (out and back into the same slot, or into another empty one), overloads
  (an outside torque above the clutch's T_max), CAN errors (frames of a node corrupted until it is
  error-passive), host disconnections (the SDK reconnects);

and checks that

* no acknowledgement is lost: every request gets exactly one answer matched by its sequence
  number (no :class:`~host_sdk.errors.CommandTimeout`, no reply to an unknown sequence number);
* no exception escapes: every error is one the operation may meet (a finger being swapped is
  absent; a command during a disconnection finds the link down), and the emulator's clock never
  stops on an error;
* memory stays flat: the interpreter's live memory blocks (``sys.getallocatedblocks()``),
  sampled every :data:`BLOCK_SAMPLE_S` after the warm-up, grow by less than
  :data:`BLOCK_GROWTH_LIMIT` from the second quarter of the run to the last (medians of each
  window: growth, not the noise of one sample, nor bounded buffers filling early in the run);
  with ``--tracemalloc`` also the traced bytes (less than :data:`MEMORY_GROWTH_LIMIT_BYTES`),
  with the top allocation sites on failure. Why not tracemalloc by default: tracing every
  allocation of the process slows the real-time emulator in it about threefold, it then misses
  most of its 1 kHz ticks, and the faults it should survive turn into boot timeouts; a block
  count costs nothing and sees every leaked Python object.

What a soak may expect of a faulted finger: a finger whose joint is outside its angle window
(``POSITION_LIMIT``), latched in over-current or over-temperature, or not holding its joint at
all (stopped, released, in current mode) cannot show an overload: the plunger clutch slips only
when the drive holds the joint against the outside torque, and a joint that is not held is
simply back-driven. So before pushing, the overload fault commands the joint to hold a position
inside its window and waits until it holds there with no fault; a finger latched in a fault that
a hold cannot clear is not pushed (counted under ``expected refusals`` as ``overload: finger
latched in a fault``).

It prints the count of each operation and fault survived, and exits 1 if a check failed.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import logging
import random
import sys
import time
import tracemalloc
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

from host_sdk.errors import (
    CommandRejected,
    CommandTimeout,
    ConnectionLost,
    DoraHandError,
    FingerNotPresent,
    LeaseError,
    WaitTimeout,
)
from host_sdk.events import EventKind
from host_sdk.hand import Hand
from host_sdk.state import slot_name
from protocol.host import FaultBits, RejectCode

log = logging.getLogger("tools.soak")

MEMORY_GROWTH_LIMIT_BYTES = 4 * 1024 * 1024
"""Allowed growth of traced memory between the end of the warm-up and the end of the run, bytes.
The hand and the SDK keep bounded histories (deques of states, logs of events); a leak of one
frame per command over a ten-minute run would exceed this many times over."""

BLOCK_GROWTH_LIMIT = 50_000
"""Allowed growth of ``sys.getallocatedblocks()`` over the run after the warm-up (blocks of at
most 512 bytes: 50,000 is at most ~25 MB, and a leak of one object per command in a ten-minute run
— about 10,000 commands, several blocks each — exceeds it; bounded histories stay below it)."""

BLOCK_SAMPLE_S = 1.0
"""Wall time between memory-block samples after the warm-up, s (no ``gc.collect`` per sample:
a collection stalls the real-time emulator in this process; window medians absorb the garbage)."""

HOLD_TIMEOUT_S = 3.0
"""How long the joint about to be overloaded may take to settle on its hold position, s."""

HOLD_RANGE_DEG = 80.0
"""The hold position before an overload: the joint's angle where it is, clipped to ±this, inside
the ±90° window (hand-spec §1): a joint inside its window holds where it is, one resting beyond
it is brought back first."""

_LATCHED = FaultBits.OVERCURRENT_J0 | FaultBits.OVERCURRENT_J1 | FaultBits.OVERTEMP_J0
_LATCHED |= FaultBits.OVERTEMP_J1
"""Faults a hold does not clear (they latch until cooled or reset)."""

WARM_UP_FRACTION = 0.15
"""Share of the run before the memory baseline is taken (caches, first connections, imports)."""

OVERLOAD_FACTOR = 1.3
"""An overload pushes this many times the joint's clutch limit T_max."""

EVENT_TIMEOUT_S = 3.0
"""How long a fault's expected event may take, s."""

COMMAND_WEIGHTS = {
    "move": 8,
    "current": 3,
    "velocity": 2,
    "stop": 2,
    "reset": 1,
    "grasp": 1,
    "query": 4,
    "report_rate": 1,
}
FAULT_WEIGHTS = {"hot_swap": 2, "overload": 2, "can_fault": 1, "disconnect": 1}
FAULT_SHARE = 0.12
"""Share of steps that inject a fault rather than send a command."""


def window_growth(samples: list[int]) -> int:
    """Median of the last quarter of ``samples`` minus the median of the second quarter."""
    n = len(samples)
    if n < 8:
        return 0
    q = n // 4
    early = sorted(samples[q : 2 * q])
    late = sorted(samples[n - q :])
    return late[len(late) // 2] - early[len(early) // 2]


class SoakFailure(AssertionError):
    """A soak check failed (the message says which)."""


@dataclass
class SoakReport:
    """What a soak run did, survived and measured."""

    seed: int
    minutes: float
    operations: Counter[str] = field(default_factory=Counter)
    faults: Counter[str] = field(default_factory=Counter)
    expected_errors: Counter[str] = field(default_factory=Counter)
    events: Counter[str] = field(default_factory=Counter)
    lost_acks: int = 0
    unmatched_replies: int = 0
    escaped: list[str] = field(default_factory=list)
    memory_baseline_bytes: int = 0
    memory_end_bytes: int = 0
    blocks_baseline: int = 0
    blocks_end: int = 0
    block_samples: list[int] = field(default_factory=list)
    """Live memory blocks every :data:`BLOCK_SAMPLE_S` after the warm-up."""
    traced: bool = False
    top_growth: list[str] = field(default_factory=list)
    states_received: int = 0
    duration_s: float = 0.0
    lateness: str = ""

    @property
    def block_growth(self) -> int:
        """Growth of live memory blocks: the median of the last quarter of the samples minus the
        median of the second quarter (0 with too few samples to tell)."""
        return window_growth(self.block_samples)

    @property
    def memory_growth_bytes(self) -> int:
        """Traced memory at the end minus after the warm-up."""
        return self.memory_end_bytes - self.memory_baseline_bytes

    def problems(self) -> list[str]:
        """The failed checks, in words (empty: the run passed)."""
        out = []
        if self.lost_acks:
            out.append(f"{self.lost_acks} acknowledgements lost (command timeouts)")
        if self.unmatched_replies:
            out.append(f"{self.unmatched_replies} replies to unknown sequence numbers")
        if self.escaped:
            out.append(f"{len(self.escaped)} exceptions escaped: {self.escaped[:3]}")
        if self.block_growth > BLOCK_GROWTH_LIMIT:
            out.append(
                f"{self.block_growth} more memory blocks at the end (limit {BLOCK_GROWTH_LIMIT})"
            )
        if self.traced and self.memory_growth_bytes > MEMORY_GROWTH_LIMIT_BYTES:
            out.append(
                f"memory grew {self.memory_growth_bytes / 1e6:.1f} MB "
                f"(limit {MEMORY_GROWTH_LIMIT_BYTES / 1e6:.1f} MB)"
            )
        return out

    def render(self) -> str:
        """The printed report."""
        ops = ", ".join(f"{k} {v}" for k, v in sorted(self.operations.items()))
        fts = ", ".join(f"{k} {v}" for k, v in sorted(self.faults.items()))
        exp = ", ".join(f"{k} {v}" for k, v in sorted(self.expected_errors.items())) or "none"
        evs = ", ".join(f"{k} {v}" for k, v in sorted(self.events.items())) or "none"
        lines = [
            f"soak: seed {self.seed}, {self.duration_s:.1f} s ({self.minutes:g} min asked)",
            f"operations ({sum(self.operations.values())}): {ops}",
            f"faults survived ({sum(self.faults.values())}): {fts}",
            f"expected refusals: {exp}",
            f"events: {evs}",
            f"states received: {self.states_received}",
            f"acks lost: {self.lost_acks}; unmatched replies: {self.unmatched_replies}; "
            f"exceptions escaped: {len(self.escaped)}",
            f"memory blocks: {self.blocks_baseline} after warm-up, {self.blocks_end} at the end "
            f"({self.blocks_end - self.blocks_baseline:+d}); growth from the 2nd to the last "
            f"quarter (medians of {len(self.block_samples)} samples): {self.block_growth:+d}",
        ]
        if self.traced:
            lines.append(
                f"memory (tracemalloc): {self.memory_baseline_bytes / 1e6:.2f} MB after warm-up, "
                f"{self.memory_end_bytes / 1e6:.2f} MB at the end "
                f"({self.memory_growth_bytes / 1e3:+.0f} kB)"
            )
            lines.extend(f"  {t}" for t in self.top_growth)
        if self.lateness:
            lines.append(f"emulator tick lateness: {self.lateness}")
        problems = self.problems()
        lines.append("PASSED" if not problems else "FAILED: " + "; ".join(problems))
        return "\n".join(lines)

    def as_json(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "seed": self.seed,
            "duration_s": round(self.duration_s, 2),
            "operations": dict(self.operations),
            "faults": dict(self.faults),
            "expected_errors": dict(self.expected_errors),
            "events": dict(self.events),
            "lost_acks": self.lost_acks,
            "unmatched_replies": self.unmatched_replies,
            "escaped": self.escaped,
            "memory_block_growth": self.block_growth,
            "memory_growth_bytes": self.memory_growth_bytes if self.traced else None,
            "passed": not self.problems(),
        }


class Soak:
    """One soak run against an emulated hand.

    :param emulator: a running :class:`hil_tests.emulator.EmulatedHand`.
    :param seed: seeds the mix of operations.
    """

    def __init__(self, emulator: Any, seed: int) -> None:
        self.emu = emulator
        self.rng = random.Random(seed)
        self.report = SoakReport(seed, 0.0)
        self.hand = Hand.connect(
            emulator.url, reconnect=True, control="take_over", client_name="soak"
        )
        self.hand.on_event(self._on_event)
        self._clutch = self._clutch_limits()
        self._snapshot: tracemalloc.Snapshot | None = None

    @staticmethod
    def _clutch_limits() -> tuple[float, float]:
        from firmware_sim.plant.clutch import JOINT0_CLUTCH, JOINT1_CLUTCH

        return (JOINT0_CLUTCH.max_torque_nm, JOINT1_CLUTCH.max_torque_nm)

    def close(self) -> None:
        """Disconnect."""
        self.report.states_received = self.hand.stats["states_received"]
        self.report.unmatched_replies = self.hand.stats["unmatched_replies"]
        self.hand.close()

    def _on_event(self, event: Any) -> None:
        self.report.events[event.kind.value] += 1

    # ---- the loop ----

    def run(self, seconds: float) -> SoakReport:
        """Run the mix for ``seconds`` of wall time."""
        rep = self.report
        rep.minutes = seconds / 60
        next_sample = 0.0
        start = time.monotonic()
        warm_until = start + max(1.0, seconds * WARM_UP_FRACTION)
        baseline_taken = False
        while time.monotonic() - start < seconds:
            if not baseline_taken and time.monotonic() >= warm_until:
                gc.collect()
                rep.blocks_baseline = sys.getallocatedblocks()
                next_sample = time.monotonic()
                if tracemalloc.is_tracing():
                    rep.traced = True
                    rep.memory_baseline_bytes = tracemalloc.get_traced_memory()[0]
                    self._snapshot = tracemalloc.take_snapshot()
                baseline_taken = True
            if baseline_taken and time.monotonic() >= next_sample:
                rep.block_samples.append(sys.getallocatedblocks())
                next_sample += BLOCK_SAMPLE_S
            if self.rng.random() < FAULT_SHARE:
                name = self._pick(FAULT_WEIGHTS)
                self._guarded(name, getattr(self, f"_fault_{name}"), rep.faults)
            else:
                name = self._pick(COMMAND_WEIGHTS)
                self._guarded(name, getattr(self, f"_op_{name}"), rep.operations)
            err = self.emu.hand.clock_error
            if err is not None:
                rep.escaped.append(f"emulator clock stopped: {err!r}")
                break
        self._wait_connected()
        try:
            self.emu.restore()
        except Exception as exc:  # noqa: BLE001 - a hand that cannot be restored is a finding
            rep.escaped.append(f"restore after the soak: {exc}")
        gc.collect()
        rep.blocks_end = sys.getallocatedblocks()
        if not baseline_taken:
            rep.blocks_baseline = rep.blocks_end
        if rep.traced:
            rep.memory_end_bytes = tracemalloc.get_traced_memory()[0]
            if self._snapshot is not None:
                diff = tracemalloc.take_snapshot().compare_to(self._snapshot, "lineno")
                rep.top_growth = [str(d) for d in diff[:5]]
        rep.duration_s = time.monotonic() - start
        lateness = self.emu.hand.lateness()
        if lateness is not None:
            rep.lateness = str(lateness)
        return rep

    def _pick(self, weights: dict[str, int]) -> str:
        names = list(weights)
        return self.rng.choices(names, [weights[n] for n in names])[0]

    def _guarded(self, name: str, fn: Callable[[], None], counter: Counter[str]) -> None:
        try:
            fn()
        except CommandTimeout as exc:
            if self._link_down():
                self.report.expected_errors[f"{name}: link down"] += 1
            else:
                self.report.lost_acks += 1
                log.error("lost acknowledgement: %s", exc)
        except (FingerNotPresent, ConnectionLost, LeaseError) as exc:
            self.report.expected_errors[f"{name}: {type(exc).__name__}"] += 1
        except CommandRejected as exc:
            if exc.code == RejectCode.OUT_OF_RANGE and "stopped by a fault" in exc.reason:
                self.report.expected_errors[f"{name}: finger stopped by a fault"] += 1
            elif exc.code in (RejectCode.FINGER_ABSENT, RejectCode.BUSY):  # a finger being swapped
                code = next(c.name for c in RejectCode if c == exc.code)
                self.report.expected_errors[f"{name}: {code}"] += 1
            else:
                self.report.escaped.append(f"{name}: {exc}")
        except WaitTimeout as exc:
            self.report.escaped.append(f"{name}: {exc}")
        except DoraHandError as exc:
            self.report.escaped.append(f"{name}: {type(exc).__name__}: {exc}")
        except Exception as exc:
            log.exception("exception escaped from %s", name)
            self.report.escaped.append(f"{name}: {type(exc).__name__}: {exc}")
        else:
            counter[name] += 1

    def _link_down(self) -> bool:
        return not self.hand.connected

    def _wait_connected(self, timeout: float = 5.0) -> None:
        deadline = time.monotonic() + timeout
        while not self.hand.connected and time.monotonic() < deadline:
            time.sleep(0.02)

    def _fingers(self) -> list[str]:
        return [f for f in self.hand.fingers_present if f != "palm"]

    def _joints(self) -> list[str]:
        letters = {"left": "L", "right": "R", "middle": "M"}
        return [f"{letters[f]}{j}" for f in self._fingers() if f in letters for j in (0, 1)]

    # ---- commands ----

    def _op_move(self) -> None:
        joints = self._joints()
        if not joints:
            return
        chosen = self.rng.sample(joints, self.rng.randint(1, len(joints)))
        self.hand.move({j: self.rng.uniform(-40.0, 40.0) for j in chosen})
        time.sleep(self.rng.uniform(0.0, 0.05))

    def _op_current(self) -> None:
        joints = self._joints()
        if joints:
            j = self.rng.choice(joints)
            self.hand.set_current({j: self.rng.uniform(-80.0, 80.0)})
            time.sleep(0.02)
            self.hand.stop(j)

    def _op_velocity(self) -> None:
        joints = self._joints()
        if joints:
            j = self.rng.choice(joints)
            self.hand.set_velocity({j: self.rng.uniform(-30.0, 30.0)})
            time.sleep(0.02)
            self.hand.stop(j)

    def _op_stop(self) -> None:
        self.hand.stop()

    def _op_reset(self) -> None:
        self.hand.reset()

    def _op_grasp(self) -> None:
        if len(self._fingers()) < len(self.hand.layout.fingers) - 1:
            return
        self.hand.grasp("three", currents_ma=(60, 40))
        time.sleep(0.05)
        self.hand.release()

    def _op_query(self) -> None:
        what = self.rng.randrange(3)
        if what == 0:
            self.hand.report_rate()
        elif what == 1:
            self.hand.read_product_type()
        else:
            self.hand.state()

    def _op_report_rate(self) -> None:
        self.hand.set_report_rate(self.rng.choice((20, 30, 60)))
        time.sleep(0.05)
        self.hand.set_report_rate(60)

    # ---- faults ----

    def _expect(self, kind: EventKind, timeout: float = EVENT_TIMEOUT_S) -> None:
        self.hand.expect_event(kind, timeout)

    def _fault_hot_swap(self) -> None:
        faults = self.emu.faults
        occupied = [s for s in sorted(self.emu.hand.main.connectors) if faults.finger(s)]
        empty = [s for s in sorted(self.emu.hand.main.connectors) if not faults.finger(s)]
        if not occupied:
            return
        slot = self.rng.choice(occupied)
        finger = faults.unplug(slot)
        self._expect(EventKind.FINGER_LEFT)
        target = self.rng.choice(empty) if empty and self.rng.random() < 0.5 else slot
        faults.plug(target, finger)
        self._expect(EventKind.FINGER_JOINED)
        if target != slot:  # put the hand back the way it was
            faults.unplug(target)
            self._expect(EventKind.FINGER_LEFT)
            faults.plug(slot, finger)
            self._expect(EventKind.FINGER_JOINED)

    def _fault_overload(self) -> None:
        faults = self.emu.faults
        occupied = [s for s in sorted(self.emu.hand.main.connectors) if faults.finger(s)]
        if not occupied:
            return
        slot = self.rng.choice(occupied)
        joint = self.rng.randrange(2)
        if not self._hold_for_overload(slot, joint):
            return
        # Push away from the nearer hard stop: a joint resting on its stop bears a torque towards
        # it through the stop, not through the clutch, and rightly does not slip.
        angle = self.emu.call(lambda: faults.finger(slot).plant.joints[joint].angle_rad)
        sign = -1.0 if angle > 0.0 else 1.0
        torque = self._clutch[joint] * OVERLOAD_FACTOR * sign
        faults.external_torque(slot, joint, torque)
        try:
            self._expect(EventKind.OVERLOAD)
        finally:
            faults.external_torque(slot, joint, 0.0)

    def _hold_for_overload(self, slot: int, joint: int) -> bool:
        """Make the joint hold a position inside its window, with its finger free of faults.

        :returns: False when the finger is latched in a fault a hold does not clear (not pushed;
            counted as an expected refusal).
        :raises WaitTimeout: the joint did not settle on its hold (a finding).
        """
        finger = slot_name(slot)
        letters = {"left": "L", "right": "R", "middle": "M"}
        if finger not in letters or finger not in self.hand.fingers_present:
            return False
        name = f"{letters[finger]}{joint}"
        state = self.hand.state()
        if state.faults.get(finger, FaultBits.NONE) & _LATCHED:
            self.report.expected_errors["overload: finger latched in a fault"] += 1
            return False
        try:
            angle = state.joints[name].position_deg
        except KeyError:  # plugged back in and still booting: nothing to push on yet
            self.report.expected_errors["overload: finger still booting"] += 1
            return False
        target = max(-HOLD_RANGE_DEG, min(HOLD_RANGE_DEG, angle))
        self.hand.move({name: target}, wait=True, tolerance_deg=2.0, timeout=HOLD_TIMEOUT_S)
        self.hand.wait_for(
            lambda s: not s.faults.get(finger, FaultBits.NONE),
            timeout=HOLD_TIMEOUT_S,
            what=f"{finger} free of faults before an overload",
        )
        return True

    def _fault_can_fault(self) -> None:
        faults = self.emu.faults
        occupied = [s for s in sorted(self.emu.hand.main.connectors) if faults.finger(s)]
        if not occupied:
            return
        slot = self.rng.choice(occupied)
        handle = self.emu.call(lambda: faults.can.corrupt(sender=f"slot{slot}", count=20))
        try:
            self._expect(EventKind.CAN_ERROR_STATE)
        finally:
            self.emu.call(handle.cancel)

    def _fault_disconnect(self) -> None:
        self.emu.faults.disconnect_host("tcp")
        self._expect(EventKind.RECONNECTED, 5.0)


@contextlib.contextmanager
def _traced() -> Iterator[None]:
    started = not tracemalloc.is_tracing()
    if started:
        tracemalloc.start()
    try:
        yield
    finally:
        if started:
            tracemalloc.stop()


def run_soak(
    minutes: float, seed: int = 0, variant: str = "3f", *, trace: bool = False
) -> SoakReport:
    """Start an emulated hand, soak it for ``minutes`` of wall time, and report
    (``trace``: also measure with tracemalloc, which slows the emulator)."""
    from hil_tests.emulator import EmulatedHand

    with _traced() if trace else contextlib.nullcontext():
        emu = EmulatedHand.start(variant, seed=seed, pty=False)
        try:
            soak = Soak(emu, seed)
            try:
                report = soak.run(minutes * 60.0)
            finally:
                soak.close()
        finally:
            emu.close()
    return report


def main(argv: list[str] | None = None) -> int:
    """The command line."""
    p = argparse.ArgumentParser(prog="python -m tools.soak", description=__doc__.split("\n")[0])
    p.add_argument("--minutes", type=float, default=1.0, help="how long to run (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the mix (default 0)")
    p.add_argument("--variant", choices=("3f", "2f"), default="3f")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument(
        "--tracemalloc",
        action="store_true",
        help="also trace allocations (slows the real-time emulator about threefold)",
    )
    args = p.parse_args(argv)
    if not args.minutes > 0:
        p.error("--minutes must be positive")
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    report = run_soak(args.minutes, args.seed, args.variant, trace=args.tracemalloc)
    print(json.dumps(report.as_json(), indent=2) if args.json else report.render())
    return 0 if not report.problems() else 1


if __name__ == "__main__":
    sys.exit(main())
