"""Golden traces: seeded whole-hand scenarios whose every observable output is recorded, so a
speed change can be shown to change nothing.

Each scenario runs a :class:`~firmware_sim.assembly.hand.VirtualHand` in virtual time, one
simulated millisecond at a time, and records three streams:

* ``joints`` — after each millisecond, every joint angle (rad) and motor current (A) of the palm
  and of every plugged finger (with its slot number), as IEEE doubles;
* ``can`` — every frame and error frame that occupied the CAN wire: its end time (ns), id, flags,
  DLC, data, senders, error kind and the sender's TEC/REC;
* ``host`` — every byte the main board sent to a host session that the scenario drives (Hello,
  motion commands in every mode, queries, a report-rate change, a stop), fed in through the
  session's own byte interface at fixed simulated times.

A stream is stored as its SHA-256 plus a SHA-256 prefix per 100 ms window (where it first
diverges) and its record count, in ``tests/platform/golden_traces.json``; the test
``tests/platform/test_golden_traces.py`` replays every scenario in the pure-Python and (where it
is built) the compiled simulator and demands the same digests, bit for bit.

Commands::

    python -m tools.golden --check          # replay, compare, exit 1 on a mismatch (default)
    python -m tools.golden --update         # record the traces again (after a behaviour change)
    python -m tools.golden --json           # print this build's digests as JSON

A change of behaviour that is a bug fix updates the traces in a commit of its own that says why.
The actions act *between* milliseconds (after all work due at that time), so the traces do not
depend on how the boards' work is scheduled inside a millisecond.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

GOLDEN_PATH = Path(__file__).resolve().parent.parent / "tests" / "platform" / "golden_traces.json"
"""Where the recorded digests live."""

WINDOW_MS = 100
"""Length of a diagnosis window, ms: a mismatch is reported as the first window that differs."""

WINDOW_HEX = 12
"""Hex digits kept of each window's SHA-256 (enough to tell windows apart, small on disk)."""

STREAMS = ("joints", "can", "host")


@dataclass
class Stream:
    """One recorded stream: a running SHA-256, per-window digests and a record count."""

    total: Any = field(default_factory=hashlib.sha256)
    window: Any = field(default_factory=hashlib.sha256)
    windows: list[str] = field(default_factory=list)
    records: int = 0

    def add(self, data: bytes) -> None:
        self.total.update(data)
        self.window.update(data)
        self.records += 1

    def close_window(self) -> None:
        self.windows.append(self.window.hexdigest()[:WINDOW_HEX])
        self.window = hashlib.sha256()

    def result(self) -> dict[str, Any]:
        return {"sha256": self.total.hexdigest(), "records": self.records, "windows": self.windows}


Action = Callable[["Run"], None]


@dataclass
class Scenario:
    """A seeded hand and what happens to it, by simulated millisecond."""

    name: str
    config: dict[str, Any]
    seed: int
    duration_ms: int
    actions: dict[int, list[Action]]


class Run:
    """One scenario being run: the hand, its host session and the streams."""

    def __init__(self, scenario: Scenario) -> None:
        from firmware_sim.assembly.hand import VirtualHand
        from firmware_sim.hostlink.connection import Connection

        self.scenario = scenario
        self.streams = {name: Stream() for name in STREAMS}
        self.hand = VirtualHand(scenario.config, seed=scenario.seed, tcp=None, pty=False)
        self.hand.medium.on_event(self._on_can)
        self.hand.power_on()

        def write(data: memoryview) -> int:
            self.streams["host"].add(bytes(data))
            return len(data)

        self.conn = Connection("golden", "trace", write, lambda: None)
        self.session = self.hand.firmware.new_session(self.conn)
        self.conn.session = self.session
        self._seq = 0
        self.handles: dict[str, Any] = {}
        self.finger: Any = None

    def _on_can(self, event: Any) -> None:
        f = event.frame
        dlc = 255 if f.dlc is None else f.dlc
        head = struct.pack(
            "<qIBBB", event.time_ns, f.arbitration_id, f.is_extended, f.is_remote, dlc
        )
        tail = f"{','.join(event.senders)}|{event.error.value if event.error else ''}"
        self.streams["can"].add(
            head + bytes(f.data) + tail.encode() + bytes((event.tec, event.rec))
        )

    def send(self, msg: Any) -> None:
        """Feed one host message to the session (as bytes, the way a host sends it)."""
        from protocol.host import encode_message

        self._seq = (self._seq + 1) & 0xFFFF
        self.session.on_data(encode_message(msg, self._seq))

    def _sample(self) -> None:
        hand = self.hand
        out = [struct.pack("<q", hand.clock.now_ns)]
        palm = hand.main.pico.plant
        plants: list[tuple[int, Any]] = [(0, palm)]
        for slot in sorted(hand.main.wiring):
            finger = hand.main.wiring[slot].finger
            if finger is not None:
                plants.append((slot, finger.plant))
        for slot, plant in plants:
            for j in (0, 1):
                out.append(
                    struct.pack("<Bdd", slot, plant.joints[j].angle_rad, plant.motor_current_a(j))
                )
        self.streams["joints"].add(b"".join(out))

    def run(self) -> dict[str, Any]:
        sc = self.scenario
        try:
            for ms in range(sc.duration_ms + 1):
                for action in sc.actions.get(ms, ()):
                    action(self)
                if ms:
                    self.hand.advance(0.001)
                self._sample()
                if ms % WINDOW_MS == WINDOW_MS - 1 or ms == sc.duration_ms:
                    for s in self.streams.values():
                        s.close_window()
        finally:
            self.hand.stop()
        return {name: s.result() for name, s in self.streams.items()}


# --------------------------------------------------------------------------- the scenarios


def _msgs() -> Any:
    from protocol.host import messages

    return messages


def _targets(*items: tuple[int, int, str, float]) -> Action:
    def act(run: Run) -> None:
        from protocol.host import JointMode

        m = _msgs()
        run.send(
            m.JointControl(
                targets=tuple(m.JointTarget(s, j, JointMode[mode], v) for s, j, mode, v in items)
            )
        )

    return act


def _send(factory: Callable[[Any], Any]) -> Action:
    return lambda run: run.send(factory(_msgs()))


def _t_max(joint: int) -> float:
    from firmware_sim.plant.clutch import JOINT0_CLUTCH, JOINT1_CLUTCH

    return (JOINT0_CLUTCH, JOINT1_CLUTCH)[joint].max_torque_nm


def _torque(slot: int, joint: int, nm: float) -> Action:
    return lambda run: run.hand.faults.external_torque(slot, joint, nm)


def _corrupt(sender: str, count: int) -> Action:
    def act(run: Run) -> None:
        run.handles["can"] = run.hand.faults.can.corrupt(sender=sender, count=count)

    return act


def _unplug(slot: int) -> Action:
    def act(run: Run) -> None:
        run.finger = run.hand.faults.unplug(slot)

    return act


def _plug(slot: int, same: bool = True) -> Action:
    def act(run: Run) -> None:
        run.hand.faults.plug(slot, run.finger if same else None)

    return act


def _hello(name: str) -> Action:
    return _send(lambda m: m.Hello(protocol_version=1, client_name=name))


def scenarios() -> list[Scenario]:
    """The recorded scenarios (3F and 2F hands)."""
    return [
        Scenario(
            "3f",
            {"variant": "3f", "plugged": [1, 2]},
            seed=3,
            duration_ms=1500,
            actions={
                2: [_hello("golden-3f")],
                5: [_send(lambda m: m.QueryMainVersion())],
                250: [
                    _targets(
                        (1, 0, "POSITION", 30.0),
                        (1, 1, "VELOCITY", 40.0),
                        (2, 0, "CURRENT", 120.0),
                        (2, 1, "FORCE", 1500.0),
                        (0, 0, "POSITION", 10.0),
                    ),
                    _send(lambda m: m.SetReportRate(rate_hz=60)),
                ],
                320: [_torque(2, 0, -1.3 * _t_max(0))],  # an overload: the clutch slips
                380: [_torque(2, 0, 0.0)],
                420: [_corrupt("slot1", 20)],  # a CAN fault: error-passive, reported
                560: [_unplug(2)],  # hot swap: slot 2's finger into slot 3
                640: [_plug(3)],
                650: [_send(lambda m: m.QueryFingerVersion(slot=1))],
                950: [_targets((3, 0, "POSITION", -20.0), (1, 0, "POSITION", 0.0))],
                1000: [_torque(1, 1, 0.3 * _t_max(1))],
                1100: [_send(lambda m: m.SetReportRate(rate_hz=30))],
                1300: [_send(lambda m: m.Stop())],
            },
        ),
        Scenario(
            "2f",
            {"variant": "2f", "plugged": [1]},
            seed=5,
            duration_ms=900,
            actions={
                1: [_hello("golden-2f")],
                3: [_send(lambda m: m.QueryProductType())],
                30: [_plug(2, same=False)],  # a finger hot-plugged after power-up
                300: [
                    _targets(
                        (1, 0, "VELOCITY", -30.0),
                        (1, 1, "CURRENT", -80.0),
                        (2, 0, "FORCE", 2000.0),
                        (2, 1, "POSITION", 25.0),
                    )
                ],
                420: [_torque(1, 1, 1.3 * _t_max(1))],
                470: [_torque(1, 1, 0.0)],
                500: [_corrupt("slot2", 40)],
                600: [_unplug(1)],
                700: [_plug(1)],
                850: [_send(lambda m: m.Stop())],
            },
        ),
    ]


# --------------------------------------------------------------------------- the command


def record_all() -> dict[str, Any]:
    """Run every scenario in this process's build; ``{scenario: {stream: digests}}``."""
    return {sc.name: Run(sc).run() for sc in scenarios()}


def load() -> dict[str, Any]:
    """The stored traces (``{"scenarios": …}``)."""
    data: dict[str, Any] = json.loads(GOLDEN_PATH.read_text(encoding="utf-8"))
    return data


def differences(expected: dict[str, Any], got: dict[str, Any]) -> list[str]:
    """What differs between two recordings, one line per stream, naming the first window."""
    out: list[str] = []
    for name in sorted(set(expected) | set(got)):
        if name not in expected or name not in got:
            out.append(f"{name}: scenario only in {'the run' if name in got else 'the file'}")
            continue
        for stream in STREAMS:
            e, g = expected[name][stream], got[name][stream]
            if e["sha256"] == g["sha256"]:
                continue
            first = next(
                (
                    i
                    for i, (a, b) in enumerate(zip(e["windows"], g["windows"], strict=False))
                    if a != b
                ),
                min(len(e["windows"]), len(g["windows"])),
            )
            out.append(
                f"{name}/{stream}: differs from {first * WINDOW_MS} ms on "
                f"(records {e['records']} stored, {g['records']} now)"
            )
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.golden", description=__doc__.split("\n")[0])
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="compare with the stored traces")
    mode.add_argument("--update", action="store_true", help="record and store the traces")
    mode.add_argument("--json", action="store_true", help="print this build's digests as JSON")
    args = p.parse_args(argv)
    from dorahand_native import native_status

    build = native_status().describe()
    got = record_all()
    if args.json:
        print(json.dumps({"build": build, "scenarios": got}))
        return 0
    if args.update:
        GOLDEN_PATH.write_text(
            json.dumps({"scenarios": got}, indent=1, sort_keys=True) + "\n", encoding="utf-8"
        )
        print(f"wrote {GOLDEN_PATH} ({build})")
        return 0
    diffs = differences(load()["scenarios"], got)
    for line in diffs:
        print(line)
    print(f"golden traces ({build}): {'MISMATCH' if diffs else 'match'}")
    return 1 if diffs else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
