"""The committed host-link golden vectors match the message set, and both decoders meet them."""

from __future__ import annotations

from typing import Any

import pytest

from protocol.errors import ProtocolError
from protocol.host import FrameDecoder, decode_message, encode_message, messages
from protocol.host.codes import RejectCode
from protocol.host.vectors import (
    VECTORS_PATH,
    decode_vector_frame,
    error_class,
    fields_of,
    from_fields,
    load,
    main,
    render,
)

VECTORS: list[Any] = load()
VALID = [v for v in VECTORS if "message" in v]
MALFORMED = [v for v in VECTORS if "malformed" in v]


def test_vectors_file_is_up_to_date() -> None:
    assert VECTORS_PATH.read_text(encoding="utf-8") == render(), (
        "protocol/vectors/host.json is out of date: run python -m protocol.host.vectors"
    )
    assert main(["--check"]) == 0


def test_every_message_type_has_a_vector() -> None:
    assert {v["message"] for v in VALID} == {c.__name__ for c in messages.REGISTRY.values()}
    for v in VALID:
        assert messages.REGISTRY[v["type"]].__name__ == v["message"]


@pytest.mark.parametrize("vector", VALID, ids=lambda v: f"{v['message']}-{v['seq']}")
def test_valid_vector_decodes_to_its_fields_and_encodes_back(vector) -> None:
    frame = bytes.fromhex(vector["frame"])
    msg = decode_vector_frame(frame)
    assert type(msg).__name__ == vector["message"]
    assert fields_of(msg) == vector["fields"]
    built = from_fields(type(msg), vector["fields"])
    assert built == msg
    assert encode_message(built, vector["seq"]) == frame
    got = FrameDecoder().feed(frame)
    assert len(got) == 1 and got[0].seq == vector["seq"]
    assert decode_message(got[0]) == msg


@pytest.mark.parametrize("vector", MALFORMED, ids=lambda v: v["malformed"])
def test_malformed_vector_raises_its_error(vector) -> None:
    frame = bytes.fromhex(vector["frame"])
    with pytest.raises(ProtocolError) as info:
        decode_vector_frame(frame)
    assert type(info.value) is error_class(vector["error"])
    if vector["reject"] is not None:
        RejectCode[vector["reject"]]
    dec = FrameDecoder()
    dec.feed(frame)
    dec.flush()
    assert {k: v for k, v in dec.counters.as_dict().items() if v} == vector["stream"]


def test_malformed_vectors_cover_each_frame_error() -> None:
    errors = {v["error"] for v in MALFORMED}
    assert errors >= {
        "CrcError",
        "FrameError",
        "FrameTooLarge",
        "UnsupportedVersion",
        "UnknownMessage",
        "PayloadError",
        "RangeError",
        "ModeNotSupported",
    }


def test_concatenated_vectors_decode_as_one_stream() -> None:
    stream = b"".join(bytes.fromhex(v["frame"]) for v in VECTORS)
    dec = FrameDecoder()
    frames = dec.feed(stream)
    assert dec.counters.frames_ok >= len(VALID)
    names = [type(decode_message(f)).__name__ for f in frames[: len(VALID)]]
    assert names == [v["message"] for v in VALID]
