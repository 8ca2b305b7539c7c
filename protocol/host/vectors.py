"""Golden host-link vectors: ``protocol/vectors/host.json``, generated from the message set.

The file is a JSON list, one object per line, of two kinds:

* ``{"message": NAME, "type": CODE, "seq": SEQ, "frame": HEX, "fields": {...}}``: a valid frame
  and the fields it carries, in the messages' user units (degrees, mA, mN, mm, …; enumerations
  by member name, fault flags as integers, lists as lists, an absent palm as null). At least one
  per message type.
* ``{"malformed": NAME, "frame": HEX, "error": ERROR, "reject": CODE | null, "stream": {...}}``:
  a frame each decoder must refuse. ``error`` is the :mod:`protocol.errors` class (or a subclass
  of it defined here) that decoding the frame and then its payload raises; ``reject`` is the
  :class:`~protocol.host.codes.RejectCode` a device answers with (null: no answer, since a frame
  with a bad CRC has no trustworthy sequence number); ``stream`` the non-zero
  :class:`~protocol.host.framing.DecoderCounters` after feeding the frame alone to a stream
  decoder and flushing it.

A third party checks an implementation against these; ``tests/protocol/test_host_vectors.py``
checks ours and fails when the file is out of date. Regenerate with
``python -m protocol.host.vectors`` (``--check`` only compares).
"""

from __future__ import annotations

import enum
import struct
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from protocol import errors, vectorfile
from protocol import params as catalogue
from protocol.host import messages as m
from protocol.host.codes import RejectCode, reject_code_for
from protocol.host.enums import (
    ALL,
    CanErrorState,
    FaultBits,
    JointMode,
    LeaseRole,
    Posture,
    ProductType,
    WatchdogBehaviour,
)
from protocol.host.framing import (
    MAGIC,
    MAX_PAYLOAD,
    PROTOCOL_VERSION,
    FrameDecoder,
    crc16,
    decode_frame,
    encode_frame,
)
from protocol.host.schema import Array, Nested, Optional, Record, Scalar, Spec

__all__ = [
    "VECTORS_PATH",
    "decode_vector_frame",
    "examples",
    "fields_of",
    "from_fields",
    "generate",
    "load",
    "render",
]

VECTORS_PATH = vectorfile.VECTORS_DIR / "host.json"
Vector = dict[str, Any]


# -- JSON form of messages -------------------------------------------------------------------


def _json_value(value: Any) -> Any:
    if isinstance(value, Record):
        return fields_of(value)
    if isinstance(value, enum.IntFlag):
        return int(value)
    if isinstance(value, enum.IntEnum):
        return value.name
    if isinstance(value, tuple):
        return [_json_value(v) for v in value]
    return value


def fields_of(rec: Record) -> dict[str, Any]:
    """A record's fields as JSON-ready values (enumerations by name, flags as integers)."""
    return {name: _json_value(getattr(rec, name)) for name, _ in rec.specs()}


def _from_json(spec: Spec, value: Any) -> Any:
    if isinstance(spec, Scalar) and spec.enum is not None and isinstance(value, str):
        return spec.enum[value]
    if isinstance(spec, Nested):
        return from_fields(spec.record, value)
    if isinstance(spec, Optional):
        return None if value is None else from_fields(spec.record, value)
    if isinstance(spec, Array):
        return tuple(_from_json(spec.item, v) for v in value)
    return value


def from_fields(cls: type[Record], fields: dict[str, Any]) -> Any:
    """The record of class ``cls`` described by ``fields`` (the inverse of :func:`fields_of`)."""
    return cls(**{name: _from_json(spec, fields[name]) for name, spec in cls.specs()})


def decode_vector_frame(frame: bytes) -> m.Message:
    """Decode one frame and its payload, strictly: what a vector's ``frame`` must give."""
    f = decode_frame(frame, known_types=frozenset(m.REGISTRY))
    return m.decode(f.type, f.payload)


# -- examples --------------------------------------------------------------------------------


def _joint(mode: JointMode, pos: float, vel: float, cur: float, temp: float) -> m.JointState:
    return m.JointState(mode, pos, vel, cur, temp)


def _finger(slot: int, k: int) -> m.FingerState:
    return m.FingerState(
        slot=slot,
        faults=FaultBits.OVERLOAD_J1 if k == 2 else FaultBits.NONE,
        joints=(
            _joint(JointMode.POSITION, 12.34 * k, -3.5, 210, 31.2),
            _joint(JointMode.FORCE, -45.67 + k, 0.0, 150 + k, 29.8),
        ),
        channels=(1200, 800 + k, 0, 65535),
        modules=(m.KnuckleContact(2000 + k, 11.05), m.KnuckleContact(65535, -0.5)),
    )


def _palm() -> m.PalmState:
    return m.PalmState(
        faults=FaultBits.NONE,
        joints=(
            _joint(JointMode.POSITION, 30.0, 0.0, 80, 27.5),
            _joint(JointMode.IDLE, -30.0, 0.0, 0, 27.4),
        ),
        channels=(500, 0, 250, 125),
        force_mn=875,
        contact_y_mm=-4.21,
        contact_z_mm=7.5,
    )


def examples() -> list[tuple[int, m.Message]]:
    """(seq, message) pairs: at least one of every message type, in type-code order."""
    cfg = catalogue.PARAMETERS
    rtkp = catalogue.RUNTIME_KEY_PARAMETERS
    out: list[m.Message] = [
        m.Hello(PROTOCOL_VERSION, "dorahand-sdk"),
        m.Welcome(
            1,
            PROTOCOL_VERSION,
            ProductType.HAND_3F,
            "v4.1.17-sim",
            MAX_PAYLOAD,
            60,
            0x0F,
            LeaseRole.NONE,
        ),
        m.Heartbeat(123_456),
        m.Ack(7, m.JointControl.TYPE),
        m.Reject(8, m.JointControl.TYPE, RejectCode.FINGER_ABSENT, "slot 4 is empty"),
        m.Reject(9, m.JointControl.TYPE, RejectCode.NOT_LEASE_HOLDER, 'lease held by "gui"'),
        m.ConfigureWatchdog(500, WatchdogBehaviour.STOP),
        m.LeaseAcquire("script"),
        m.LeaseRelease(),
        m.LeaseTakeOver("operator"),
        m.QueryMainVersion(),
        m.MainVersion(10, "v4.1.17-sim"),
        m.QueryFingerVersion(2),
        m.FingerVersion(11, 2, "f1.0.3"),
        m.QueryFingerConfigVersion(3),
        m.FingerConfigVersion(12, 3, 1, "0.1.0", catalogue.ConfigState.NORMAL),
        m.QueryProductType(),
        m.ProductTypeReply(13, ProductType.HAND_5F),
        m.QueryReportRate(),
        m.ReportRate(14, 60),
        m.QueryNetwork(),
        m.NetworkSettings(15, "192.168.1.20", "255.255.255.0", "192.168.1.1"),
        m.Stop(),
        m.Stop(2, 1),
        m.Reset(),
        m.Release(),
        m.SetPosture(Posture.TWO_OPPOSITE),
        m.GraspDistance(Posture.THREE_FINGERS, 62.5),
        m.GraspCurrent(Posture.TWO_FINGERS, 700, 400),
        m.JointControl(
            (
                m.JointTarget(0, 0, JointMode.POSITION, 150.0),
                m.JointTarget(1, 0, JointMode.POSITION, -90.0),
                m.JointTarget(1, 1, JointMode.CURRENT, -400),
                m.JointTarget(2, 0, JointMode.VELOCITY, 70.5),
                m.JointTarget(3, 1, JointMode.FORCE, 29_419),
            )
        ),
        m.SetMaxCurrent((m.JointCurrentLimit(1, 0, 700), m.JointCurrentLimit(1, 1, 400))),
        m.SetSpeed((m.JointSpeed(3, 0, 70.0), m.JointSpeed(3, 1, 1000.0))),
        m.SetReportRate(30),
        m.RtkpGet(1),
        m.RtkpReport(16, 1, tuple(m.ParamValue(p.id, p.default) for p in rtkp[:5])),
        m.RtkpRecord(1),
        m.RtkpClear(1),
        m.ConfigRead(2, 1),
        m.ConfigPage(17, 2, 0, 3, tuple(m.ParamValue(p.id, p.default) for p in cfg[:6])),
        m.ConfigWrite(
            2,
            (
                m.ParamValue.named("j0.current.max_current", 650),
                m.ParamValue.named("j0.position.slope", 1.25),
            ),
            commit=True,
        ),
        m.ConfigReset(3, commit=True),
        m.SetNetwork("10.0.0.7", "255.255.0.0", "0.0.0.0"),
        m.ResetNetwork(),
        m.HandState(1_000_000, 60, 0x0F, _palm(), tuple(_finger(s, s) for s in (1, 2, 3))),
        m.HandState(2_000_000, 120, 0x05, None, (_finger(2, 2),)),
        m.HandState(2**40, 2**32 - 1, 0x7F, _palm(), tuple(_finger(s, s) for s in range(1, 7))),
        m.FingerJoined(5_000_000, 2),
        m.FingerLeft(6_000_000, 2),
        m.Overload(7_000_000, 1, 0),
        m.Fault(7_000_100, 1, FaultBits.OVERLOAD_J0 | FaultBits.OVERCURRENT_J0),
        m.WatchdogFired(8_000_000, 500, WatchdogBehaviour.HOLD),
        m.HostReturned(9_000_000, 1_250),
        m.CanErrorStateChanged(9_500_000, 3, CanErrorState.ERROR_PASSIVE, 128, 0),
        m.ConfigBroken(10_000_000, 3, "config CRC mismatch"),
        m.LeaseChanged(11_000_000, LeaseRole.OTHER, "operator"),
    ]
    assert ALL == 0xFF
    return [(seq, msg) for seq, msg in enumerate(out, start=1)]


# -- malformed frames ------------------------------------------------------------------------


def _raw_frame(msg_type: int, payload: bytes, *, seq: int = 1, version: int = 1) -> bytes:
    return encode_frame(msg_type, seq, payload, version=version)


def _flip(frame: bytes, index: int, mask: int = 0x01) -> bytes:
    b = bytearray(frame)
    b[index] ^= mask
    return bytes(b)


def _head(msg_type: int, length: int) -> bytes:
    head = MAGIC + bytes([PROTOCOL_VERSION, msg_type]) + struct.pack("<HH", 1, length)
    return head + struct.pack("<H", crc16(head))


def malformed() -> list[tuple[str, bytes]]:
    """(name, frame) of frames every decoder must refuse, each for one reason."""
    good = _raw_frame(m.SetReportRate.TYPE, bytes([30]))
    jc = m.JointControl.TYPE

    def target(slot: int, joint: int, mode: int, raw: int) -> bytes:
        return _raw_frame(jc, bytes([1, slot, joint, mode]) + struct.pack("<h", raw))

    return [
        ("bad_frame_crc", _flip(good, len(good) - 3)),
        ("bad_crc_bytes", _flip(good, len(good) - 1, 0x80)),
        ("bad_header_crc", _flip(good, 8)),
        ("bad_magic", b"\xa5\x5b" + good[2:]),
        ("truncated_payload", good[:-3]),
        ("truncated_header", good[:7]),
        ("trailing_bytes", good + b"\x00"),
        ("too_large", _head(m.HandState.TYPE, MAX_PAYLOAD + 1)),
        ("bad_version", _raw_frame(m.SetReportRate.TYPE, bytes([30]), version=2)),
        ("unknown_type", _raw_frame(0xEE, b"")),
        ("payload_too_short", _raw_frame(m.SetReportRate.TYPE, b"")),
        ("payload_too_long", _raw_frame(m.SetReportRate.TYPE, bytes([30, 0]))),
        ("report_rate_above_60_hz", _raw_frame(m.SetReportRate.TYPE, bytes([61]))),
        ("finger_angle_above_90_deg", target(1, 0, 0, 9001)),
        ("joint1_current_above_400_ma", target(1, 1, 1, 401)),
        ("force_target_above_29419_mn", target(2, 0, 3, 29_420)),
        ("palm_current_mode", target(0, 0, 1, 100)),
        ("idle_is_not_a_target_mode", target(1, 0, 4, 0)),
        ("unknown_slot", target(7, 0, 0, 0)),
        ("no_targets", _raw_frame(jc, b"\x00")),
        ("joint_listed_twice", _raw_frame(jc, b"\x02" + (b"\x01\x00\x00\x00\x00" * 2))),
        (
            "grasp_distance_above_200_mm",
            _raw_frame(m.GraspDistance.TYPE, b"\x00" + struct.pack("<H", 2001)),
        ),
        ("bad_posture", _raw_frame(m.SetPosture.TYPE, b"\x03")),
        ("text_not_utf8", _raw_frame(m.Hello.TYPE, b"\x01\x02\xff\xfe")),
        ("text_prefix_past_end", _raw_frame(m.Hello.TYPE, b"\x01\x05ab")),
        (
            "bad_netmask",
            _raw_frame(m.SetNetwork.TYPE, bytes([192, 168, 1, 2, 255, 0, 255, 0, 0, 0, 0, 0])),
        ),
        (
            "unknown_parameter",
            _raw_frame(m.ConfigWrite.TYPE, b"\x01\x01\xff\x7f\x00\x00\x00\x00\x00\x00"),
        ),
        ("state_finger_not_present", _state_not_present()),
        ("undefined_fault_bit", _fault_event(0x8000)),
        (
            "write_read_only_parameter",
            _raw_frame(
                m.ConfigWrite.TYPE,
                b"\x01\x01"
                + struct.pack("<HBI", catalogue.RUNTIME_KEY_PARAMETERS[0].id, 0, 0)
                + b"\x00",
            ),
        ),
    ]


def _state_not_present() -> bytes:
    state = m.HandState(0, 0, 0x02, None, (_finger(1, 1),))
    payload = bytearray(m.encode(state))
    payload[12] = 0x04  # present_mask: slot 2 only, but the state is slot 1's
    return _raw_frame(m.HandState.TYPE, bytes(payload))


def _fault_event(bits: int) -> bytes:
    return _raw_frame(m.Fault.TYPE, struct.pack("<QBH", 0, 1, bits))


def _error_of(frame: bytes) -> errors.ProtocolError:
    try:
        decode_vector_frame(frame)
    except errors.ProtocolError as exc:
        return exc
    raise AssertionError(f"malformed vector {frame.hex()} decodes without error")


def _error_name(exc: errors.ProtocolError) -> str:
    return type(exc).__name__


def _stream_counters(frame: bytes) -> dict[str, int]:
    dec = FrameDecoder()
    dec.feed(frame)
    dec.flush()
    return {k: v for k, v in dec.counters.as_dict().items() if v}


def _reject_of(exc: errors.ProtocolError) -> str | None:
    """What a device answers: nothing for a frame it cannot trust, else the mapped code."""
    if isinstance(exc, errors.UnsupportedVersion | errors.UnknownMessage):
        return reject_code_for(exc).name
    if isinstance(exc, errors.FrameError):
        return None
    return reject_code_for(exc).name


# -- the file --------------------------------------------------------------------------------


def generate() -> list[Vector]:
    """Every golden vector: valid frames first, then malformed ones."""
    out: list[Vector] = []
    for seq, msg in examples():
        frame = encode_frame(msg.TYPE, seq, m.encode(msg))
        out.append(
            {
                "message": type(msg).__name__,
                "type": msg.TYPE,
                "seq": seq,
                "frame": frame.hex(),
                "fields": fields_of(msg),
            }
        )
    for name, frame in malformed():
        exc = _error_of(frame)
        out.append(
            {
                "malformed": name,
                "frame": frame.hex(),
                "error": _error_name(exc),
                "reject": _reject_of(exc),
                "stream": _stream_counters(frame),
            }
        )
    return out


def render(vectors: list[Vector] | None = None) -> str:
    """The file's text: a JSON list, one vector per line."""
    return vectorfile.render(generate() if vectors is None else vectors)


def load(path: Path = VECTORS_PATH) -> list[Vector]:
    """The committed vectors."""
    return vectorfile.load(path)


def error_class(name: str) -> type[errors.ProtocolError]:
    """The exception class a vector's ``error`` names."""
    found: Callable[..., Any] | None = getattr(errors, name, None) or getattr(m, name, None)
    if not (isinstance(found, type) and issubclass(found, errors.ProtocolError)):
        raise LookupError(f"no protocol error called {name}")
    return found


def main(argv: list[str] | None = None) -> int:
    """``python -m protocol.host.vectors [--check]``: write (or compare) the vectors file."""
    return vectorfile.main(
        argv, module="protocol.host.vectors", path=VECTORS_PATH, generate=generate
    )


if __name__ == "__main__":
    sys.exit(main())
