"""The DBC made from the catalogue, read back by cantools: an independent decoder checks ours."""

from typing import Any

import cantools
import pytest
from hypothesis import given, settings

from protocol.can import MESSAGES, decode, encode
from protocol.can.dbc import dbc_message_name, dbc_string
from protocol.can.vectors import load

from .test_can_codec import frames


@pytest.fixture(scope="module")
def db() -> Any:
    return cantools.database.load_string(dbc_string(), database_format="dbc", strict=True)


def test_every_frame_of_the_catalogue_is_in_the_dbc(db) -> None:
    expected = {
        m.frame_id(n): dbc_message_name(m, n)
        for m in MESSAGES
        for n in ((None,) if m.broadcast else m.nodes)
    }
    assert {msg.frame_id: msg.name for msg in db.messages} == expected
    assert all(not msg.is_extended_frame and msg.length <= 8 for msg in db.messages)
    assert db.get_message_by_name("TELEMETRY_POS_3").senders == ["FINGER_3"]
    assert db.get_message_by_name("COMMAND_2").senders == ["MAIN"]


def test_dbc_units_scales_and_value_tables(db) -> None:
    pos = db.get_message_by_frame_id(0x081)
    angle = pos.get_signal_by_name("angle_j0")
    assert (angle.scale, angle.unit, angle.is_signed, angle.length) == (0.01, "deg", True, 16)
    mode = db.get_message_by_frame_id(0x031).get_signal_by_name("mode")
    assert mode.is_multiplexer and mode.choices[0] == "POSITION" and mode.choices[3] == "FORCE"
    f32 = db.get_message_by_frame_id(0x581).get_signal_by_name("value_f32")
    assert f32.is_float


def test_every_golden_vector_decodes_the_same_in_cantools_and_protocol(db) -> None:
    vectors: list[Any] = load()
    assert {v["message"] for v in vectors} == {m.name for m in MESSAGES}
    for v in vectors:
        data = bytes.fromhex(v["data"])
        theirs = db.decode_message(v["id"], data, decode_choices=False)
        ours = decode(v["id"], data)
        assert theirs == v["signals"], v
        assert ours.signals == v["signals"], v
        assert (ours.name, ours.node) == (v["message"], v["node"])
        assert encode(v["message"], v["signals"], v["node"]) == (v["id"], data)
        assert db.encode_message(v["id"], v["signals"]) == data


@given(frames())
@settings(max_examples=300, deadline=None)
def test_cantools_agrees_with_every_frame_we_encode(frame) -> None:
    m, node, signals = frame
    frame_id, data = encode(m.name, signals, node)
    db = _DB
    assert db.decode_message(frame_id, data, decode_choices=False) == signals
    assert db.encode_message(frame_id, signals) == data


_DB: Any = cantools.database.load_string(dbc_string(), database_format="dbc")
