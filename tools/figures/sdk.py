"""Benchmark figures of the host SDK.

- ``sdk_state_decode_per_s``: full 3F state-stream frames (palm + three fingers) turned into user
  :class:`host_sdk.state.HandState` objects per second — frame resynchronising decode, message
  decode and the user objects, as the ``Hand`` reader thread does it. Baseline, same run: the same
  frames decoded to protocol messages only (no user objects), so the ratio is the share of the
  decode budget the user objects leave (below 1 by construction); ``extra`` gives the per-state
  cost of the user objects and the headroom over the hand's 60 Hz stream.
- ``control_loop_jitter_p99_ms``: a 60 Hz :class:`host_sdk.ControlLoop` (holding L0 at 20° in
  current mode) against ``dorahand-sim`` in its own process, in real time over TCP, for
  :data:`LOOP_SECONDS`; the p99 of |period − 16.67 ms|. Baseline, same run: a bare 60 Hz loop that
  sleeps until each absolute deadline and does nothing, measured the same way. ``extra``: missed
  deadlines, state age p99, start lateness p99, and the baseline's own lateness.
"""

from __future__ import annotations

import itertools
import math
import time

from host_sdk.joints import THREE_FINGER
from host_sdk.state import state_from_message
from protocol.host import FaultBits, FrameDecoder, JointMode, decode_message, encode_message
from protocol.host import messages as m
from tools.benchkit import Measurement, figure

LOOP_RATE_HZ = 60.0
"""The control loop's rate (hand-spec §5)."""

LOOP_SECONDS = 5.0
"""How long each loop runs, s."""

STREAM_RATE_HZ = 60.0
"""The hand's state stream rate (hand-spec §5)."""

FRAMES = 3000
"""Frames per timed pass (about 50 s of a 60 Hz stream)."""

REPEATS = 5
"""Timed passes per variant; the best pass is kept (the machine is shared and noisy)."""


def _state_message(i: int) -> m.HandState:
    def joint(k: int) -> m.JointState:
        return m.JointState(JointMode.POSITION, 10.0 + k + i % 7, 1.5, 120.0 + k, 31.5)

    palm = m.PalmState(
        FaultBits.NONE, (joint(0), joint(1)), (100.0, 120.0, 90.0, 80.0), 390.0, 1.25, -0.75
    )
    fingers = tuple(
        m.FingerState(
            slot,
            FaultBits.NONE,
            (joint(2 * slot), joint(2 * slot + 1)),
            (150.0, 210.0, 50.0, 60.0),
            (m.KnuckleContact(360.0, 3.2), m.KnuckleContact(110.0, -1.4)),
        )
        for slot in (1, 2, 3)
    )
    return m.HandState(1000 * i, i, 0b1111, palm, fingers)


def _stream(n: int) -> bytes:
    return b"".join(encode_message(_state_message(i), seq=i & 0xFFFF) for i in range(n))


def _best_rate(stream: bytes, n: int, build_user_objects: bool) -> float:
    best = 0.0
    chunk = 4096  # what the Hand reader reads per call
    for _ in range(REPEATS):
        decoder = FrameDecoder()
        count = 0
        t0 = time.perf_counter()
        for start in range(0, len(stream), chunk):
            for frame in decoder.feed(stream[start : start + chunk]):
                msg = decode_message(frame)
                if build_user_objects:
                    assert isinstance(msg, m.HandState)
                    state_from_message(msg, THREE_FINGER, 0.0)
                count += 1
        dt = time.perf_counter() - t0
        if count != n:
            raise RuntimeError(f"decoded {count} of {n} frames")
        best = max(best, n / dt)
    return best


@figure(
    "sdk_state_decode_per_s",
    unit="states/s",
    higher_is_better=True,
    aim="far above the 60 Hz stream; user objects cost a small share of decoding",
)
def sdk_state_decode_per_s() -> Measurement:
    """Full 3F state frames → HandState user objects per second vs. bare message decode."""
    stream = _stream(FRAMES)
    bare = _best_rate(stream, FRAMES, build_user_objects=False)
    full = _best_rate(stream, FRAMES, build_user_objects=True)
    user_object_us = (1.0 / full - 1.0 / bare) * 1e6
    return Measurement(
        value=full,
        baseline=bare,
        baseline_label="frame + message decode, no user objects",
        extra={
            "user_objects_us_per_state": user_object_us,
            "headroom_vs_60hz": full / STREAM_RATE_HZ,
            "frame_bytes": len(stream) / FRAMES,
        },
    )


def _bare_loop_jitter_ms(rate_hz: float, seconds: float) -> tuple[float, float]:
    """p99 of |period − nominal| and of start lateness, ms, of a loop doing nothing."""
    period = 1.0 / rate_hz
    t0 = time.perf_counter()
    deadline = t0
    starts: list[float] = []
    late: list[float] = []
    while True:
        now = time.perf_counter()
        if now - t0 >= seconds:
            break
        if now < deadline:
            time.sleep(deadline - now)
            now = time.perf_counter()
        late.append(now - deadline)
        starts.append(now)
        deadline += period
    jitter = sorted(abs((b - a) - period) for a, b in itertools.pairwise(starts))
    lateness = sorted(late)

    def p99(v: list[float]) -> float:
        # the ControlLoop's percentile (host_sdk.control_loop): rank ceil(0.99 n)
        return v[min(len(v) - 1, max(0, math.ceil(0.99 * len(v)) - 1))] * 1e3

    return p99(jitter), p99(lateness)


@figure(
    "control_loop_jitter_p99_ms",
    unit="ms",
    higher_is_better=False,
    aim="a 60 Hz ControlLoop against the real-time emulator keeps its period within a bare "
    "sleep loop's jitter plus a fraction of a millisecond",
)
def control_loop_jitter_p99_ms() -> Measurement:
    """ControlLoop period jitter p99 against dorahand-sim vs. a bare sleep-until-deadline loop."""
    from host_sdk import ControlLoop, Hand, JointCommand
    from host_sdk.state import HandState
    from tools.demo import start_emulator, stop_emulator

    def hold_l0_at_20(state: HandState) -> JointCommand:
        error = 20.0 - state.joints["L0"].position_deg
        return JointCommand.create("current", {"L0": max(-200.0, min(200.0, 15.0 * error))})

    proc, url = start_emulator(["--no-pty"], echo=False)
    try:
        with Hand.connect(url, client_name="bench") as hand:
            stats = ControlLoop(hand, hold_l0_at_20, rate_hz=LOOP_RATE_HZ).run(
                duration_s=LOOP_SECONDS
            )
            hand.stop()
        bare_jitter, bare_late = _bare_loop_jitter_ms(LOOP_RATE_HZ, LOOP_SECONDS)
    finally:
        stop_emulator(proc)
    return Measurement(
        value=stats.period_jitter_p99_ms,
        baseline=bare_jitter,
        baseline_label="bare 60 Hz sleep-until-deadline loop doing nothing",
        extra={
            "iterations": float(stats.iterations),
            "missed_deadlines": float(stats.missed_deadlines),
            "state_age_p99_ms": stats.state_age_p99_ms,
            "start_lateness_p99_ms": stats.start_lateness_p99_ms,
            "fn_time_p99_ms": stats.fn_time_p99_ms,
            "baseline_start_lateness_p99_ms": bare_late,
        },
    )
