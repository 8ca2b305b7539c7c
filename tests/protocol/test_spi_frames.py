"""SPI transfers main board ↔ pico: layout, CRC-8, ranges, vectors, robustness."""

from __future__ import annotations

import contextlib
import itertools
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import errors
from protocol.errors import CrcError, FrameError, ProtocolError, RangeError
from protocol.host.enums import FaultBits, JointMode
from protocol.host.strategies import for_spec
from protocol.spi import (
    TRANSFER_SIZE,
    CommandFlags,
    PalmJointCommand,
    PalmJointStatus,
    PicoCommand,
    PicoState,
    PicoStatus,
    crc8,
    decode_command,
    decode_status,
    encode,
    idle_command,
)
from protocol.spi.doc import markdown_section
from protocol.spi.vectors import VECTORS_PATH, load, main, render

VECTORS: list[Any] = load()


def test_crc8_is_sae_j1850() -> None:
    assert crc8(b"123456789") == 0x4B


def test_every_one_and_two_bit_error_in_a_transfer_is_caught() -> None:
    joint = PalmJointStatus(JointMode.POSITION, 1.0, 2.0, 3)
    status = PicoStatus(
        2, 1, PicoState.RUNNING, 0, FaultBits.NONE, (joint, joint), (1, 2, 3, 4), (30, 31)
    )
    data = encode(status)
    value = int.from_bytes(data, "big")
    bits = len(data) * 8
    for i, j in itertools.combinations_with_replacement(range(bits), 2):
        flipped = value ^ (1 << i) ^ (1 << j) if i != j else value ^ (1 << i)
        corrupted = flipped.to_bytes(len(data), "big")
        assert crc8(corrupted[:-1]) != corrupted[-1], (i, j)


def test_transfers_are_fixed_length_both_ways() -> None:
    assert len(encode(idle_command(0))) == TRANSFER_SIZE == 31
    for v in VECTORS:
        assert len(bytes.fromhex(v["data"])) in (
            TRANSFER_SIZE,
            TRANSFER_SIZE - 1,
            TRANSFER_SIZE + 1,
        )


def test_command_layout_byte_by_byte() -> None:
    cmd = PicoCommand(
        7,
        CommandFlags.ENABLE,
        (
            PalmJointCommand(JointMode.POSITION, 30.0, 70.0, 500),
            PalmJointCommand(JointMode.POSITION, -30.0, 70.0, 400),
        ),
        0x01020304,
    )
    data = encode(cmd)
    assert data[0] == 7 and data[1] == 1
    assert data[2] == 0 and int.from_bytes(data[3:5], "little", signed=True) == 3000
    assert int.from_bytes(data[5:7], "little") == 700
    assert int.from_bytes(data[7:9], "little") == 500
    assert int.from_bytes(data[10:12], "little", signed=True) == -3000
    assert int.from_bytes(data[16:20], "little") == 0x01020304
    assert data[20:30] == bytes(10)
    assert data[30] == crc8(data[:30])
    assert decode_command(data) == cmd


def test_palm_joints_are_position_only() -> None:
    for mode in (JointMode.CURRENT, JointMode.VELOCITY, JointMode.FORCE):
        with pytest.raises(RangeError):
            PalmJointCommand(mode, 0.0, 10.0, 100)
    with pytest.raises(RangeError):
        PalmJointCommand(JointMode.POSITION, 150.01, 10.0, 100)
    with pytest.raises(RangeError):
        PalmJointCommand(JointMode.POSITION, 0.0, 10.0, 701)


def test_idle_command_drives_nothing() -> None:
    cmd = idle_command(3, 99)
    assert not cmd.flags & CommandFlags.ENABLE
    assert all(j.mode is JointMode.IDLE for j in cmd.joints)


def _commands() -> st.SearchStrategy[PicoCommand]:
    joint = st.builds(
        PalmJointCommand,
        st.sampled_from([JointMode.POSITION, JointMode.IDLE]),
        *(for_spec(spec) for _, spec in PalmJointCommand.specs()[1:]),
    )
    return st.builds(
        PicoCommand,
        st.integers(0, 255),
        st.integers(0, 15).map(CommandFlags),
        st.tuples(joint, joint),
        st.integers(0, 2**32 - 1),
    )


def _statuses() -> st.SearchStrategy[PicoStatus]:
    joint = st.builds(
        PalmJointStatus,
        st.sampled_from([JointMode.POSITION, JointMode.IDLE]),
        *(for_spec(spec) for _, spec in PalmJointStatus.specs()[1:]),
    )
    specs = dict(PicoStatus.specs())
    return st.builds(
        PicoStatus,
        for_spec(specs["seq"]),
        for_spec(specs["ack_seq"]),
        for_spec(specs["state"]),
        for_spec(specs["crc_errors"]),
        for_spec(specs["faults"]),
        st.tuples(joint, joint),
        for_spec(specs["channels"]),
        for_spec(specs["temperature_c"]),
    )


@settings(max_examples=200, deadline=None)
@given(_commands())
def test_command_round_trip(cmd) -> None:
    assert decode_command(encode(cmd)) == cmd


@settings(max_examples=200, deadline=None)
@given(_statuses())
def test_status_round_trip(status) -> None:
    assert decode_status(encode(status)) == status


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=40))
def test_any_bytes_raise_only_protocol_errors(data) -> None:
    for decode in (decode_command, decode_status):
        with contextlib.suppress(ProtocolError):
            decode(data)


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=30, max_size=30))
def test_any_data_with_a_good_crc_decodes_or_raises_a_protocol_error(body) -> None:
    data = body + bytes([crc8(body)])
    for decode in (decode_command, decode_status):
        try:
            frame = decode(data)
        except ProtocolError:
            continue
        assert encode(frame) == data


def test_wrong_lengths() -> None:
    with pytest.raises(FrameError):
        decode_command(b"")
    with pytest.raises(CrcError):
        decode_status(bytes(31))


def test_vectors_file_is_up_to_date() -> None:
    assert VECTORS_PATH.read_text(encoding="utf-8") == render(), (
        "protocol/vectors/spi.json is out of date: run python -m protocol.spi.vectors"
    )
    assert main(["--check"]) == 0


@pytest.mark.parametrize(
    "vector", [v for v in VECTORS if "frame" in v], ids=lambda v: v["data"][:8]
)
def test_valid_vectors(vector) -> None:
    from protocol.host.vectors import fields_of

    decode = decode_command if vector["frame"] == "PicoCommand" else decode_status
    frame = decode(bytes.fromhex(vector["data"]))
    assert type(frame).__name__ == vector["frame"]
    assert fields_of(frame) == vector["fields"]
    assert encode(frame).hex() == vector["data"]


@pytest.mark.parametrize(
    "vector", [v for v in VECTORS if "malformed" in v], ids=lambda v: v["malformed"]
)
def test_malformed_vectors(vector) -> None:
    decode = decode_command if vector["direction"] == "PicoCommand" else decode_status
    with pytest.raises(ProtocolError) as info:
        decode(bytes.fromhex(vector["data"]))
    assert type(info.value) is getattr(errors, vector["error"])


def test_doc_section_describes_both_frames() -> None:
    text = markdown_section()
    for word in ("PicoCommand", "PicoStatus", "CRC-8/SAE-J1850", "reserved", "ack_seq", "31 bytes"):
        assert word in text
