"""The host link's framing: layout, strict decoding and the resynchronising stream decoder."""

from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.errors import (
    CrcError,
    FrameError,
    FrameTooLarge,
    ProtocolError,
    UnknownMessage,
    UnsupportedVersion,
)
from protocol.host import (
    HEADER_SIZE,
    MAGIC,
    MAX_FRAME,
    MAX_PAYLOAD,
    PROTOCOL_VERSION,
    Frame,
    FrameDecoder,
    decode_frame,
    encode_frame,
    encode_message,
    messages,
)
from protocol.host.framing import HEADER_LAYOUT, crc16

KNOWN = frozenset(messages.REGISTRY)


def _frame(seq: int = 1, payload: bytes = b"\x1e", msg_type: int = 0x29) -> bytes:
    return encode_frame(msg_type, seq, payload)


def test_crc_is_ccitt_false() -> None:
    assert crc16(b"123456789") == 0x29B1


def test_frame_layout_byte_by_byte() -> None:
    data = encode_frame(0x29, 0x1234, b"\x1e")
    assert data[:2] == MAGIC == b"\xa5\x5a"
    assert data[2] == PROTOCOL_VERSION
    assert data[3] == 0x29
    assert data[4:6] == b"\x34\x12"
    assert data[6:8] == b"\x01\x00"
    assert int.from_bytes(data[8:10], "little") == crc16(data[:8])
    assert data[10:11] == b"\x1e"
    assert int.from_bytes(data[11:13], "little") == crc16(data[:11])
    assert len(data) == HEADER_SIZE + 1 + 2
    head = HEADER_LAYOUT.parse(data[:HEADER_SIZE])
    assert (head.version, head.type, head.seq, head.length) == (1, 0x29, 0x1234, 1)


def test_decode_frame_round_trip() -> None:
    data = encode_frame(0x50, 65535, bytes(range(200)))
    assert decode_frame(data) == Frame(0x50, 65535, bytes(range(200)))


def test_encode_frame_refuses_what_decoders_refuse() -> None:
    with pytest.raises(FrameTooLarge):
        encode_frame(0x50, 0, bytes(MAX_PAYLOAD + 1))
    with pytest.raises(FrameError):
        encode_frame(0x50, 65536, b"")
    with pytest.raises(FrameError):
        encode_frame(256, 0, b"")
    assert len(encode_frame(0x50, 0, bytes(MAX_PAYLOAD))) == MAX_FRAME


@pytest.mark.parametrize(
    ("mutate", "error"),
    [
        (lambda f: b"\x00" + f[1:], FrameError),
        (lambda f: f[:6], FrameError),
        (lambda f: f[:8] + bytes([f[8] ^ 1]) + f[9:], CrcError),
        (lambda f: f[:-1] + bytes([f[-1] ^ 0x80]), CrcError),
        (lambda f: f[:-1], FrameError),
        (lambda f: f + b"\x00", FrameError),
    ],
)
def test_decode_frame_errors(mutate, error) -> None:
    with pytest.raises(error):
        decode_frame(mutate(_frame()))


def test_decode_frame_version_size_and_type() -> None:
    with pytest.raises(UnsupportedVersion):
        decode_frame(encode_frame(0x29, 0, b"\x1e", version=2))
    head = MAGIC + bytes([1, 0x50]) + (0).to_bytes(2, "little") + (2000).to_bytes(2, "little")
    with pytest.raises(FrameTooLarge):
        decode_frame(head + crc16(head).to_bytes(2, "little"))
    with pytest.raises(UnknownMessage):
        decode_frame(encode_frame(0xEE, 0, b""), known_types=KNOWN)


def test_stream_skips_garbage_and_finds_every_frame() -> None:
    frames = [_frame(seq) for seq in range(5)]
    stream = b"noise" + frames[0] + b"\xa5\x5a\x01" + frames[1] + frames[2] + b"\xa5" + frames[3]
    stream += frames[4] + b"tail"
    dec = FrameDecoder()
    got = dec.feed(stream)
    assert [f.seq for f in got] == [0, 1, 2, 3, 4]
    assert dec.counters.frames_ok == 5
    assert dec.counters.garbage_bytes == len(b"noise") + 3 + 1 + len(b"tail")
    assert dec.counters.crc_errors == dec.counters.truncated == 0


def test_bad_crc_is_counted_and_the_next_frame_found() -> None:
    bad = bytearray(_frame(1, b"\x1e\x00\x00"))
    bad[11] ^= 0xFF
    dec = FrameDecoder()
    got = dec.feed(_frame(0) + bytes(bad) + _frame(2))
    assert [f.seq for f in got] == [0, 2]
    assert dec.counters.crc_errors == 1
    assert dec.counters.seq_gaps == 1


def test_truncated_frame_is_counted_and_the_next_frame_found() -> None:
    dec = FrameDecoder()
    got = dec.feed(_frame(0) + _frame(1, bytes(40))[:25] + _frame(2))
    assert [f.seq for f in got] == [0, 2]
    assert dec.counters.truncated == 1
    assert dec.buffered == 0


@pytest.mark.parametrize("cut", [1, 2, 3])
def test_a_frame_cut_just_short_does_not_hide_the_next_one(cut: int) -> None:
    # the next frame's magic starts at the cut frame's last declared bytes (found by the fuzzer)
    first = _frame(1, bytes(20))
    dec = FrameDecoder()
    got = dec.feed(first[:-cut] + _frame(2) + _frame(3))
    assert [f.seq for f in got] == [2, 3]
    assert dec.counters.truncated == 1


def test_truncated_frame_then_a_longer_frame() -> None:
    # the cut frame declares 5 bytes; the next frame is longer than what is left of it
    dec = FrameDecoder()
    got = dec.feed(_frame(0, bytes(5))[:12] + _frame(1, bytes(300)))
    assert [f.seq for f in got] == [1]
    assert dec.counters.truncated == 1


def test_too_large_and_bad_version_and_unknown_type() -> None:
    head = MAGIC + bytes([1, 0x50]) + (0).to_bytes(2, "little") + (5000).to_bytes(2, "little")
    big = head + crc16(head).to_bytes(2, "little")
    dec = FrameDecoder()
    got = dec.feed(
        big + encode_frame(0x29, 1, b"\x1e", version=9) + encode_frame(0xEE, 2, b"") + _frame(3)
    )
    assert [f.seq for f in got] == [3]
    c = dec.counters
    assert (c.too_large, c.bad_version, c.unknown_type, c.frames_ok) == (1, 1, 1, 1)
    rejected = dec.pop_rejected()
    assert [(r.seq, type(r.error)) for r in rejected] == [
        (1, UnsupportedVersion),
        (2, UnknownMessage),
    ]
    assert dec.pop_rejected() == []


def test_byte_at_a_time_equals_all_at_once() -> None:
    stream = b"x" * 7 + b"".join(_frame(s, bytes(s * 10)) for s in range(10))
    whole = FrameDecoder().feed(stream)
    dec = FrameDecoder()
    pieces = [f for b in stream for f in dec.feed(bytes([b]))]
    assert pieces == whole
    assert len(whole) == 10


def test_flush_counts_a_partial_frame_as_truncated() -> None:
    dec = FrameDecoder()
    assert dec.feed(_frame(0)[:-3]) == []
    assert dec.buffered > 0
    dec.flush()
    assert dec.counters.truncated == 1
    assert dec.buffered == 0


def test_a_large_feed_is_processed_in_bounded_chunks() -> None:
    frames = [_frame(s & 0xFFFF, bytes(MAX_PAYLOAD)) for s in range(20)]
    dec = FrameDecoder()
    got = dec.feed(b"".join(frames))
    assert len(got) == 20
    assert dec.buffered <= MAX_FRAME


_no_magic = st.binary(max_size=64).filter(lambda b: MAGIC not in b and not b.endswith(b"\xa5"))


@settings(max_examples=150, deadline=None)
@given(
    st.lists(
        st.tuples(_no_magic, st.integers(0, 0xFF), st.binary(max_size=300)),
        min_size=1,
        max_size=8,
    ),
    st.integers(1, 64),
)
def test_every_frame_is_recovered_from_garbage(chunks, step) -> None:
    stream = b""
    expected = []
    for i, (garbage, msg_type, payload) in enumerate(chunks):
        stream += garbage + encode_frame(msg_type, i, payload)
        expected.append(Frame(msg_type, i, payload))
    dec = FrameDecoder(known_types=frozenset(range(256)))
    got = [f for k in range(0, len(stream), step) for f in dec.feed(stream[k : k + step])]
    assert got == expected
    assert dec.counters.garbage_bytes == sum(len(g) for g, _, _ in chunks)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.binary(max_size=400), max_size=10))
def test_arbitrary_bytes_never_raise_and_memory_stays_bounded(chunks) -> None:
    dec = FrameDecoder(known_types=frozenset(range(256)))
    for chunk in chunks:
        for frame in dec.feed(chunk):
            # anything delivered really is a valid frame
            assert decode_frame(encode_frame(frame.type, frame.seq, frame.payload)) == frame
        assert dec.buffered <= MAX_FRAME


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=64), st.binary(max_size=64))
def test_arbitrary_bytes_around_a_frame(prefix, suffix) -> None:
    dec = FrameDecoder(known_types=frozenset(range(256)))
    data = prefix + _frame(7) + suffix
    frames = dec.feed(data)
    assert dec.buffered <= MAX_FRAME
    if MAGIC not in prefix and not prefix.endswith(b"\xa5"):
        assert Frame(0x29, 7, b"\x1e") in frames


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=80))
def test_decode_frame_raises_only_protocol_errors(data) -> None:
    with contextlib.suppress(ProtocolError):
        decode_frame(data, known_types=KNOWN)


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=1, max_size=40), st.integers(0, 60))
def test_mutated_frames_raise_only_protocol_errors(junk, at) -> None:
    frame = encode_message(messages.SetReportRate(30), 5)
    at = min(at, len(frame))
    data = frame[:at] + junk + frame[at + len(junk) :]
    with contextlib.suppress(ProtocolError):
        decode_frame(data, known_types=KNOWN)
