"""The CPA step test: one joint, one loop, a recorded step, its figures, the loop's gains.

A run records the joint's state stream for :data:`PRE_S` before the step (the value before it,
``y0``, is their mean), sends the step target in the loop's mode, records for ``duration_s`` (of
the hand's time: an emulator slower than real time still gives the whole span), and
computes :func:`host_sdk.studio.stepresponse.step_metrics` from the recorded samples on the
server. Times are the hand's clock; the step instant is the hand's time when the command left the
host, estimated from the latest state (its hand timestamp plus the host time since it arrived).
After a velocity, current or force step the joint is stopped (a free joint would otherwise turn
to its limit); a position step is left where it settled.

Gains live in the finger's configuration (``jN.<loop>.kp|ki|kd|i_band``, :mod:`protocol.params`);
they are read and written through the SDK's config API (written without saving to flash, so a
power cycle restores the stored ones; save them from the Config page).
"""

from __future__ import annotations

import itertools
import logging
import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from host_sdk.commands import JointCommand
from host_sdk.errors import DoraHandError
from host_sdk.joints import ControlMode, JointSpec
from host_sdk.state import HandState
from host_sdk.studio.serialize import joint_force_mn
from host_sdk.studio.stepresponse import DEFAULT_BAND, StepMetrics, step_metrics

if TYPE_CHECKING:
    from host_sdk.studio.studio import Studio

__all__ = ["GAINS", "LOOPS", "PRE_S", "CpaRun", "StepTester", "measured_value"]

log = logging.getLogger(__name__)

LOOPS: dict[str, ControlMode] = {
    "position": ControlMode.POSITION,
    "velocity": ControlMode.VELOCITY,
    "current": ControlMode.CURRENT,
    "force": ControlMode.FORCE,
}
"""The four loops a step test can drive, and the mode each commands."""

GAINS = ("kp", "ki", "kd", "i_band")
"""The loop parameters the CPA page reads and writes."""

PRE_S = 0.25
"""Recorded before the step, s (15 samples at 60 Hz for ``y0``)."""

MAX_DURATION_S = 10.0
"""Longest recording after the step, s."""

WALL_FACTOR = 5.0
"""A recording may take this many times its span in wall time (a slow emulator), then it ends."""

KEEP_RUNS = 20
"""Runs kept for overlaying and export."""


def measured_value(state: HandState, spec: JointSpec, loop: str) -> float | None:
    """The quantity a loop controls, from one state: °, °/s, mA or mN (None if absent)."""
    js = state.joints.get(spec.name)
    if js is None:
        return None
    if loop == "position":
        return js.position_deg
    if loop == "velocity":
        return js.velocity_dps
    if loop == "current":
        return js.current_ma
    return joint_force_mn(state, spec)


@dataclass
class CpaRun:
    """One recorded step test."""

    id: int
    joint: str
    loop: str
    unit: str
    target: float
    t0: float
    y0: float
    t: list[float]
    y: list[float]
    metrics: StepMetrics | None
    error: str
    gains: dict[str, float]

    def as_json(self, *, samples: bool = True) -> dict[str, Any]:
        """Plain-JSON form (``samples``: with the recorded ``t``/``y``)."""
        out: dict[str, Any] = {
            "type": "cpa_run",
            "id": self.id,
            "joint": self.joint,
            "loop": self.loop,
            "unit": self.unit,
            "target": self.target,
            "t0": self.t0,
            "y0": self.y0,
            "metrics": None if self.metrics is None else self.metrics.as_json(),
            "error": self.error,
            "gains": self.gains,
        }
        if samples:
            out["t"] = self.t
            out["y"] = self.y
        return out

    def csv(self) -> str:
        """The samples as CSV: time from the step (s), value, with the run's figures as comments."""
        lines = [
            f"# joint {self.joint}, {self.loop} loop, step from {self.y0:g} to {self.target:g} "
            f"{self.unit}",
        ]
        if self.metrics is not None:
            for k, v in self.metrics.as_json().items():
                lines.append(f"# {k}: {v}")
        for k, v in self.gains.items():
            lines.append(f"# gain {k}: {v}")
        lines.append(f"time_s,{self.loop}_{self.unit}")
        lines += [f"{ti - self.t0:.6f},{yi:.6g}" for ti, yi in zip(self.t, self.y, strict=True)]
        return "\n".join(lines) + "\n"


class StepTester:
    """Runs step tests (one at a time) and keeps the recent runs."""

    def __init__(self, studio: Studio) -> None:
        self._studio = studio
        self.runs: list[CpaRun] = []
        self._ids = itertools.count(1)
        self._busy = threading.Lock()
        self._abort = threading.Event()

    def abort(self) -> None:
        """End a running test early (STOP does this)."""
        self._abort.set()

    def run_by_id(self, run_id: int) -> CpaRun:
        """:raises ValueError: no such run kept."""
        for r in self.runs:
            if r.id == run_id:
                return r
        raise ValueError(f"no step-test run {run_id} (kept: {[r.id for r in self.runs]})")

    def _spec_loop(self, joint: str, loop: str) -> tuple[JointSpec, ControlMode]:
        key = str(loop).strip().lower()
        if key == "speed":
            key = "velocity"
        if key not in LOOPS:
            raise ValueError(f"unknown loop {loop!r}; known: {', '.join(LOOPS)}")
        spec = self._studio.hand.layout.joint(joint)
        mode = LOOPS[key]
        spec.target_range(mode)  # the SDK's message for a palm joint in a finger-only mode
        return spec, mode

    def read_gains(self, joint: str, loop: str) -> dict[str, float]:
        """The loop's gains from the finger's configuration."""
        spec, mode = self._spec_loop(joint, loop)
        cfg = self._studio.hand.config_read(int(spec.finger))
        return {
            g: cfg.values[k] for g in GAINS if (k := self._gain_name(spec, mode, g)) in cfg.values
        }

    @staticmethod
    def _gain_name(spec: JointSpec, mode: ControlMode, gain: str) -> str:
        loop = next(k for k, v in LOOPS.items() if v is mode)
        return f"j{spec.joint_id}.{loop}.{gain}"

    def write_gains(
        self, page: str | None, joint: str, loop: str, gains: Mapping[str, Any]
    ) -> None:
        """Write the loop's gains (checked by the SDK's config API; not saved to flash)."""
        spec, mode = self._spec_loop(joint, loop)
        unknown = sorted(set(gains) - set(GAINS))
        if unknown:
            raise ValueError(f"unknown gain(s) {', '.join(unknown)}; known: {', '.join(GAINS)}")
        values = {self._gain_name(spec, mode, g): v for g, v in gains.items()}
        if not values:
            raise ValueError("no gains given")
        self._studio.require_control(page)
        self._studio.hand.config_write(int(spec.finger), values, save=False)

    def run(
        self,
        page: str | None,
        joint: str,
        loop: str,
        target: float,
        *,
        duration_s: float = 1.5,
        band: float = DEFAULT_BAND,
    ) -> CpaRun:
        """Record one step test and compute its figures (blocks for the recording).

        :raises ValueError: an unknown joint or loop, a target out of range (the SDK's message),
            a bad duration or band; nothing is sent.
        """
        spec, mode = self._spec_loop(joint, loop)
        loop = next(k for k, v in LOOPS.items() if v is mode)
        cmd = JointCommand.create(mode, {spec.name: target}, self._studio.hand.layout)
        if not (isinstance(duration_s, int | float) and 0.2 <= duration_s <= MAX_DURATION_S):
            raise ValueError(f"duration must be 0.2…{MAX_DURATION_S:g} s, got {duration_s!r}")
        if not (isinstance(band, int | float) and 0 < band < 1):
            raise ValueError(f"settling band must be a fraction in (0, 1), got {band!r}")
        self._studio.require_control(page)
        if not self._busy.acquire(blocking=False):
            raise ValueError("a step test is already running")
        try:
            return self._record(
                spec, loop=loop, mode=mode, cmd=cmd, duration_s=float(duration_s), band=float(band)
            )
        finally:
            self._busy.release()

    def _until(self, hand_time_s: float, span_s: float) -> str:
        """Record until the hand's clock reaches ``hand_time_s`` (the recording is in the
        hand's time, so an emulator running slower than real time still gives the full span);
        at most :data:`WALL_FACTOR` × ``span_s`` + 2 s of wall time, or until STOP. Returns why
        it ended early ('' when it did not)."""
        hand = self._studio.hand
        deadline = time.monotonic() + WALL_FACTOR * span_s + 2.0
        while not self._abort.is_set():
            last = hand.last_state
            if last is not None and last.timestamp_s >= hand_time_s:
                return ""
            if time.monotonic() > deadline:
                return (
                    f"the hand's clock did not advance {span_s:g} s within "
                    f"{WALL_FACTOR * span_s + 2.0:g} s: recording cut short"
                )
            self._abort.wait(0.01)
        return ""

    def _record(
        self,
        spec: JointSpec,
        *,
        loop: str,
        mode: ControlMode,
        cmd: JointCommand,
        duration_s: float,
        band: float,
    ) -> CpaRun:
        hand = self._studio.hand
        self._abort.clear()
        try:
            gains = self.read_gains(spec.name, loop)
        except DoraHandError as exc:
            log.warning("reading the gains: %s", exc)
            gains = {}
        samples: list[tuple[float, float]] = []

        def record(state: HandState) -> None:
            v = measured_value(state, spec, loop)
            if v is not None and math.isfinite(v):
                samples.append((state.timestamp_s, v))

        remove = hand.on_state(record)
        short = ""
        try:
            start = hand.state().timestamp_s
            short = self._until(start + PRE_S, PRE_S)
            last = hand.state()
            hand.send(cmd)
            t0 = last.timestamp_s + (time.monotonic() - last.received_s)
            short = short or self._until(t0 + duration_s, duration_s)
        finally:
            remove()
            if mode is not ControlMode.POSITION:
                try:
                    hand.stop(spec.name)
                except DoraHandError as exc:
                    log.warning("stopping %s after the step test: %s", spec.name, exc)
        t = [s[0] for s in samples]
        y = [s[1] for s in samples]
        pre = [v for ti, v in samples if ti < t0]
        y0 = sum(pre) / len(pre) if pre else (y[0] if y else math.nan)
        target = next(iter(cmd.targets.values()))
        metrics: StepMetrics | None = None
        error = ""
        if self._abort.is_set():
            error = "stopped before the end of the recording"
        elif short:
            error = short
        try:
            metrics = step_metrics(t, y, t0=t0, y0=y0, target=target, band=band)
        except ValueError as exc:
            error = error or str(exc)
        run = CpaRun(
            next(self._ids), spec.name, loop, mode.unit, target, t0, y0, t, y, metrics, error, gains
        )
        self.runs.append(run)
        del self.runs[:-KEEP_RUNS]
        self._studio.publish(run.as_json(samples=False))
        return run
