"""The CAN codec: encode→decode identity, errors a user can act on, fuzzed decoding."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import can
from protocol.can import (
    MESSAGES,
    FaultFlag,
    JointMode,
    MessageDef,
    SignalDef,
    decode,
    encode,
    message_def,
    message_for_id,
    message_id,
)
from protocol.errors import PayloadError, ProtocolError, RangeError, UnknownMessage


def _physical(s: SignalDef, raw: int) -> float:
    return raw if s.scale == 1 and s.offset == 0 else raw * s.scale + s.offset


@st.composite
def frames(draw: st.DrawFn) -> tuple[MessageDef, int | None, dict[str, float]]:
    m = draw(st.sampled_from(MESSAGES))
    node = None if m.broadcast else draw(st.sampled_from(m.nodes))
    mux = draw(st.sampled_from(m.mux_values)) if m.mux_values else None
    signals: dict[str, float] = {}
    for s in m.signals_for(mux):
        if s.is_multiplexer:
            signals[s.name] = mux  # type: ignore[assignment]
        elif s.is_float:
            signals[s.name] = draw(st.floats(s.minimum, s.maximum, width=32))
        else:
            signals[s.name] = _physical(s, draw(st.integers(s.raw_minimum, s.raw_maximum)))
    return m, node, signals


@given(frames())
@settings(max_examples=400)
def test_encode_then_decode_is_the_identity(frame: tuple[MessageDef, int | None, dict]) -> None:
    m, node, signals = frame
    frame_id, data = encode(m.name, signals, node)
    assert frame_id == message_id(m.name, node) and len(data) == m.dlc
    out = decode(frame_id, data)
    assert (out.name, out.node) == (m.name, node)
    assert out.signals == signals
    assert encode(m.name, out.signals, node) == (frame_id, data)


@given(st.integers(0, 0x7FF), st.binary(max_size=12))
@settings(max_examples=600)
def test_decoding_any_bytes_gives_a_frame_or_a_protocol_error(frame_id: int, data: bytes) -> None:
    for strict in (True, False):
        try:
            out = decode(frame_id, data, strict=strict)
        except ProtocolError:
            continue
        m = message_def(out.name)
        assert len(data) == m.dlc and out.signals


@given(st.sampled_from([m for m in MESSAGES if not m.broadcast]), st.binary(min_size=8, max_size=8))
def test_lenient_decode_never_rejects_a_frame_of_the_right_length(
    m: MessageDef, data: bytes
) -> None:
    frame_id = m.frame_id(m.nodes[0])
    try:
        decode(frame_id, data[: m.dlc], strict=False)
    except PayloadError as exc:  # only an undefined multiplexer value stops it
        assert "is not defined" in str(exc)


def test_ids_follow_function_and_node() -> None:
    assert message_id("SYNC") == 0x010
    assert message_id("STOP") == 0x000
    assert message_id("FAULT", 1) == 0x021
    assert message_id("TELEMETRY_POS", 3) == 0x083
    assert message_id("HEARTBEAT", 0) == 0x700
    assert message_id("PARAM_REQUEST", 2) == 0x602
    assert message_id("PARAM_RESPONSE", 2) == 0x582
    m, node = message_for_id(0x0A2)
    assert (m.name, node) == ("TACTILE", 2)


def test_arbitration_favours_stop_sync_and_faults() -> None:
    ids = {m.name: m.frame_id(None if m.broadcast else m.nodes[-1]) for m in MESSAGES}
    urgent = max(ids["STOP"], ids["SYNC"], *(message_id("FAULT", n) for n in can.DEVICE_NODES))
    others = [
        message_id(m.name, n)
        for m in MESSAGES
        if m.name not in ("STOP", "SYNC", "FAULT")
        for n in (m.nodes or [None])
    ]
    assert urgent < min(others)
    assert ids["STOP"] < ids["SYNC"] < message_id("FAULT", 1)


def test_node_scheme_leaves_room_for_five_fingers_and_actuators() -> None:
    assert can.MAIN_NODE == 0
    assert can.FINGER_NODES[:3] == (1, 2, 3) and len(can.FINGER_NODES) >= 5
    assert len(can.ACTUATOR_NODES) >= 2
    assert set(can.FINGER_NODES).isdisjoint(can.ACTUATOR_NODES)


def test_every_signal_states_a_unit_or_is_a_count_flag_or_enum() -> None:
    counts = {"seq", "sequence", "sync_seq", "command_seq", "node_mask", "tec", "rec", "param_id"}
    for m in MESSAGES:
        for s in m.signals:
            dimensionless = (
                s.choices
                or s.flags
                or s.length == 1
                or s.name in counts
                or s.name.startswith(("firmware_", "config_version", "value_"))
            )
            assert s.unit or dimensionless, f"{m.name}.{s.name} has no unit"


def test_scales_are_the_wire_lsbs_of_protocol_units() -> None:
    from protocol import units

    pos = message_def("TELEMETRY_POS")
    by = {s.name: s for s in pos.signals}
    assert by["angle_j0"].scale == units.ANGLE_LSB_DEG and by["angle_j0"].unit == "deg"
    assert by["velocity_j1"].scale == units.VELOCITY_LSB_DPS
    temp = {s.name: s for s in message_def("TEMPERATURE").signals}
    assert temp["temperature_j0"].scale == units.TEMPERATURE_LSB_C
    assert temp["supply_voltage"].unit == "mV" and temp["supply_voltage"].scale == 1


def _command(mode: int, **targets: float) -> dict[str, float]:
    return {"mode": mode, "apply_j0": 1, "apply_j1": 1, "seq": 7, **targets}


def test_command_carries_the_targets_of_its_mode() -> None:
    fid, data = encode(
        "COMMAND",
        _command(JointMode.CURRENT, target_current_j0=700, target_current_j1=-400),
        node=2,
    )
    assert fid == 0x032 and data == bytes([0x31, 7, 0xBC, 0x02, 0x70, 0xFE])
    out = decode(fid, data).signals
    assert out["target_current_j0"] == 700 and out["target_current_j1"] == -400
    _, data = encode("COMMAND", {"mode": JointMode.HOLD, "apply_j0": 1, "apply_j1": 0, "seq": 0}, 1)
    assert decode(0x031, data).signals == {"mode": 4, "apply_j0": 1, "apply_j1": 0, "seq": 0}


def test_out_of_range_target_names_the_signal_and_its_range() -> None:
    with pytest.raises(
        RangeError, match=r"COMMAND.target_angle_j0 = 180.01 is outside \[-180, 180\] deg"
    ):
        encode("COMMAND", _command(0, target_angle_j0=180.01, target_angle_j1=0), 1)
    with pytest.raises(RangeError, match="target_angle_j1"):
        encode("COMMAND", _command(0, target_angle_j0=0, target_angle_j1=math.nan), 1)
    with pytest.raises(RangeError, match="target_force_j0"):
        encode("COMMAND", _command(3, target_force_j0=-1, target_force_j1=0), 1)
    with pytest.raises(RangeError, match="mode = 9 is outside the values 0 POSITION, 1 CURRENT"):
        encode("COMMAND", {"mode": 9, "apply_j0": 1, "apply_j1": 1, "seq": 0}, 1)


def test_a_frame_with_an_out_of_range_target_is_refused_by_the_receiver() -> None:
    # target_angle_j0 raw 20000 = 200.00 deg, outside the catalogue's ±180 deg
    data = bytes([0x30, 0, 0x20, 0x4E, 0, 0])
    with pytest.raises(RangeError, match=r"target_angle_j0 = 200 in the frame"):
        decode(0x031, data)
    assert decode(0x031, data, strict=False).signals["target_angle_j0"] == 200.0


def test_wrong_signal_sets_and_types_are_payload_errors() -> None:
    with pytest.raises(PayloadError, match="missing signal"):
        encode("TELEMETRY_POS", {"angle_j0": 1.0}, 1)
    with pytest.raises(PayloadError, match=r"no signal.*bogus"):
        encode("TACTILE", {"force_0": 1, "force_1": 1, "force_2": 1, "force_3": 1, "bogus": 2}, 1)
    with pytest.raises(PayloadError, match="must be a number"):
        encode(
            "TACTILE",
            {
                "force_0": "1",  # type: ignore[dict-item]
                "force_1": 1,
                "force_2": 1,
                "force_3": 1,
            },
            1,
        )
    with pytest.raises(PayloadError, match="mapping"):
        encode("TACTILE", [1, 2, 3, 4], 1)  # type: ignore[arg-type]


def test_unknown_names_ids_nodes_and_lengths() -> None:
    with pytest.raises(UnknownMessage, match="no CAN message named 'NOPE'"):
        encode("NOPE", {})
    with pytest.raises(UnknownMessage, match="no node 15"):
        decode(0x08F, bytes(8))
    with pytest.raises(UnknownMessage, match="not an 11-bit id"):
        decode(0x800, bytes(8))
    with pytest.raises(RangeError, match="node 0 is outside 1…14"):
        message_id("COMMAND", 0)
    with pytest.raises(RangeError, match="broadcast"):
        encode("SYNC", {"sequence": 1, "time_us": 2}, node=1)
    with pytest.raises(PayloadError, match="TELEMETRY_POS carries 8 data bytes, got 7"):
        decode(0x081, bytes(7))
    with pytest.raises(PayloadError, match="must be bytes"):
        decode(0x081, "12345678")  # type: ignore[arg-type]


def test_fault_flags_round_trip_as_an_intflag() -> None:
    flags = FaultFlag.OVERLOAD_J1 | FaultFlag.CAN_ERROR_PASSIVE | FaultFlag.SUPPLY_LOW
    sig = {
        "faults": flags,
        "raised": FaultFlag.OVERLOAD_J1,
        "tec": 130,
        "rec": 0,
        "supply_voltage": 11_200,
    }
    fid, data = encode("FAULT", sig, 3)
    out = decode(fid, data).signals
    assert FaultFlag(int(out["faults"])) == flags and FaultFlag.OVERLOAD_J1 in FaultFlag(
        int(out["raised"])
    )


def test_param_value_is_typed_by_the_multiplexer() -> None:
    from protocol.can import ParamOp, ParamStatus, ParamType

    sig = {
        "op": ParamOp.READ,
        "value_type": ParamType.FLOAT32,
        "param_id": 0x1040,
        "status": ParamStatus.OK,
        "value_f32": 0.5,
    }
    fid, data = encode("PARAM_RESPONSE", sig, 1)
    assert data[4:] == bytes.fromhex("0000003f")
    assert decode(fid, data).signals["value_f32"] == 0.5
    sig_i = {"op": ParamOp.WRITE, "value_type": ParamType.INT32, "param_id": 7, "value_i32": -5}
    fid, data = encode("PARAM_REQUEST", sig_i, 1)
    assert data[4:] == (-5).to_bytes(4, "little", signed=True)
    with pytest.raises(
        RangeError, match="value_type = 3 in the frame is outside the values 0 UINT32"
    ):
        decode(fid, bytes([0x31]) + data[1:])
    with pytest.raises(PayloadError, match="value_type = 3 is not defined"):
        decode(fid, bytes([0x31]) + data[1:], strict=False)
