"""Figure ``protocol_host_codec``: host-link state frames of a 3-finger hand, encoded + decoded /s.

One round is the whole path a state sample takes: ``encode_message`` (validate, quantise, build
the payload with the compiled construct layout, frame it with both CRCs), then
``FrameDecoder.feed`` (resynchronising stream decoder) and ``decode_message`` (parse, validate,
build the frozen dataclasses). The state is a 3F hand: palm plus fingers 1–3, every field set.

Baseline, in the same run: the identical path with the *uncompiled* construct layouts (construct's
interpreter), i.e. the cost the compilation saves. Extras: a JSON round trip of the same state
(``json.dumps``/``loads`` of its field dictionary and rebuilding the dataclasses, no framing),
the framing alone (encode_frame + feed of the payload, no message codec), and the frame size.
"""

from __future__ import annotations

import json
import statistics
import time
from collections.abc import Callable

from tools.benchkit import Measurement, figure

ROUNDS = 5
MIN_ROUND_S = 0.15
"""Each of the ``ROUNDS`` measurements runs at least this long; the median is kept."""


def _rate(fn: Callable[[], None]) -> float:
    """Median calls/s of ``fn``."""
    rates = []
    for _ in range(ROUNDS):
        calls = 0
        t0 = time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - t0
            if elapsed >= MIN_ROUND_S:
                break
        rates.append(calls / elapsed)
    return statistics.median(rates)


@figure("protocol_host_codec", unit="frames/s", higher_is_better=True, aim="> uncompiled")
def host_codec() -> Measurement:
    """Encode + frame + stream-decode + decode of a 3F HandState frame."""
    from protocol.host import FrameDecoder, decode_message, encode_frame, encode_message
    from protocol.host import messages as m
    from protocol.host.vectors import examples, fields_of, from_fields

    state = next(
        msg for _, msg in examples() if isinstance(msg, m.HandState) and len(msg.fingers) == 3
    )
    decoder = FrameDecoder()
    seq = [0]

    def ours() -> None:
        seq[0] = (seq[0] + 1) & 0xFFFF
        frames = decoder.feed(encode_message(state, seq[0]))
        if decode_message(frames[0]) != state:
            raise AssertionError("round trip changed the state")

    layout = m.HandState.layout()  # construct's interpreter, same layout

    def uncompiled() -> None:
        seq[0] = (seq[0] + 1) & 0xFFFF
        data = encode_frame(m.HandState.TYPE, seq[0], bytes(layout.build(state.to_raw())))
        frame = decoder.feed(data)[0]
        if m.HandState.from_raw(layout.parse(frame.payload)) != state:
            raise AssertionError("round trip changed the state")

    def json_run() -> None:
        text = json.dumps(fields_of(state))
        if from_fields(m.HandState, json.loads(text)) != state:
            raise AssertionError("JSON round trip changed the state")

    payload = m.encode(state)

    def framing_only() -> None:
        seq[0] = (seq[0] + 1) & 0xFFFF
        decoder.feed(encode_frame(m.HandState.TYPE, seq[0], payload))

    value = _rate(ours)
    baseline = _rate(uncompiled)
    return Measurement(
        value=value,
        baseline=baseline,
        baseline_label="same path, uncompiled construct",
        extra={
            "json_roundtrip_per_s": _rate(json_run),
            "framing_only_per_s": _rate(framing_only),
            "frame_bytes": float(len(encode_message(state, 0))),
            "json_bytes": float(len(json.dumps(fields_of(state)))),
        },
    )
