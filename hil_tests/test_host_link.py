"""Host link robustness: garbage, bad CRCs, wrong versions, oversized frames, out-of-range values.

Each malformed golden vector (protocol/vectors/host.json) is rejected with its code or skipped as
the protocol defines; nothing moves; and the same session keeps working — checked here as one
long hostile stream on one connection (the conformance runner checks each vector on its own).
On the emulator, a noisy link (bit errors on the SDK's own connection) costs requests but never
the session.
"""

from __future__ import annotations

import random
import time
from collections import Counter

from hil_tests.helpers import POSITION_PRECISION_DEG
from host_sdk.conformance.checks._motion import hold_here, settle, snapshot
from host_sdk.conformance.link import RawLink
from host_sdk.errors import CommandTimeout, DoraHandError
from host_sdk.hand import Hand
from protocol.host import MAGIC, JointMode
from protocol.host import messages as m
from protocol.host.vectors import load

SEED = 11


def _hostile_stream() -> tuple[bytes, Counter[str], int]:
    """The malformed vectors with garbage between them; the reject codes they must produce and
    the number of frames that are answered normally (Ack)."""
    rng = random.Random(SEED)
    data = bytearray()
    codes: Counter[str] = Counter()
    acks = 0
    for v in load():
        if "malformed" not in v:
            continue
        if v["malformed"] in ("truncated_payload", "truncated_header"):
            continue  # their end is decided by the next frame: covered by the conformance runner
        data += bytes.fromhex(v["frame"])
        junk = bytearray(rng.randbytes(rng.randint(1, 40)))
        junk = junk.replace(MAGIC[:1], b"\x00")
        data += junk
        if v["reject"] is not None:
            codes[v["reject"]] += 1
        elif v["stream"].get("frames_ok"):
            acks += 1
    return bytes(data), codes, acks


def test_hostile_stream_is_refused_and_session_survives(hand_url, hil_metric) -> None:
    with RawLink.open(hand_url, name="hil-hostile") as link:
        assert isinstance(link.hello(), m.Welcome)
        assert isinstance(link.request(m.LeaseTakeOver("hil-hostile")), m.Ack)
        link.heartbeats.set()
        state = settle(link, 4.0)
        hold_here(link, state, 1.0)
        before = snapshot(settle(link, 3.0))
        data, codes, acks = _hostile_stream()
        link.drop_replies()
        rejects_before = link.received["Reject"]
        # odd-sized writes (frames straddle reads), with no heartbeat between them
        link.send_raw_paced(data, chunk_bytes=97)
        probe = link.request(m.QueryProductType(), 2.0)
        assert isinstance(probe, m.ProductTypeReply), f"the session died: {probe}"
        time.sleep(0.05)
        answers = link.replies_to(1)
        got = Counter(a.code.name for a in answers if isinstance(a, m.Reject))
        got_acks = sum(isinstance(a, m.Ack) for a in answers)
        hil_metric("hostile bytes sent", len(data), "B")
        hil_metric("rejects", link.received["Reject"] - rejects_before)
        assert got == codes, f"reject codes {dict(got)}, expected {dict(codes)}"
        assert got_acks == acks
        link.request(m.SetReportRate(60))  # trailing_bytes carried a valid SetReportRate(30)
        after = link.next_state(1.0)
        assert after is not None
        moved = {
            k: (a[1], after_v[1])
            for k, a in before.items()
            if (after_v := snapshot(after).get(k)) is not None
            and (a[0] != after_v[0] or abs(a[1] - after_v[1]) > 5 * POSITION_PRECISION_DEG)
        }
        assert not moved, f"joints moved after the hostile stream: {moved}"
        # The same session still commands the hand.
        finger = next(f for f in after.fingers)
        target = m.JointTarget(finger.slot, 0, JointMode.POSITION, 10.0)
        assert isinstance(link.request(m.JointControl((target,))), m.Ack)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            s = link.next_state(0.5)
            f = s.finger(finger.slot) if s is not None else None
            if f is not None and abs(f.joints[0].position_deg - 10.0) < 0.5:
                break
        else:
            raise AssertionError("the commanded joint did not move after the hostile stream")


def test_noisy_link_costs_requests_not_the_session(hand, sim, hil_metric) -> None:
    corruptor = sim.corrupt_host_link("tcp", bit_error_rate=2e-4, duration_s=None)
    outcomes: Counter[str] = Counter()
    try:
        for _ in range(60):
            try:
                hand.report_rate()
                outcomes["answered"] += 1
            except CommandTimeout:
                outcomes["timed out"] += 1
            except DoraHandError as exc:  # a Reject of a corrupted (but decodable) frame
                outcomes[type(exc).__name__] += 1
    finally:
        sim.clear_host_link()
    hil_metric("requests on a noisy link", dict(outcomes))
    hil_metric("bits flipped", getattr(corruptor, "flipped", "?"))
    assert outcomes["answered"] > 0
    # Clean again: the same session answers every request.
    for _ in range(20):
        assert hand.report_rate() == 60
    assert isinstance(hand, Hand) and hand.connected
