"""A request the conformance link writes in pieces reaches the device whole, heartbeats or not.

Regression: ``malformed.byte_at_a_time`` wrote its QueryMainVersion one byte per ``send_raw``
call while the link's heartbeat thread was running, so about one run in three a Heartbeat frame
landed between two bytes of the request. The device's decoder then (rightly) took the request's
first bytes for garbage and the request was never answered ("no answer (expected MainVersion)").
"""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest

import host_sdk.conformance.link as link_module
from host_sdk.conformance.checks.malformed import byte_at_a_time
from host_sdk.conformance.link import RawLink
from host_sdk.conformance.registry import CheckFailed, Context
from host_sdk.errors import ConnectionLost
from host_sdk.transports import MemoryTransport
from protocol.host import FrameDecoder, decode_message, encode_message, messages

FAST_HEARTBEAT_S = 0.0005
"""A heartbeat period far below the 1 ms byte pacing: without the fix a beat lands inside the
frame on almost every run."""


class _AnsweringDevice:
    """The device end of an in-memory link: decodes with the protocol's own stream decoder and
    answers every intact QueryMainVersion; counts what else it saw."""

    def __init__(self, transport: MemoryTransport) -> None:
        self.transport = transport
        self.decoder = FrameDecoder()
        self.heartbeats = 0
        self._seq = 0
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            try:
                data = self.transport.read(4096, timeout=0.05)
            except ConnectionLost:
                return
            for frame in self.decoder.feed(data):
                msg = decode_message(frame)
                if isinstance(msg, messages.Heartbeat):
                    self.heartbeats += 1
                elif isinstance(msg, messages.QueryMainVersion):
                    reply = messages.MainVersion(ref_seq=frame.seq, version="1.0.0")
                    self.transport.write(encode_message(reply, self._seq))
                    self._seq += 1

    def close(self) -> None:
        self.transport.close()
        self._thread.join(1.0)


Linked = tuple[RawLink, _AnsweringDevice]


@pytest.fixture
def beating_link(monkeypatch: pytest.MonkeyPatch) -> Iterator[Linked]:
    monkeypatch.setattr(link_module, "HEARTBEAT_PERIOD_S", FAST_HEARTBEAT_S)
    host_end, device_end = MemoryTransport.pair()
    device = _AnsweringDevice(device_end)
    link = RawLink(host_end, name="split-writes")
    link.heartbeats.set()
    try:
        yield link, device
    finally:
        link.close()
        device.close()


def _context(link: RawLink) -> Context:
    welcome = messages.Welcome(
        ref_seq=0,
        protocol_version=1,
        product=messages.ProductType.HAND_3F,
        main_version="1.0.0",
        max_payload=1024,
        report_rate_hz=60,
        present_mask=0b1111,
        lease=messages.LeaseRole.HOLDER,
    )
    return Context(url="memory://", link=link, welcome=welcome, reply_timeout_s=1.0)


def test_byte_at_a_time_check_passes_while_heartbeats_run(beating_link: Linked) -> None:
    link, device = beating_link
    ctx = _context(link)
    for _ in range(3):
        try:
            byte_at_a_time(ctx)
        except CheckFailed as exc:
            pytest.fail(f"the byte-at-a-time request was not answered: {exc}")
    assert device.heartbeats > 0, "the heartbeats must really run during the check"
    assert device.decoder.counters.garbage_bytes == 0
    assert device.decoder.counters.truncated == 0


def test_paced_write_is_received_exactly_and_heartbeats_resume(beating_link: Linked) -> None:
    link, device = beating_link
    seq = link.next_seq()
    frame = encode_message(messages.QueryMainVersion(), seq)
    link.send_raw_paced(frame, chunk_bytes=1, gap_s=0.001)
    reply = link.wait_reply(seq, 1.0)
    assert isinstance(reply, messages.MainVersion)
    beats = device.heartbeats
    assert link.next_state(0.05) is None  # just wait 50 ms: heartbeats go on after the write
    assert device.heartbeats > beats
    assert device.decoder.counters.garbage_bytes == 0


@pytest.mark.parametrize(("chunk_bytes", "gap_s"), [(0, 0.0), (1, -0.001)])
def test_paced_write_refuses_bad_pacing(
    beating_link: Linked, chunk_bytes: int, gap_s: float
) -> None:
    link, _ = beating_link
    with pytest.raises(ValueError):
        link.send_raw_paced(b"\xa5\x5a", chunk_bytes=chunk_bytes, gap_s=gap_s)
