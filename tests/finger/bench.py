"""A test bench: one finger board alone on a CAN bus, and a test acting as bus master.

The master is a real node on the medium: an MCP2515 model driven by the project's MCP2515 driver
(SPI instruction sequences), the same way the main board talks. Everything the tests check goes
through CAN frames; the plant is touched only through its public fault-injection API.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from firmware_sim.assembly.finger_board import FingerBoard
from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.medium import CanMedium
from firmware_sim.firmware.drivers.mcp2515 import Mcp2515Driver
from firmware_sim.peripherals.mcp2515 import Mcp2515
from firmware_sim.runtime import Task, VirtualClock
from protocol import can
from protocol import params as P
from protocol.can import DecodedFrame, JointMode, ParamOp

BITRATE = 500_000


@dataclass
class Received:
    t: float
    frame: DecodedFrame


@dataclass
class BenchMaster:
    clock: VirtualClock
    medium: CanMedium
    frames: list[Received] = field(default_factory=list)
    sync_seq: int = 0
    seq: int = 0

    def __post_init__(self) -> None:
        self.chip = Mcp2515(self.clock, name="master")
        self.medium.attach(self.chip, name="master")
        chip = self.chip
        self.driver = Mcp2515Driver(chip, int_pin=lambda: chip.int_asserted, name="master")
        self.driver.configure(BITRATE)
        self.driver.on_frame(self._on_frame)
        chip.on_int(self._on_int)
        self._sync_task: Task | None = None

    def _on_int(self, *_: object) -> None:
        if self.chip.int_asserted:
            self.driver.service()

    def _on_frame(self, frame: CanFrame) -> None:
        try:
            msg = can.decode(frame.arbitration_id, frame.data)
        except Exception:  # noqa: BLE001 - the bench records only what decodes
            return
        self.frames.append(Received(self.clock.now, msg))

    # ---- sending ----
    def send(self, name: str, signals: dict[str, float], node: int | None = None) -> None:
        arb, data = can.encode(name, signals, node)
        self.send_raw(arb, data)

    def send_raw(self, arbitration_id: int, data: bytes) -> None:
        """Send one frame, waiting (as a master's TX queue would) while the driver has no TX
        buffer that keeps the frames of one priority in order."""
        for _ in range(50):
            if self.driver.send(CanFrame(arbitration_id, data)):
                return
            self.clock.advance(0.0005)
        raise AssertionError("master TX buffers stuck")

    def start_sync(self, rate_hz: float = 100.0) -> None:
        def sync() -> None:
            self.sync_seq = (self.sync_seq + 1) & 0xFFFF
            arb, data = can.encode("SYNC", {"sequence": self.sync_seq, "time_us": 0})
            self.driver.send(CanFrame(arb, data), priority=3)

        self._sync_task = self.clock.call_every(1.0 / rate_hz, sync, name="bench:sync")

    def command(
        self, node: int, mode: JointMode, j0: float | None = None, j1: float | None = None
    ) -> int:
        """A COMMAND in wire units (deg, mA, deg/s, mN); returns its seq."""
        self.seq = (self.seq + 1) & 0xFF
        key = {
            JointMode.POSITION: "target_angle",
            JointMode.CURRENT: "target_current",
            JointMode.VELOCITY: "target_velocity",
            JointMode.FORCE: "target_force",
        }.get(mode)
        sig: dict[str, float] = {
            "mode": int(mode),
            "apply_j0": int(j0 is not None or key is None),
            "apply_j1": int(j1 is not None or key is None),
            "seq": self.seq,
        }
        if key is not None:
            sig[f"{key}_j0"] = 0 if j0 is None else j0
            sig[f"{key}_j1"] = 0 if j1 is None else j1
            if j0 is None:
                sig["apply_j0"] = 0
            if j1 is None:
                sig["apply_j1"] = 0
        self.send("COMMAND", sig, node)
        return self.seq

    def param(self, node: int, op: ParamOp, name: str | None = None, value: float = 0) -> None:
        pid = 0 if name is None else P.param_by_name(name).id
        sig: dict[str, float] = {"op": int(op), "param_id": pid}
        ptype = P.param_by_name(name).type if (name and op is ParamOp.WRITE) else P.ParamType.UINT32
        sig["value_type"] = int(ptype)
        key = {P.ParamType.UINT32: "value_u32", P.ParamType.INT32: "value_i32"}.get(
            ptype, "value_f32"
        )
        sig[key] = value
        self.send("PARAM_REQUEST", sig, node)

    # ---- reading ----
    def of(self, name: str, since: float = -math.inf) -> list[Received]:
        return [r for r in self.frames if r.frame.name == name and r.t >= since]

    def latest(self, name: str) -> dict[str, float]:
        got = self.of(name)
        assert got, f"no {name} frame received"
        return got[-1].frame.signals

    def run_until(
        self, predicate: Callable[[], bool], timeout: float, step: float = 0.001
    ) -> float:
        end = self.clock.now + timeout
        while self.clock.now < end:
            self.clock.advance(step)
            if predicate():
                return self.clock.now
        raise AssertionError(f"condition not met within {timeout} s")


def make_bench(
    slot: int = 2, seed: int = 5, **board_kw
) -> tuple[VirtualClock, FingerBoard, BenchMaster]:
    clock = VirtualClock(seed=seed)
    medium = CanMedium(clock, bitrate=BITRATE)
    master = BenchMaster(clock, medium)
    board = FingerBoard(clock, medium, slot=slot, seed=seed, **board_kw)
    return clock, board, master
