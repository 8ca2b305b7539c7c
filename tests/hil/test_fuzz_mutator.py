"""The fuzzer's mutation engine: seeded, varied, and its inputs never break a decoder."""

from __future__ import annotations

from hil_tests.fuzz import FrameMutator, seed_frames
from protocol.errors import ProtocolError
from protocol.host import FrameDecoder, decode_message, messages


def test_same_seed_same_inputs_other_seed_other_inputs() -> None:
    a, b, c = FrameMutator(5), FrameMutator(5), FrameMutator(6)
    first = [a.next() for _ in range(300)]
    assert first == [b.next() for _ in range(300)]
    assert first != [c.next() for _ in range(300)]


def test_every_mutation_is_used_and_counted() -> None:
    mut = FrameMutator(1)
    for _ in range(3000):
        mut.next()
    assert sum(mut.counts.values()) == 3000
    assert len(mut.counts) == 15 and min(mut.counts.values()) > 100


def test_inputs_reach_every_decoder_outcome_without_raising() -> None:
    mut = FrameMutator(2)
    dec = FrameDecoder()
    payload_errors = 0
    for _ in range(4000):
        _, data = mut.next()
        for frame in dec.feed(data):
            try:
                decode_message(frame)
            except ProtocolError:
                payload_errors += 1
        dec.pop_rejected()
    c = dec.counters
    assert c.frames_ok and c.crc_errors and c.truncated and c.too_large
    assert c.bad_version and c.unknown_type and c.garbage_bytes and payload_errors
    assert dec.buffered <= 1036


def test_valid_inputs_never_move_the_hand_or_rewrite_it() -> None:
    mut = FrameMutator(3)
    types = {f[3] for f in mut.valid_seeds}
    assert messages.JointControl.TYPE not in types
    assert messages.ConfigWrite.TYPE not in types
    assert messages.SetNetwork.TYPE not in types
    assert messages.QueryReportRate.TYPE in types
    assert all(messages.REGISTRY[t].DIRECTION is messages.Direction.TO_HAND for t in types)
    assert len(seed_frames()) > 50
