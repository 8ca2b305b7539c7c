"""Malformed input, from the golden vectors (``protocol/vectors/host.json``) and a few streams.

Each malformed vector becomes one check. What the device must do follows from the vector:

* ``reject`` names a code: the device answers the frame (seq 1) with a Reject of that code;
* ``reject`` is null and the stream decoder delivers no frame: the frame cannot be trusted and
  is dropped silently;
* ``reject`` is null and a frame *is* delivered (``trailing_bytes``: a valid frame followed by a
  stray byte): the frame is answered as usual.

In every case nothing moves that was not asked to, and the same session then still answers a
request (the device resynchronised). The checks hold the lease, so a device that tested the lease
before the payload would still answer the same code.
"""

from __future__ import annotations

import random
import time
from typing import Any

from host_sdk.conformance.checks._motion import assert_unmoved, settle, snapshot
from host_sdk.conformance.registry import CheckFailed, Context, check, describe
from protocol.host import MAGIC, RejectCode, encode_message
from protocol.host import messages as m
from protocol.host.vectors import load

GRACE_S = 0.02
"""After the probe's answer, how long late answers to the malformed frame are still awaited, s."""

VECTOR_SEQ = 1
"""The sequence number every malformed golden vector carries."""

BYTE_GAP_S = 0.001
"""Pause between the single-byte writes of ``byte_at_a_time``, s (frames straddle reads)."""

GARBAGE_BYTES = 4096
GARBAGE_SEED = 7


def _expected(vector: dict[str, Any]) -> tuple[str, RejectCode | None, bool]:
    """(description, reject code, answered normally) for a malformed vector."""
    code = vector["reject"]
    if code is not None:
        return f"Reject {code}", RejectCode[code], False
    if vector["stream"].get("frames_ok"):
        return "the frame in it answered as usual", None, True
    return "no answer (the frame cannot be trusted)", None, False


def _run_vector(ctx: Context, vector: dict[str, Any]) -> str:
    frame = bytes.fromhex(vector["frame"])
    expected, code, normal = _expected(vector)
    link = ctx.link
    before = snapshot(settle(link, 2.0))
    link.drop_replies()
    link.send_raw(frame)
    probe = ctx.probe()
    time.sleep(GRACE_S)
    answers = link.replies_to(VECTOR_SEQ)
    msg_type = frame[3] if len(frame) > 3 else -1
    if code is not None:
        rejects = [a for a in answers if isinstance(a, m.Reject)]
        if len(answers) != 1 or not rejects:
            raise CheckFailed(", ".join(map(describe, answers)) or "no answer", expected)
        rej = rejects[0]
        if rej.code is not code or rej.ref_type != msg_type:
            raise CheckFailed(
                f"Reject {rej.code.name} for type {rej.ref_type:#04x}",
                f"{expected} for type {msg_type:#04x}",
            )
        observed = f"Reject {rej.code.name} ({rej.reason!r})"
    elif normal:
        if len(answers) != 1 or isinstance(answers[0], m.Reject):
            raise CheckFailed(", ".join(map(describe, answers)) or "no answer", expected)
        observed = f"answered by {describe(answers[0])}"
    else:
        if answers:
            raise CheckFailed(", ".join(map(describe, answers)), expected)
        observed = "dropped silently"
    if msg_type == m.SetReportRate.TYPE:  # trailing_bytes really set 30 Hz: put it back
        ctx.reply(m.SetReportRate(ctx.welcome.report_rate_hz))
    after = link.next_state(1.0)
    if after is None:
        raise CheckFailed("the state stream stopped", "the stream goes on")
    unmoved = assert_unmoved(before, snapshot(after), vector["malformed"])
    return f"{observed}; {probe}; {unmoved}"


def _register(vector: dict[str, Any]) -> None:
    name = vector["malformed"]
    expected, _, _ = _expected(vector)

    def run(ctx: Context) -> str:
        return _run_vector(ctx, vector)

    check(
        "malformed",
        name,
        f"golden vector {name} ({vector['error']}): {expected}; the session keeps working",
        expected,
    )(run)


for _vector in load():
    if "malformed" in _vector:
        _register(_vector)


@check(
    "malformed",
    "garbage",
    f"{GARBAGE_BYTES} random bytes (no frame start) are skipped without an answer",
)
def garbage(ctx: Context) -> str:
    rng = random.Random(GARBAGE_SEED)
    data = bytes(rng.randrange(256) for _ in range(GARBAGE_BYTES)).replace(MAGIC, b"\x00\x00")
    data = data.replace(MAGIC[:1], b"\x00")
    link = ctx.link
    before = snapshot(settle(link, 2.0))
    seq = link.next_seq()
    link.send_raw(data)
    probe = ctx.probe()
    if link.replies_to(seq):
        raise CheckFailed("an answer to garbage", "no answer")
    after = link.next_state(1.0)
    if after is None:
        raise CheckFailed("the state stream stopped", "the stream goes on")
    return f"{probe}; " + assert_unmoved(before, snapshot(after), "garbage")


@check(
    "malformed",
    "garbage_then_frame",
    "A valid request right after garbage that contains frame starts is answered",
)
def garbage_then_frame(ctx: Context) -> str:
    rng = random.Random(GARBAGE_SEED + 1)
    junk = bytearray(rng.randrange(256) for _ in range(512))
    for at in range(0, len(junk) - 2, 37):  # sprinkle magic bytes: false frame starts
        junk[at : at + 2] = MAGIC
    link = ctx.link
    seq = link.next_seq()
    link.send_raw(bytes(junk) + encode_message(m.QueryProductType(), seq))
    got = link.wait_reply(seq, ctx.reply_timeout_s)
    if not isinstance(got, m.ProductTypeReply):
        raise CheckFailed(describe(got), "ProductTypeReply")
    return "answered after 512 bytes of garbage with 14 false frame starts"


@check(
    "malformed",
    "byte_at_a_time",
    "A request written one byte at a time is answered (frames may straddle reads)",
)
def byte_at_a_time(ctx: Context) -> str:
    link = ctx.link
    seq = link.next_seq()
    frame = encode_message(m.QueryMainVersion(), seq)
    # One paced write: the link's heartbeats wait until the whole frame is out (one sent
    # between two of its bytes would corrupt it, and rightly go unanswered).
    link.send_raw_paced(frame, chunk_bytes=1, gap_s=BYTE_GAP_S)
    got = link.wait_reply(seq, ctx.reply_timeout_s)
    if not isinstance(got, m.MainVersion):
        raise CheckFailed(describe(got), "MainVersion")
    return f"{len(frame)} single-byte writes; MainVersion answered"
