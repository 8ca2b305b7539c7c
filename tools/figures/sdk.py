"""Benchmark figures of the host SDK.

- ``sdk_state_decode_per_s``: full 3F state-stream frames (palm + three fingers) turned into user
  :class:`host_sdk.state.HandState` objects per second — frame resynchronising decode, message
  decode and the user objects, as the ``Hand`` reader thread does it. Baseline, same run: the same
  frames decoded to protocol messages only (no user objects), so the ratio is the share of the
  decode budget the user objects leave (below 1 by construction); ``extra`` gives the per-state
  cost of the user objects and the headroom over the hand's 60 Hz stream.
"""

from __future__ import annotations

import time

from host_sdk.joints import THREE_FINGER
from host_sdk.state import state_from_message
from protocol.host import FaultBits, FrameDecoder, JointMode, decode_message, encode_message
from protocol.host import messages as m
from tools.benchkit import Measurement, figure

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
