"""Host messages: round trips, ranges (both ends reject the same), sizes and codes."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import params
from protocol.errors import PayloadError, ProtocolError, RangeError, UnknownMessage
from protocol.host import (
    MAX_PAYLOAD,
    FaultBits,
    JointMode,
    Posture,
    RejectCode,
    decode,
    encode,
    messages,
    reject_code_for,
)
from protocol.host import limits as lim
from protocol.host.messages import (
    REGISTRY,
    Fault,
    FingerJoined,
    FingerState,
    HandState,
    JointControl,
    JointState,
    JointTarget,
    KnuckleContact,
    ModeNotSupported,
    PalmState,
    ParamValue,
    ReadOnlyParameter,
    UnknownParameter,
)
from protocol.host.schema import record_packer
from protocol.host.strategies import records

ALL_CLASSES = sorted(REGISTRY.values(), key=lambda c: c.TYPE)


@pytest.mark.parametrize("cls", ALL_CLASSES, ids=lambda c: c.__name__)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_encode_decode_is_the_identity(cls, data) -> None:
    msg = data.draw(records(cls))
    payload = encode(msg)
    assert len(payload) <= MAX_PAYLOAD
    assert decode(cls.TYPE, payload) == msg


@pytest.mark.parametrize("cls", ALL_CLASSES, ids=lambda c: c.__name__)
@settings(max_examples=60, deadline=None)
@given(payload=st.binary(max_size=120))
def test_decoding_any_payload_raises_only_protocol_errors(cls, payload) -> None:
    try:
        msg = decode(cls.TYPE, payload)
    except ProtocolError:
        return
    assert encode(msg) == payload  # whatever decodes is canonical: it re-encodes byte for byte


PACKED_CLASSES = [c for c in ALL_CLASSES if record_packer(c) is not None]


def test_the_state_stream_and_events_use_the_struct_packer() -> None:
    assert {HandState, FingerJoined, Fault} <= set(PACKED_CLASSES)
    assert record_packer(JointControl) is None  # JointTarget has its own wire form


@pytest.mark.parametrize("cls", PACKED_CLASSES, ids=lambda c: c.__name__)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_struct_packer_gives_the_construct_layouts_bytes(cls, data) -> None:
    msg = data.draw(records(cls))
    assert encode(msg) == bytes(cls.compiled().build(msg.to_raw()))


_REPORT_RECORDS = [JointState, KnuckleContact, FingerState, PalmState]


@pytest.mark.parametrize("cls", _REPORT_RECORDS, ids=lambda c: c.__name__)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_trusted_records_equal_validated_ones(cls, data) -> None:
    msg = data.draw(records(cls))
    values = [getattr(msg, name) for name, _ in cls.specs()]
    assert cls.trusted(*values) == msg


@settings(max_examples=200, deadline=None)
@given(
    pos=st.floats(-327.67, 327.67),
    vel=st.floats(-3276.7, 3276.7),
    cur=st.floats(-32767, 32767),
    temp=st.floats(-3276.7, 3276.7),
)
def test_trusted_quantises_like_the_constructor(pos, vel, cur, temp) -> None:
    validated = JointState(JointMode.VELOCITY, pos, vel, cur, temp)
    trusted = JointState.trusted(JointMode.VELOCITY, pos, vel, cur, temp)
    assert trusted == validated
    assert encode_payload_of(trusted) == encode_payload_of(validated)


def encode_payload_of(rec: JointState) -> bytes:
    return bytes(JointState.compiled().build(rec.to_raw()))


def test_trusted_still_converts_and_checks_unexpected_types() -> None:
    j = JointState.trusted(int(JointMode.POSITION), 1, 2, 3, 4)  # a plain int mode: converted
    assert j.mode is JointMode.POSITION
    with pytest.raises(RangeError):
        JointState.trusted(JointMode.POSITION, "12", 0.0, 0.0, 0.0)  # not a number: checked
    with pytest.raises(TypeError):
        JointState.trusted(JointMode.POSITION, 1.0)


@pytest.mark.parametrize("cls", ALL_CLASSES, ids=lambda c: c.__name__)
def test_every_message_fits_the_maximum_payload(cls) -> None:
    assert cls.wire_size()[1] <= MAX_PAYLOAD, cls.__name__


def test_type_codes_are_unique_and_reply_names_resolve() -> None:
    assert len({c.TYPE for c in ALL_CLASSES}) == len(ALL_CLASSES)
    for cls in ALL_CLASSES:
        reply = messages.reply_class(cls)
        if cls.DIRECTION is messages.Direction.TO_HOST or cls is messages.Heartbeat:
            assert reply is None
        else:
            assert reply is not None
            assert reply.DIRECTION is messages.Direction.TO_HOST
    assert messages.reply_class(messages.Stop) is messages.Ack
    assert messages.reply_class(messages.QueryMainVersion) is messages.MainVersion
    with pytest.raises(UnknownMessage):
        decode(0xEE, b"")


def _joint(mode=JointMode.POSITION, pos=10.0) -> JointState:
    return JointState(mode, pos, 5.0, 120, 31.5)


def _finger(slot: int) -> FingerState:
    return FingerState(
        slot,
        FaultBits.NONE,
        (_joint(), _joint(JointMode.FORCE)),
        (100, 200, 300, 400),
        (KnuckleContact(300, 11.0), KnuckleContact(700, 4.25)),
    )


def _palm() -> PalmState:
    return PalmState(FaultBits.NONE, (_joint(), _joint()), (1, 2, 3, 4), 10, 1.5, -2.5)


def test_full_five_finger_state_fits_and_round_trips() -> None:
    state = HandState(1, 2, 0x7F, _palm(), tuple(_finger(s) for s in range(1, 7)))
    payload = encode(state)
    assert len(payload) <= MAX_PAYLOAD
    assert decode(HandState.TYPE, payload) == state


def test_state_length_follows_the_present_fingers() -> None:
    three = encode(HandState(0, 0, 0x0F, _palm(), tuple(_finger(s) for s in (1, 2, 3))))
    two = encode(HandState(0, 0, 0x07, _palm(), tuple(_finger(s) for s in (1, 2))))
    assert len(three) - len(two) == FingerState.wire_size()[0]


def test_state_rules() -> None:
    with pytest.raises(RangeError, match="ascend"):
        HandState(0, 0, 0x0F, None, (_finger(2), _finger(1)))
    with pytest.raises(RangeError, match="present_mask"):
        HandState(0, 0, 0x03, None, (_finger(2),))
    with pytest.raises(RangeError, match="palm"):
        HandState(0, 0, 0x02, _palm(), ())
    state = HandState(0, 0, 0x0B, None, (_finger(1), _finger(3)))
    assert state.present_slots == (0, 1, 3)
    assert state.finger(3) == _finger(3)
    assert state.finger(2) is None


def test_values_are_quantised_to_the_wire_step() -> None:
    t = JointTarget(1, 0, JointMode.POSITION, 45.123)
    assert t.value == 45.12
    assert JointTarget(1, 0, JointMode.VELOCITY, 12.34).value == 12.3
    assert _joint(pos=1.005).position_deg in (1.0, 1.01)


@pytest.mark.parametrize(
    ("slot", "joint", "mode", "value"),
    [
        (1, 0, JointMode.POSITION, 90.01),
        (1, 1, JointMode.POSITION, -90.01),
        (0, 0, JointMode.POSITION, 150.01),
        (1, 0, JointMode.CURRENT, 701),
        (1, 1, JointMode.CURRENT, 401),
        (2, 1, JointMode.CURRENT, -401),
        (1, 0, JointMode.VELOCITY, 1000.1),
        (1, 0, JointMode.FORCE, lim.FORCE_TARGET_MAX_MN + 1),
        (1, 0, JointMode.FORCE, -1),
        (7, 0, JointMode.POSITION, 0),
        (1, 2, JointMode.POSITION, 0),
        (1, 0, JointMode.IDLE, 0),
        (1, 0, JointMode.POSITION, math.nan),
    ],
)
def test_joint_target_limits(slot, joint, mode, value) -> None:
    with pytest.raises(RangeError):
        JointTarget(slot, joint, mode, value)


def test_limits_at_the_edges_are_accepted() -> None:
    JointTarget(1, 0, JointMode.POSITION, 90.0)
    JointTarget(0, 1, JointMode.POSITION, 150.0)
    JointTarget(1, 0, JointMode.CURRENT, -700)
    JointTarget(1, 1, JointMode.CURRENT, 400)
    JointTarget(3, 1, JointMode.FORCE, 29_419)


def test_palm_takes_position_only() -> None:
    for mode in (JointMode.CURRENT, JointMode.VELOCITY, JointMode.FORCE):
        with pytest.raises(ModeNotSupported) as info:
            JointTarget(0, 0, mode, 1)
        assert reject_code_for(info.value) is RejectCode.MODE_NOT_SUPPORTED


def _raw_joint_control(slot: int, joint: int, mode: int, raw: int) -> bytes:
    return bytes([1, slot, joint, mode]) + struct.pack("<h", raw)


def test_decoder_rejects_what_the_encoder_rejects() -> None:
    ok = _raw_joint_control(1, 0, 0, 9000)
    assert decode(JointControl.TYPE, ok) == JointControl(
        (JointTarget(1, 0, JointMode.POSITION, 90.0),)
    )
    with pytest.raises(RangeError):
        decode(JointControl.TYPE, _raw_joint_control(1, 0, 0, 9001))
    with pytest.raises(ModeNotSupported):
        decode(JointControl.TYPE, _raw_joint_control(0, 0, 1, 10))
    with pytest.raises(RangeError):
        decode(JointControl.TYPE, _raw_joint_control(1, 0, 9, 10))
    with pytest.raises(PayloadError):
        decode(JointControl.TYPE, ok + b"\x00")
    with pytest.raises(PayloadError):
        decode(JointControl.TYPE, ok[:-1])
    with pytest.raises(RangeError):
        decode(JointControl.TYPE, b"\x00")  # no targets


def test_joint_control_lists_each_joint_once() -> None:
    t = JointTarget(1, 0, JointMode.POSITION, 0)
    with pytest.raises(RangeError, match="twice"):
        JointControl((t, t))
    with pytest.raises(RangeError):
        JointControl(())


@pytest.mark.parametrize(
    "build",
    [
        lambda: messages.GraspDistance(Posture.THREE_FINGERS, 200.1),
        lambda: messages.GraspCurrent(Posture.TWO_FINGERS, 701, 0),
        lambda: messages.GraspCurrent(Posture.TWO_FINGERS, 0, 401),
        lambda: messages.SetPosture(3),  # type: ignore[arg-type]
        lambda: messages.SetReportRate(61),
        lambda: messages.SetReportRate(0),
        lambda: messages.ConfigureWatchdog(49),
        lambda: messages.ConfigureWatchdog(60_001),
        lambda: messages.Stop(7),
        lambda: messages.Stop(1, 2),
        lambda: messages.SetMaxCurrent((messages.JointCurrentLimit(1, 1, 401),)),
        lambda: messages.SetSpeed((messages.JointSpeed(1, 1, 0),)),
        lambda: messages.Hello(1, "x" * 33),
        lambda: messages.Reject(0, 0x26, RejectCode.OK),
        lambda: messages.QueryFingerVersion(7),
    ],
)
def test_command_limits(build) -> None:
    with pytest.raises(RangeError):
        build()


def test_accepted_edges() -> None:
    messages.GraspDistance(Posture.TWO_OPPOSITE, 200.0)
    messages.SetReportRate(60)
    messages.ConfigureWatchdog(0)
    messages.ConfigureWatchdog(50)
    messages.Stop()
    assert messages.Hello(1, "é" * 16).client_name == "é" * 16


def test_invalid_utf8_is_a_payload_error() -> None:
    with pytest.raises(PayloadError):
        decode(messages.MainVersion.TYPE, b"\x00\x00\x02\xff\xfe")


@pytest.mark.parametrize(
    ("ip", "mask", "gw"),
    [
        ("192.168.1.10", "255.0.255.0", "0.0.0.0"),
        ("192.168.1.10", "255.255.255.0", "10.0.0.1"),
        ("192.168.1.0", "255.255.255.0", "0.0.0.0"),
        ("192.168.1.255", "255.255.255.0", "0.0.0.0"),
        ("127.0.0.1", "255.0.0.0", "0.0.0.0"),
        ("224.0.0.1", "255.255.255.0", "0.0.0.0"),
        ("192.168.1.10", "255.255.255.0", "192.168.1.10"),
        ("192.168.1.300", "255.255.255.0", "0.0.0.0"),
        ("192.168.1.10", "0.0.0.0", "0.0.0.0"),
    ],
)
def test_network_settings_are_validated(ip, mask, gw) -> None:
    with pytest.raises(RangeError):
        messages.SetNetwork(ip, mask, gw)


def test_network_round_trip() -> None:
    msg = messages.SetNetwork("192.168.1.10", "255.255.255.0", "192.168.1.1")
    assert encode(msg) == bytes([192, 168, 1, 10, 255, 255, 255, 0, 192, 168, 1, 1])
    assert decode(msg.TYPE, encode(msg)) == msg


def test_parameters_follow_the_catalogue() -> None:
    p = ParamValue.named("j0.current.max_current", 700)
    assert p.param.name == "j0.current.max_current"
    with pytest.raises(UnknownParameter):
        ParamValue(0x7FFF, 1)
    with pytest.raises(RangeError):
        ParamValue.named("j0.position.filter", 101)
    rtkp = params.RUNTIME_KEY_PARAMETERS[0]
    with pytest.raises(ReadOnlyParameter):
        messages.ConfigWrite(1, (ParamValue(rtkp.id, 1),))
    with pytest.raises(RangeError):
        messages.RtkpReport(0, 1, (p,))
    with pytest.raises(RangeError):
        messages.ConfigPage(0, 1, 0, 1, (ParamValue(rtkp.id, 1),))
    with pytest.raises(RangeError, match="twice"):
        messages.ConfigWrite(1, (p, p))


def test_parameter_type_byte_must_match_the_catalogue() -> None:
    p = ParamValue.named("j0.position.slope", 1.5)  # float32
    payload = bytearray(encode(messages.ConfigWrite(1, (p,), commit=True)))
    payload[4] = int(params.ParamType.UINT32)  # slot, count, id (2), then the type byte
    with pytest.raises(PayloadError):
        decode(messages.ConfigWrite.TYPE, bytes(payload))


def test_the_whole_configuration_fits_in_pages() -> None:
    config = [ParamValue(p.id, p.default) for p in params.PARAMETERS]
    pages = [
        config[i : i + lim.PARAMS_PER_PAGE] for i in range(0, len(config), lim.PARAMS_PER_PAGE)
    ]
    for n, page in enumerate(pages):
        msg = messages.ConfigPage(0, 1, n, len(pages), tuple(page))
        assert len(encode(msg)) <= MAX_PAYLOAD
        assert decode(msg.TYPE, encode(msg)) == msg


def test_reject_codes_have_descriptions() -> None:
    assert [int(c) for c in RejectCode] == list(range(len(RejectCode)))
    for code in RejectCode:
        assert code.description
    for name in (
        "UNKNOWN_MESSAGE",
        "BAD_VERSION",
        "OUT_OF_RANGE",
        "UNKNOWN_JOINT",
        "FINGER_ABSENT",
        "MODE_NOT_SUPPORTED",
        "NOT_LEASE_HOLDER",
        "BUSY",
        "CONFIG_BROKEN",
        "TIMEOUT",
        "INTERNAL",
    ):
        assert RejectCode[name].description
    assert reject_code_for(UnknownMessage("x")) is RejectCode.UNKNOWN_MESSAGE
    assert reject_code_for(RangeError("x")) is RejectCode.OUT_OF_RANGE
    assert reject_code_for(PayloadError("x")) is RejectCode.BAD_PAYLOAD


def test_messages_are_immutable_and_hashable() -> None:
    msg = messages.SetReportRate(30)
    with pytest.raises(AttributeError):
        msg.rate_hz = 10  # type: ignore[misc]
    assert hash(msg) == hash(messages.SetReportRate(30))
