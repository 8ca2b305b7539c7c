"""Figure ``protocol_can_codec``: CAN frames encoded + decoded per second with :mod:`protocol.can`.

Baseline: cantools, through the DBC generated from the same catalogue, on the same frames in the
same run (``encode_message`` with its default strict range checks, ``decode_message`` with
``decode_choices=False``). The frames are the golden vectors (every message and multiplexer value).
Extra: the ``construct`` layouts of :mod:`protocol.can.layouts` on the non-multiplexed frames,
beside ours on that same subset: the measurement behind the codec's choice of generated shifts.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

from tools.benchkit import Measurement, figure

ROUNDS = 5
MIN_ROUND_S = 0.12
"""Each of the ``ROUNDS`` measurements runs at least this long; the median is kept."""


def _rate(fn: Callable[[], None], frames: int) -> float:
    """Median frames/s of ``fn`` (which handles ``frames`` frames per call)."""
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
        rates.append(calls * frames / elapsed)
    return statistics.median(rates)


@figure("protocol_can_codec", unit="frames/s", higher_is_better=True, aim="> cantools")
def can_codec() -> Measurement:
    """Encode + decode of every golden CAN vector: protocol.can against cantools."""
    import cantools

    from protocol.can import decode, encode
    from protocol.can.dbc import dbc_string
    from protocol.can.layouts import construct_codecs
    from protocol.can.vectors import load

    vectors: list[Any] = load()
    frames = [(v["message"], v["node"], v["id"], v["signals"]) for v in vectors]
    db: Any = cantools.database.load_string(dbc_string(), database_format="dbc")
    by_id = {fid: db.get_message_by_frame_id(fid) for _, _, fid, _ in frames}
    theirs = [(by_id[fid], sig) for _, _, fid, sig in frames]

    def ours() -> None:
        for name, node, _, sig in frames:
            fid, data = encode(name, sig, node)
            decode(fid, data)

    def cantools_run() -> None:
        for msg, sig in theirs:
            msg.decode(msg.encode(sig), decode_choices=False)

    codecs = construct_codecs()
    plain = [(codecs[n], n, node, sig) for n, node, _, sig in frames if n in codecs]

    def construct_run() -> None:
        for codec, _, _, sig in plain:
            codec.decode(codec.encode(sig))

    def ours_plain() -> None:
        for _, name, node, sig in plain:
            fid, data = encode(name, sig, node)
            decode(fid, data)

    value = _rate(ours, len(frames))
    baseline = _rate(cantools_run, len(frames))
    return Measurement(
        value=value,
        baseline=baseline,
        baseline_label="cantools",
        extra={
            "construct_plain": _rate(construct_run, len(plain)),
            "ours_plain": _rate(ours_plain, len(plain)),
        },
    )
