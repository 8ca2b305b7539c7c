# ruff: noqa: RUF009 - ``wire(spec)`` is a field specifier (it returns dataclasses.field), not a default
"""Every message of the host link, one frozen dataclass each, with a registry by type code.

Fields are in user-facing units (degrees, °/s, mA, mN, mm, °C, Hz, ms); the codec quantises them
to the wire steps of :mod:`protocol.units` at construction (so ``decode(encode(m)) == m``), and
rejects out-of-range values with :class:`~protocol.errors.RangeError` — at construction on the
sending side and while decoding on the receiving side, with the same checks.

::

    payload = encode(JointControl((JointTarget(1, 0, JointMode.POSITION, 45.0),)))
    msg = decode(JointControl.TYPE, payload)

Type codes are grouped by their high nibble: ``0x0_`` session (hello, heartbeat, ack/reject,
watchdog, lease), ``0x1_`` queries and their replies, ``0x2_`` motion commands and settings,
``0x3_`` finger maintenance (runtime key parameters, configuration), ``0x4_`` network, ``0x5_``
the state stream, ``0x6_`` events. The vendor's own numbers are not recoverable from its files
(vendor-and-peers.md §2.4), so these are this project's.

Replies to a request carry ``ref_seq``, the frame sequence number of the request they answer.
"""

from __future__ import annotations

import enum
import ipaddress
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import construct as cs

from protocol import params as catalogue
from protocol.errors import PayloadError, RangeError, UnknownMessage
from protocol.host import limits
from protocol.host.codes import RejectCode
from protocol.host.enums import (
    ALL,
    PALM_SLOT,
    SLOT_COUNT,
    CanErrorState,
    FaultBits,
    JointMode,
    LeaseRole,
    Posture,
    ProductType,
    WatchdogBehaviour,
)
from protocol.host.schema import (
    Array,
    Boolean,
    IPv4,
    Nested,
    Optional,
    Record,
    Scalar,
    Text,
    guard,
    record,
    record_packer,
    wire,
)
from protocol.params import ConfigState, ParamType

__all__ = [
    "REGISTRY",
    "Ack",
    "CanErrorStateChanged",
    "ConfigBroken",
    "ConfigPage",
    "ConfigRead",
    "ConfigWrite",
    "ConfigureWatchdog",
    "Direction",
    "Fault",
    "FingerConfigVersion",
    "FingerJoined",
    "FingerLeft",
    "FingerState",
    "FingerVersion",
    "GraspCurrent",
    "GraspDistance",
    "HandState",
    "Heartbeat",
    "Hello",
    "HostReturned",
    "JointControl",
    "JointCurrentLimit",
    "JointSpeed",
    "JointState",
    "JointTarget",
    "KnuckleContact",
    "LeaseAcquire",
    "LeaseChanged",
    "LeaseRelease",
    "LeaseTakeOver",
    "MainVersion",
    "Message",
    "ModeNotSupported",
    "NetworkSettings",
    "Overload",
    "PalmState",
    "ParamValue",
    "ProductTypeReply",
    "QueryFingerConfigVersion",
    "QueryFingerVersion",
    "QueryMainVersion",
    "QueryNetwork",
    "QueryProductType",
    "QueryReportRate",
    "ReadOnlyParameter",
    "Reject",
    "Release",
    "ReportRate",
    "Reset",
    "ResetNetwork",
    "RtkpClear",
    "RtkpGet",
    "RtkpRecord",
    "RtkpReport",
    "SetMaxCurrent",
    "SetNetwork",
    "SetPosture",
    "SetReportRate",
    "SetSpeed",
    "Stop",
    "UnknownParameter",
    "WatchdogFired",
    "Welcome",
    "decode",
    "encode",
    "message_class",
    "reply_class",
]


class ModeNotSupported(RangeError):
    """A joint asked for a control mode it does not have (palm joints: position only)."""


class UnknownParameter(RangeError):
    """A parameter id that :mod:`protocol.params` does not define."""


class ReadOnlyParameter(RangeError):
    """A write to a read-only parameter (the runtime key parameters)."""


class Direction(enum.Enum):
    """Who sends a message."""

    TO_HAND = "host → hand"
    TO_HOST = "hand → host"


# ---------------------------------------------------------------------------------------------
# Field specs used throughout (units and steps from protocol.units)

SLOT = Scalar("u8", 0, SLOT_COUNT - 1, doc="slot: 0 palm, 1..6 fingers (3F: 1 L, 2 R, 3 middle)")
FINGER = Scalar("u8", 1, SLOT_COUNT - 1, doc="finger slot 1..6")
JOINT = Scalar("u8", 0, 1, doc="joint: 0 knuckle base (palm: A), 1 outer (palm: B)")
REF_SEQ = Scalar("u16", 0, 0xFFFF, doc="sequence number of the request this answers")
TIMESTAMP = Scalar("u64", 0, 2**64 - 1, unit_name="µs", doc="device time since power-up")
FAULTS = Scalar("u16", 0, 0xFFFF, enum=FaultBits, doc="fault flags")
ANGLE_STATE = Scalar("i16", -327.68, 327.67, 0.01, "°", doc="measured joint angle")
VELOCITY_STATE = Scalar("i16", -3276.8, 3276.7, 0.1, "°/s", doc="measured joint velocity")
CURRENT_STATE = Scalar("i16", -32768, 32767, 1.0, "mA", doc="measured motor current")
TEMPERATURE_STATE = Scalar("i16", -3276.8, 3276.7, 0.1, "°C", doc="motor temperature")
FORCE_CHANNEL = Scalar("u16", 0, 65535, 1.0, "mN", doc="one film sensor's force")
CONTACT = Scalar("i16", -327.68, 327.67, 0.01, "mm", doc="contact position")
POSTURE = Scalar("u8", 0, 2, enum=Posture, doc="parallel posture")
NAME = Text(limits.CLIENT_NAME_MAX_BYTES, doc="client's name, shown to other clients")
VERSION_TEXT = Text(limits.VERSION_TEXT_MAX_BYTES, doc="version string")


# ---------------------------------------------------------------------------------------------
# Message base and registry


class Message(Record):
    """Base of every host message. ``TYPE`` is the frame's type code."""

    __slots__ = ()
    TYPE: ClassVar[int] = -1
    DIRECTION: ClassVar[Direction] = Direction.TO_HAND
    REPLY: ClassVar[str | None] = ""
    """Name of the message that answers this one; "" means an Ack, None means no answer at all
    (Heartbeat, and every hand → host message). A Reject may answer any request."""


REGISTRY: dict[int, type[Message]] = {}
"""Type code → message class."""

M = TypeVar("M", bound=Message)


def message(type_code: int, direction: Direction, reply: str | None = "") -> Any:
    """Register a message dataclass under ``type_code`` and derive its payload layout."""

    def register(cls: type[M]) -> type[M]:
        if not 0 < type_code <= 0xFF:
            raise ValueError(f"type code {type_code:#x} outside 0x01…0xFF")
        if type_code in REGISTRY:
            raise ValueError(f"type code {type_code:#04x} used twice")
        record(cls)
        cls._layout = cs.Struct(*[name / spec.layout() for name, spec in cls._specs], cs.Terminated)
        cls.TYPE = type_code
        cls.DIRECTION = direction
        cls.REPLY = reply if direction is Direction.TO_HAND else None
        REGISTRY[type_code] = cls
        return cls

    return register


def message_class(type_code: int) -> type[Message]:
    """The class registered for ``type_code``; :class:`UnknownMessage` if there is none."""
    try:
        return REGISTRY[type_code]
    except KeyError:
        raise UnknownMessage(f"no host message has type code {type_code:#04x}") from None


def reply_class(cls: type[Message]) -> type[Message] | None:
    """The message class that answers ``cls``: its reply, Ack, or None where nothing answers.

    A Reject may answer any request instead.
    """
    if cls.REPLY is None:
        return None
    if cls.REPLY == "":
        return Ack
    for other in REGISTRY.values():
        if other.__name__ == cls.REPLY:
            return other
    raise LookupError(f"{cls.__name__}.REPLY names unknown message {cls.REPLY}")


def encode(msg: Message) -> bytes:
    """The payload bytes of ``msg`` (already validated at construction)."""
    cls = type(msg)
    if cls.TYPE not in REGISTRY or REGISTRY[cls.TYPE] is not cls:
        raise UnknownMessage(f"{cls.__name__} is not a registered host message")
    packer = record_packer(cls)  # struct, where every field allows: the same bytes, ~6× faster
    if packer is not None:
        out = bytearray()
        packer(msg, out)
        return bytes(out)
    return bytes(cls.compiled().build(msg.to_raw()))


def decode(type_code: int, payload: bytes) -> Message:
    """The message of type ``type_code`` held in ``payload``.

    Raises :class:`UnknownMessage` for an unregistered type, :class:`PayloadError` for a payload
    of the wrong size or layout, and :class:`RangeError` for values outside their ranges.
    """
    cls = message_class(type_code)
    layout = cls.compiled()
    parsed = guard(lambda: layout.parse(payload), f"{cls.__name__} payload")
    return guard(lambda: cls.from_raw(parsed), f"{cls.__name__} payload")


def _tx(code: int, reply: str | None = "") -> Any:
    return message(code, Direction.TO_HAND, reply)


def _rx(code: int) -> Any:
    return message(code, Direction.TO_HOST)


# ---------------------------------------------------------------------------------------------
# Nested records


@record
@dataclass(frozen=True, slots=True)
class JointTarget(Record):
    """One joint's target. ``value`` is in the mode's unit: position °, current mA, velocity °/s,
    force mN. Joints not listed in a :class:`JointControl` are left alone.

    Limits (:mod:`protocol.host.limits`): finger angles ±90°, palm angles −90…150°; current
    joint 0 ≤ 700 mA, joint 1 ≤ 400 mA; velocity ±1000 °/s; force 0…29 419 mN. Palm joints take
    position targets only (:class:`ModeNotSupported`).
    """

    slot: int = wire(SLOT)
    joint: int = wire(JOINT)
    mode: JointMode = wire(
        Scalar("u8", 0, 3, enum=JointMode, doc="POSITION=0, CURRENT=1, VELOCITY=2, FORCE=3")
    )
    value: float = wire(
        Scalar(
            "i16",
            -32768,
            32767,
            None,
            "mode unit",
            doc="target in the mode's unit: ° (0.01), mA (1), °/s (0.1), mN (1)",
        )
    )

    # the value's field spec only bounds the raw integer; _check applies the mode's range
    @staticmethod
    def value_spec(slot: int, joint: int, mode: JointMode) -> Scalar:
        """The spec of ``value`` for this slot, joint and mode."""
        return _TARGET_SPECS[(slot == PALM_SLOT, joint, mode)]

    def __post_init__(self) -> None:
        for field_name, spec in JointTarget._specs[:3]:
            canonical = spec.check(getattr(self, field_name), f"JointTarget.{field_name}")
            object.__setattr__(self, field_name, canonical)
        if self.slot == PALM_SLOT and self.mode is not JointMode.POSITION:
            raise ModeNotSupported(
                f"JointTarget: palm joint {self.joint} takes position targets only, "
                f"not {self.mode.name.lower()}"
            )
        spec = self.value_spec(self.slot, self.joint, self.mode)
        where = f"JointTarget(slot {self.slot}, joint {self.joint}, {self.mode.name}).value"
        object.__setattr__(self, "value", spec.check(self.value, where))

    def to_raw(self) -> dict[str, Any]:
        spec = self.value_spec(self.slot, self.joint, self.mode)
        return {
            "slot": self.slot,
            "joint": self.joint,
            "mode": int(self.mode),
            "value": spec.to_raw(self.value),
        }

    @classmethod
    def from_raw(cls, raw: Any) -> JointTarget:
        try:
            spec = cls.value_spec(raw["slot"], raw["joint"], JointMode(raw["mode"]))
        except (KeyError, ValueError):
            return cls(raw["slot"], raw["joint"], raw["mode"], raw["value"])  # raises RangeError
        return cls(raw["slot"], raw["joint"], raw["mode"], spec.from_raw(raw["value"]))


def _target_specs() -> dict[tuple[bool, int, JointMode], Scalar]:
    out: dict[tuple[bool, int, JointMode], Scalar] = {}
    for palm in (False, True):
        for joint in (0, 1):
            if palm:
                lo, hi = limits.PALM_ANGLE_MIN_DEG, limits.PALM_ANGLE_MAX_DEG
            else:
                lo, hi = -limits.FINGER_ANGLE_LIMIT_DEG, limits.FINGER_ANGLE_LIMIT_DEG
            out[(palm, joint, JointMode.POSITION)] = Scalar("i16", lo, hi, 0.01, "°")
            i_max = limits.JOINT_CURRENT_LIMIT_MA[joint]
            out[(palm, joint, JointMode.CURRENT)] = Scalar("i16", -i_max, i_max, 1.0, "mA")
            v_max = limits.VELOCITY_LIMIT_DPS
            out[(palm, joint, JointMode.VELOCITY)] = Scalar("i16", -v_max, v_max, 0.1, "°/s")
            f_max = limits.FORCE_TARGET_MAX_MN
            out[(palm, joint, JointMode.FORCE)] = Scalar("i16", 0, f_max, 1.0, "mN")
    return out


_TARGET_SPECS = _target_specs()


def _check_unique_joints(items: tuple[Any, ...], what: str) -> None:
    seen: set[tuple[int, int]] = set()
    for item in items:
        key = (item.slot, item.joint)
        if key in seen:
            raise RangeError(f"{what}: slot {item.slot} joint {item.joint} is listed twice")
        seen.add(key)


@record
@dataclass(frozen=True, slots=True)
class JointCurrentLimit(Record):
    """A joint's maximum motor current (joint 0 ≤ 700 mA, joint 1 ≤ 400 mA)."""

    slot: int = wire(SLOT)
    joint: int = wire(JOINT)
    current_ma: float = wire(Scalar("u16", 0, 700, 1.0, "mA", doc="maximum current"))

    def _check(self) -> None:
        i_max = limits.JOINT_CURRENT_LIMIT_MA[self.joint]
        if self.current_ma > i_max:
            raise RangeError(
                f"JointCurrentLimit.current_ma: {self.current_ma:g} mA is above joint "
                f"{self.joint}'s limit of {i_max} mA"
            )


@record
@dataclass(frozen=True, slots=True)
class JointSpeed(Record):
    """A joint's speed for position moves."""

    slot: int = wire(SLOT)
    joint: int = wire(JOINT)
    speed_dps: float = wire(
        Scalar("u16", 0.1, limits.VELOCITY_LIMIT_DPS, 0.1, "°/s", doc="speed of position moves")
    )


@record
@dataclass(frozen=True, slots=True)
class ParamValue(Record):
    """One parameter's value, checked against :mod:`protocol.params` (id, type and range).

    On the wire: id u16, type u8 (:class:`protocol.params.ParamType`), then the 32 value bits
    (uint32, int32 or float32, little-endian), so a reader without the catalogue can still decode
    it. Integer parameters hold ``int`` values; float32 ones a float rounded to float32.
    """

    param_id: int = wire(Scalar("u16", 0, 0xFFFF, doc="parameter id (protocol.params)"))
    value: float = wire(Scalar("u32", 0, 0xFFFF_FFFF, doc="value in the parameter's type and unit"))

    def __post_init__(self) -> None:
        pid = self.param_id
        if isinstance(pid, bool) or not isinstance(pid, int) or not 0 <= pid <= 0xFFFF:
            raise RangeError(f"ParamValue.param_id: {pid!r} is not a u16")
        try:
            param = catalogue.param_by_id(pid)
        except UnknownMessage:
            raise UnknownParameter(f"ParamValue: no parameter with id {pid:#06x}") from None
        object.__setattr__(self, "value", catalogue.check_value(param, self.value))

    @property
    def param(self) -> catalogue.Param:
        """The catalogue entry of this parameter."""
        return catalogue.param_by_id(self.param_id)

    @classmethod
    def named(cls, name: str, value: float) -> ParamValue:
        """A value for the parameter called ``name`` (e.g. ``"j0.current.max_current"``)."""
        return cls(catalogue.param_by_name(name).id, value)

    def to_raw(self) -> dict[str, Any]:
        param = self.param
        return {
            "param_id": self.param_id,
            "type": int(param.type),
            "value": catalogue.to_raw(param, self.value),
        }

    @classmethod
    def layout(cls) -> cs.Construct:
        return _PARAM_LAYOUT

    @classmethod
    def from_raw(cls, raw: Any) -> ParamValue:
        pid = raw["param_id"]
        try:
            param = catalogue.param_by_id(pid)
        except UnknownMessage:
            raise UnknownParameter(f"ParamValue: no parameter with id {pid:#06x}") from None
        if raw["type"] != int(param.type):
            raise PayloadError(
                f"ParamValue {param.name}: type byte {raw['type']} does not match the "
                f"catalogue's {param.type.name} ({int(param.type)})"
            )
        return cls(pid, catalogue.from_raw(param, raw["value"]))

    @classmethod
    def wire_size(cls) -> tuple[int, int]:
        return 7, 7


_PARAM_LAYOUT = cs.Struct("param_id" / cs.Int16ul, "type" / cs.Int8ul, "value" / cs.Int32ul)
assert {int(t) for t in ParamType} <= {0, 1, 2}


def _params_array(doc: str) -> Array:
    return Array(Nested(ParamValue), 0, limits.PARAMS_PER_PAGE, doc=doc)


def _check_params(items: tuple[ParamValue, ...], what: str, *, rtkp: bool) -> None:
    seen: set[int] = set()
    for p in items:
        if p.param_id in seen:
            raise RangeError(f"{what}: parameter {p.param.name} is listed twice")
        seen.add(p.param_id)
        is_rtkp = p.param.access is catalogue.Access.RO and p.param.name.startswith("rtkp.")
        if rtkp and not is_rtkp:
            raise RangeError(f"{what}: {p.param.name} is not a runtime key parameter")
        if not rtkp and is_rtkp:
            raise RangeError(f"{what}: {p.param.name} is a runtime key parameter, not config")


@record
@dataclass(frozen=True, slots=True)
class JointState(Record):
    """One joint as reported in the state stream."""

    mode: JointMode = wire(Scalar("u8", 0, 4, enum=JointMode, doc="mode (IDLE: not driven)"))
    position_deg: float = wire(ANGLE_STATE)
    velocity_dps: float = wire(VELOCITY_STATE)
    current_ma: float = wire(CURRENT_STATE)
    temperature_c: float = wire(TEMPERATURE_STATE)


@record
@dataclass(frozen=True, slots=True)
class KnuckleContact(Record):
    """A knuckle module's combined force and contact point along the knuckle (seed eq. 3.3)."""

    force_mn: float = wire(
        Scalar("u16", 0, 65535, 1.0, "mN", doc="combined force F_c = Σ F_si (range 20 N)")
    )
    position_mm: float = wire(
        Scalar("i16", -327.68, 327.67, 0.01, "mm", doc="contact point x_c along the knuckle")
    )


_JOINTS = Array(Nested(JointState), 2, 2, fixed=True, doc="joint 0, joint 1")
_CHANNELS = Array(FORCE_CHANNEL, 4, 4, fixed=True, doc="the 4 film sensors' forces")


@record
@dataclass(frozen=True, slots=True)
class FingerState(Record):
    """One present finger: its joints, its 4 film sensors and its 2 knuckle modules.

    ``channels`` are the raw film-sensor forces (module 0: channels 0, 1; module 1: 2, 3);
    ``modules`` the combined force and contact point of knuckle module 0 (proximal) and 1 (distal).
    """

    slot: int = wire(FINGER)
    faults: FaultBits = wire(FAULTS)
    joints: tuple[JointState, JointState] = wire(_JOINTS)
    channels: tuple[float, float, float, float] = wire(_CHANNELS)
    modules: tuple[KnuckleContact, KnuckleContact] = wire(
        Array(Nested(KnuckleContact), 2, 2, fixed=True, doc="knuckle module 0, 1")
    )


@record
@dataclass(frozen=True, slots=True)
class PalmState(Record):
    """The palm (pico board): its two rotation joints and its 4-sensor tactile module (eq. 3.4).

    On the 2F a knuckle module replaces the palm module (seed §4.3): channels 2, 3 and
    ``contact_z_mm`` then read 0.
    """

    faults: FaultBits = wire(FAULTS)
    joints: tuple[JointState, JointState] = wire(_JOINTS)
    channels: tuple[float, float, float, float] = wire(_CHANNELS)
    force_mn: float = wire(
        Scalar("u16", 0, 65535, 1.0, "mN", doc="combined force F_c (range 40 N)")
    )
    contact_y_mm: float = wire(CONTACT)
    contact_z_mm: float = wire(CONTACT)


# ---------------------------------------------------------------------------------------------
# 0x0_ session: hello, heartbeat, ack/reject, watchdog, lease


@_tx(0x01, reply="Welcome")
@dataclass(frozen=True, slots=True)
class Hello(Message):
    """The host's first message on a connection: its name and protocol version."""

    protocol_version: int = wire(Scalar("u8", 0, 255, doc="the version the host speaks"))
    client_name: str = wire(NAME, "")


@_rx(0x02)
@dataclass(frozen=True, slots=True)
class Welcome(Message):
    """The hand's answer to Hello: what it is and what it allows."""

    ref_seq: int = wire(REF_SEQ)
    protocol_version: int = wire(Scalar("u8", 0, 255, doc="the version the hand speaks"))
    product: ProductType = wire(Scalar("u8", 2, 5, enum=ProductType, doc="hand variant"))
    main_version: str = wire(VERSION_TEXT)
    max_payload: int = wire(Scalar("u16", 0, 0xFFFF, unit_name="bytes", doc="largest payload"))
    report_rate_hz: int = wire(
        Scalar("u8", limits.REPORT_RATE_MIN_HZ, limits.REPORT_RATE_MAX_HZ, unit_name="Hz")
    )
    present_mask: int = wire(Scalar("u8", 0, 0x7F, doc="bit n set: slot n is present"))
    lease: LeaseRole = wire(Scalar("u8", 0, 2, enum=LeaseRole, doc="this client's lease role"))


@_tx(0x03, reply=None)
@dataclass(frozen=True, slots=True)
class Heartbeat(Message):
    """Keep-alive from the host; feeds the host watchdog (no reply)."""

    host_time_ms: int = wire(
        Scalar("u32", 0, 0xFFFF_FFFF, unit_name="ms", doc="host clock, for latency logs"), 0
    )


@_rx(0x04)
@dataclass(frozen=True, slots=True)
class Ack(Message):
    """The request ``ref_seq`` (type ``ref_type``) was accepted."""

    ref_seq: int = wire(REF_SEQ)
    ref_type: int = wire(Scalar("u8", 0, 255, doc="type code of the request"))


@_rx(0x05)
@dataclass(frozen=True, slots=True)
class Reject(Message):
    """The request ``ref_seq`` was refused: a code and a reason a person can act on."""

    ref_seq: int = wire(REF_SEQ)
    ref_type: int = wire(Scalar("u8", 0, 255, doc="type code of the request"))
    code: RejectCode = wire(Scalar("u8", 1, len(RejectCode) - 1, enum=RejectCode, doc="why"))
    reason: str = wire(Text(limits.REASON_MAX_BYTES, doc="human-readable reason"), "")


@_tx(0x06)
@dataclass(frozen=True, slots=True)
class ConfigureWatchdog(Message):
    """Arm (or, with ``timeout_ms`` 0, disarm) the host watchdog.

    With no Heartbeat (or other host frame) for ``timeout_ms``, the hand applies ``behaviour``
    and sends :class:`WatchdogFired`; when the host is heard again, :class:`HostReturned`.
    """

    timeout_ms: int = wire(
        Scalar("u16", 0, limits.WATCHDOG_MAX_TIMEOUT_MS, unit_name="ms", doc="0 = off, else ≥ 50")
    )
    behaviour: WatchdogBehaviour = wire(
        Scalar("u8", 0, 1, enum=WatchdogBehaviour, doc="HOLD=0, STOP=1"), WatchdogBehaviour.HOLD
    )

    def _check(self) -> None:
        if 0 < self.timeout_ms < limits.WATCHDOG_MIN_TIMEOUT_MS:
            raise RangeError(
                f"ConfigureWatchdog.timeout_ms: {self.timeout_ms} ms; use 0 (off) or "
                f"{limits.WATCHDOG_MIN_TIMEOUT_MS}…{limits.WATCHDOG_MAX_TIMEOUT_MS} ms"
            )


@_tx(0x08)
@dataclass(frozen=True, slots=True)
class LeaseAcquire(Message):
    """Ask for the control lease (Reject LEASE_HELD when another client holds it)."""

    client_name: str = wire(NAME, "")


@_tx(0x09)
@dataclass(frozen=True, slots=True)
class LeaseRelease(Message):
    """Give the control lease back (Reject NOT_LEASE_HOLDER if this client does not hold it)."""


@_tx(0x0A)
@dataclass(frozen=True, slots=True)
class LeaseTakeOver(Message):
    """Take the control lease from whoever holds it (explicit; the old holder is told)."""

    client_name: str = wire(NAME, "")


# ---------------------------------------------------------------------------------------------
# 0x1_ queries and replies


@_tx(0x10, reply="MainVersion")
@dataclass(frozen=True, slots=True)
class QueryMainVersion(Message):
    """Read the main board's firmware version (vendor ``hand_read_main_version``)."""


@_rx(0x11)
@dataclass(frozen=True, slots=True)
class MainVersion(Message):
    """The main board's firmware version."""

    ref_seq: int = wire(REF_SEQ)
    version: str = wire(VERSION_TEXT)


@_tx(0x12, reply="FingerVersion")
@dataclass(frozen=True, slots=True)
class QueryFingerVersion(Message):
    """Read a board's firmware version (vendor ``hand_read_finger_version``)."""

    slot: int = wire(SLOT)


@_rx(0x13)
@dataclass(frozen=True, slots=True)
class FingerVersion(Message):
    """A board's firmware version."""

    ref_seq: int = wire(REF_SEQ)
    slot: int = wire(SLOT)
    version: str = wire(VERSION_TEXT)


@_tx(0x14, reply="FingerConfigVersion")
@dataclass(frozen=True, slots=True)
class QueryFingerConfigVersion(Message):
    """Read a board's configuration version (vendor ``hand_read_finger_config_version``)."""

    slot: int = wire(SLOT)


@_rx(0x15)
@dataclass(frozen=True, slots=True)
class FingerConfigVersion(Message):
    """A board's configuration version and state (vendor proto ``config_common``)."""

    ref_seq: int = wire(REF_SEQ)
    slot: int = wire(SLOT)
    version_num: int = wire(Scalar("u32", 0, 0xFFFF_FFFF, doc="config version number"))
    version_name: str = wire(VERSION_TEXT)
    state: ConfigState = wire(Scalar("u8", 0, 3, enum=ConfigState, doc="config state"))


@_tx(0x16, reply="ProductTypeReply")
@dataclass(frozen=True, slots=True)
class QueryProductType(Message):
    """Read the hand variant (vendor ``hand_read_product_type``)."""


@_rx(0x17)
@dataclass(frozen=True, slots=True)
class ProductTypeReply(Message):
    """The hand variant."""

    ref_seq: int = wire(REF_SEQ)
    product: ProductType = wire(Scalar("u8", 2, 5, enum=ProductType, doc="hand variant"))


@_tx(0x18, reply="ReportRate")
@dataclass(frozen=True, slots=True)
class QueryReportRate(Message):
    """Read the state stream's rate (vendor ``get_hand_report_rate``)."""


@_rx(0x19)
@dataclass(frozen=True, slots=True)
class ReportRate(Message):
    """The state stream's rate."""

    ref_seq: int = wire(REF_SEQ)
    rate_hz: int = wire(
        Scalar("u8", limits.REPORT_RATE_MIN_HZ, limits.REPORT_RATE_MAX_HZ, unit_name="Hz")
    )


@_tx(0x1A, reply="NetworkSettings")
@dataclass(frozen=True, slots=True)
class QueryNetwork(Message):
    """Read the hand's Ethernet settings."""


def _check_network(ip: str, netmask: str, gateway: str, what: str) -> None:
    try:
        net = ipaddress.IPv4Network(f"{ip}/{netmask}", strict=False)
    except ValueError:
        raise RangeError(f"{what}: {netmask} is not a contiguous netmask") from None
    if net.prefixlen == 0 or net.prefixlen > 30:
        raise RangeError(f"{what}: netmask /{net.prefixlen} leaves no room for hosts")
    addr = ipaddress.IPv4Address(ip)
    if addr.is_multicast or addr.is_loopback or addr.is_unspecified or addr.is_reserved:
        raise RangeError(f"{what}: {ip} cannot be a host address")
    if addr in (net.network_address, net.broadcast_address):
        raise RangeError(f"{what}: {ip} is the network or broadcast address of {net}")
    gw = ipaddress.IPv4Address(gateway)
    if not gw.is_unspecified:
        if gw not in net or gw in (net.network_address, net.broadcast_address):
            raise RangeError(f"{what}: gateway {gateway} is not a host of {net}")
        if gw == addr:
            raise RangeError(f"{what}: gateway {gateway} is the hand's own address")


@_rx(0x1B)
@dataclass(frozen=True, slots=True)
class NetworkSettings(Message):
    """The hand's Ethernet settings (TCP port 2020)."""

    ref_seq: int = wire(REF_SEQ)
    ip: str = wire(IPv4(doc="the hand's address"))
    netmask: str = wire(IPv4(doc="contiguous netmask"))
    gateway: str = wire(IPv4(doc="gateway (0.0.0.0: none)"))

    def _check(self) -> None:
        _check_network(self.ip, self.netmask, self.gateway, "NetworkSettings")


# ---------------------------------------------------------------------------------------------
# 0x2_ motion commands and settings


@_tx(0x20)
@dataclass(frozen=True, slots=True)
class Stop(Message):
    """Stop driving joints (vendor ``hand_stop()`` / ``hand_stop(finger, joint)``; GUI e-stop).

    ``slot`` and ``joint`` default to 255 (:data:`~protocol.host.enums.ALL`).
    """

    slot: int = wire(Scalar("u8", 0, 255, doc="slot 0..6, or 255 = all"), ALL)
    joint: int = wire(Scalar("u8", 0, 255, doc="joint 0..1, or 255 = both"), ALL)

    def _check(self) -> None:
        if self.slot != ALL and self.slot >= SLOT_COUNT:
            raise RangeError(f"Stop.slot: {self.slot} is neither 0…6 nor 255 (all)")
        if self.joint not in (0, 1, ALL):
            raise RangeError(f"Stop.joint: {self.joint} is neither 0, 1 nor 255 (both)")


@_tx(0x21)
@dataclass(frozen=True, slots=True)
class Reset(Message):
    """Move every joint to zero (vendor ``hand_reset``)."""


@_tx(0x22)
@dataclass(frozen=True, slots=True)
class Release(Message):
    """Every motor off (vendor ``hand_release``): the joints stop being driven and stay where they
    are; the hand does not open. The vendor does not document ``hand_release``: that it cuts the
    drive like STOP(RELEASE) is an assumption. To open the hand, send position targets (the SDK's
    ``Hand.open()``)."""


@_tx(0x23)
@dataclass(frozen=True, slots=True)
class SetPosture(Message):
    """Turn the palm bases to a parallel posture (vendor ``hand_change_paralle_posture``)."""

    posture: Posture = wire(POSTURE)


@_tx(0x24)
@dataclass(frozen=True, slots=True)
class GraspDistance(Message):
    """Parallel grasp closing the fingers to ``distance_mm`` apart (vendor: ≤ 200 mm)."""

    posture: Posture = wire(POSTURE)
    distance_mm: float = wire(
        Scalar("u16", 0, limits.GRASP_DISTANCE_MAX_MM, 0.1, "mm", doc="target distance")
    )


@_tx(0x25)
@dataclass(frozen=True, slots=True)
class GraspCurrent(Message):
    """Parallel grasp at a current pair: joint 0 ≤ 700 mA, joint 1 ≤ 400 mA."""

    posture: Posture = wire(POSTURE)
    current0_ma: float = wire(
        Scalar("u16", 0, limits.JOINT_CURRENT_LIMIT_MA[0], 1.0, "mA", doc="joint 0 current")
    )
    current1_ma: float = wire(
        Scalar("u16", 0, limits.JOINT_CURRENT_LIMIT_MA[1], 1.0, "mA", doc="joint 1 current")
    )


@_tx(0x26)
@dataclass(frozen=True, slots=True)
class JointControl(Message):
    """Targets for any set of joints, each in its own mode; joints not listed are left alone.

    Replaces the vendor's vector command with its 9999 "no motion" sentinel (§2.9 item 1): a
    joint is either listed or untouched, and each (slot, joint) at most once.
    """

    targets: tuple[JointTarget, ...] = wire(
        Array(Nested(JointTarget), 1, SLOT_COUNT * 2, doc="joint targets")
    )

    def _check(self) -> None:
        _check_unique_joints(self.targets, "JointControl.targets")


@_tx(0x27)
@dataclass(frozen=True, slots=True)
class SetMaxCurrent(Message):
    """Maximum motor current per joint (vendor ``hand_set_max_current``)."""

    limits: tuple[JointCurrentLimit, ...] = wire(
        Array(Nested(JointCurrentLimit), 1, SLOT_COUNT * 2, doc="per-joint limits")
    )

    def _check(self) -> None:
        _check_unique_joints(self.limits, "SetMaxCurrent.limits")


@_tx(0x28)
@dataclass(frozen=True, slots=True)
class SetSpeed(Message):
    """Speed of position moves per joint (vendor ``hand_set_speed``)."""

    speeds: tuple[JointSpeed, ...] = wire(
        Array(Nested(JointSpeed), 1, SLOT_COUNT * 2, doc="per-joint speeds")
    )

    def _check(self) -> None:
        _check_unique_joints(self.speeds, "SetSpeed.speeds")


@_tx(0x29)
@dataclass(frozen=True, slots=True)
class SetReportRate(Message):
    """The state stream's rate, 1…60 Hz (vendor ``set_report_rate``)."""

    rate_hz: int = wire(
        Scalar("u8", limits.REPORT_RATE_MIN_HZ, limits.REPORT_RATE_MAX_HZ, unit_name="Hz")
    )


# ---------------------------------------------------------------------------------------------
# 0x3_ finger maintenance: runtime key parameters and configuration


@_tx(0x30, reply="RtkpReport")
@dataclass(frozen=True, slots=True)
class RtkpGet(Message):
    """Read a board's runtime key parameters (vendor ``hand_rtkp_get``)."""

    slot: int = wire(SLOT)


@_rx(0x31)
@dataclass(frozen=True, slots=True)
class RtkpReport(Message):
    """A board's runtime key parameters (``rtkp.*`` of :mod:`protocol.params`)."""

    ref_seq: int = wire(REF_SEQ)
    slot: int = wire(SLOT)
    params: tuple[ParamValue, ...] = wire(_params_array("rtkp.* values"))

    def _check(self) -> None:
        _check_params(self.params, "RtkpReport.params", rtkp=True)


@_tx(0x32)
@dataclass(frozen=True, slots=True)
class RtkpRecord(Message):
    """Make a board record its runtime key parameters to flash now (vendor ``hand_rtkp_record``)."""

    slot: int = wire(SLOT)


@_tx(0x33)
@dataclass(frozen=True, slots=True)
class RtkpClear(Message):
    """Clear a board's runtime key parameters (vendor ``hand_rtkp_clear``)."""

    slot: int = wire(SLOT)


@_tx(0x34, reply="ConfigPage")
@dataclass(frozen=True, slots=True)
class ConfigRead(Message):
    """Read page ``page`` of a board's configuration (pages of ≤ 128 parameters, in id order)."""

    slot: int = wire(SLOT)
    page: int = wire(Scalar("u8", 0, 255, doc="page number, from 0"), 0)


@_rx(0x35)
@dataclass(frozen=True, slots=True)
class ConfigPage(Message):
    """One page of a board's configuration; read pages 0…page_count−1 for all of it."""

    ref_seq: int = wire(REF_SEQ)
    slot: int = wire(SLOT)
    page: int = wire(Scalar("u8", 0, 255, doc="this page's number"))
    page_count: int = wire(Scalar("u8", 1, 255, doc="number of pages"))
    params: tuple[ParamValue, ...] = wire(_params_array("config values, in id order"))

    def _check(self) -> None:
        if self.page >= self.page_count:
            raise RangeError(f"ConfigPage: page {self.page} of only {self.page_count}")
        _check_params(self.params, "ConfigPage.params", rtkp=False)


@_tx(0x36)
@dataclass(frozen=True, slots=True)
class ConfigWrite(Message):
    """Write parameters of a board's configuration; ``commit`` also saves it to flash.

    Send many parameters as several ConfigWrites, the last with ``commit`` set. Writing a
    read-only parameter raises :class:`ReadOnlyParameter`.
    """

    slot: int = wire(SLOT)
    params: tuple[ParamValue, ...] = wire(_params_array("values to write"))
    commit: bool = wire(Boolean(doc="save the configuration to flash after this write"), False)

    def _check(self) -> None:
        for p in self.params:
            if p.param.access is catalogue.Access.RO:
                raise ReadOnlyParameter(f"ConfigWrite: {p.param.name} is read-only")
        _check_params(self.params, "ConfigWrite.params", rtkp=False)


@_tx(0x37)
@dataclass(frozen=True, slots=True)
class ConfigReset(Message):
    """Restore a board's factory configuration (its own image: the catalogue's defaults and the
    board's factory calibration); ``commit`` also saves it to flash, replacing what is stored."""

    slot: int = wire(SLOT)
    commit: bool = wire(Boolean(doc="save the factory configuration to flash"), True)


# ---------------------------------------------------------------------------------------------
# 0x4_ network


@_tx(0x40)
@dataclass(frozen=True, slots=True)
class SetNetwork(Message):
    """Set the hand's IPv4 address, netmask and gateway in one step (vendor: three calls)."""

    ip: str = wire(IPv4(doc="the hand's address"))
    netmask: str = wire(IPv4(doc="contiguous netmask"))
    gateway: str = wire(IPv4(doc="gateway (0.0.0.0: none)"))

    def _check(self) -> None:
        _check_network(self.ip, self.netmask, self.gateway, "SetNetwork")


@_tx(0x41)
@dataclass(frozen=True, slots=True)
class ResetNetwork(Message):
    """Restore the factory network settings (vendor ``hand_reset_local_ip``)."""


# ---------------------------------------------------------------------------------------------
# 0x5_ state stream


@_rx(0x50)
@dataclass(frozen=True, slots=True)
class HandState(Message):
    """One sample of the whole hand, sent at the report rate (≤ 60 Hz).

    Variable length: the palm if present, then each present and operational finger in slot order.
    ``present_mask`` bit n is set when slot n is detected (a finger still powering up or booting is
    present without a state entry yet). ``sample_seq`` counts samples, so a gap shows lost ones.
    """

    timestamp_us: int = wire(TIMESTAMP)
    sample_seq: int = wire(Scalar("u32", 0, 0xFFFF_FFFF, doc="sample counter (wraps)"))
    present_mask: int = wire(Scalar("u8", 0, 0x7F, doc="bit n set: slot n is present"))
    palm: PalmState | None = wire(Optional(PalmState, doc="the palm, if its board answers"))
    fingers: tuple[FingerState, ...] = wire(
        Array(Nested(FingerState), 0, SLOT_COUNT - 1, doc="present fingers, ascending slot")
    )

    def _check(self) -> None:
        last = 0
        for finger in self.fingers:
            if finger.slot <= last:
                raise RangeError(
                    f"HandState.fingers: slot {finger.slot} after slot {last}; slots must ascend"
                )
            last = finger.slot
            if not self.present_mask & (1 << finger.slot):
                raise RangeError(
                    f"HandState.fingers: slot {finger.slot} has a state but is not in "
                    f"present_mask {self.present_mask:#04x}"
                )
        if self.palm is not None and not self.present_mask & 1:
            raise RangeError("HandState.palm: a palm state but bit 0 of present_mask is clear")

    def finger(self, slot: int) -> FingerState | None:
        """The state of the finger in ``slot`` (None if it has none)."""
        for f in self.fingers:
            if f.slot == slot:
                return f
        return None

    @property
    def present_slots(self) -> tuple[int, ...]:
        """The slots whose bit is set in ``present_mask``."""
        return tuple(s for s in range(SLOT_COUNT) if self.present_mask & (1 << s))


# ---------------------------------------------------------------------------------------------
# 0x6_ events


@_rx(0x60)
@dataclass(frozen=True, slots=True)
class FingerJoined(Message):
    """A finger in ``slot`` finished power-up and boot and is operational."""

    timestamp_us: int = wire(TIMESTAMP)
    slot: int = wire(FINGER)


@_rx(0x61)
@dataclass(frozen=True, slots=True)
class FingerLeft(Message):
    """The finger in ``slot`` was unplugged (or stopped answering)."""

    timestamp_us: int = wire(TIMESTAMP)
    slot: int = wire(FINGER)


@_rx(0x62)
@dataclass(frozen=True, slots=True)
class Overload(Message):
    """A joint's plunger clutch slipped: outside torque above its bearing limit."""

    timestamp_us: int = wire(TIMESTAMP)
    slot: int = wire(SLOT)
    joint: int = wire(JOINT)


@_rx(0x63)
@dataclass(frozen=True, slots=True)
class Fault(Message):
    """A slot's fault flags changed; ``bits`` is the new set (NONE: cleared)."""

    timestamp_us: int = wire(TIMESTAMP)
    slot: int = wire(SLOT)
    bits: FaultBits = wire(FAULTS)


@_rx(0x64)
@dataclass(frozen=True, slots=True)
class WatchdogFired(Message):
    """No host frame for ``timeout_ms``: the hand applied ``behaviour``."""

    timestamp_us: int = wire(TIMESTAMP)
    timeout_ms: int = wire(Scalar("u16", 1, 0xFFFF, unit_name="ms", doc="the armed timeout"))
    behaviour: WatchdogBehaviour = wire(Scalar("u8", 0, 1, enum=WatchdogBehaviour))


@_rx(0x65)
@dataclass(frozen=True, slots=True)
class HostReturned(Message):
    """The host was heard again after the watchdog fired (joints stay as the watchdog left them)."""

    timestamp_us: int = wire(TIMESTAMP)
    silent_ms: int = wire(Scalar("u32", 0, 0xFFFF_FFFF, unit_name="ms", doc="silence lasted"))


@_rx(0x66)
@dataclass(frozen=True, slots=True)
class CanErrorStateChanged(Message):
    """A CAN node's error state changed (its error counters crossed 96, 128 or 256)."""

    timestamp_us: int = wire(TIMESTAMP)
    node: int = wire(Scalar("u8", 0, 255, doc="CAN node id (protocol.can)"))
    state: CanErrorState = wire(Scalar("u8", 0, 3, enum=CanErrorState))
    tec: int = wire(Scalar("u16", 0, 0xFFFF, doc="transmit error counter"))
    rec: int = wire(Scalar("u16", 0, 0xFFFF, doc="receive error counter"))


@_rx(0x67)
@dataclass(frozen=True, slots=True)
class ConfigBroken(Message):
    """A board's stored configuration failed its check; it runs factory defaults."""

    timestamp_us: int = wire(TIMESTAMP)
    slot: int = wire(SLOT)
    reason: str = wire(Text(limits.REASON_MAX_BYTES, doc="what failed"), "")


@_rx(0x68)
@dataclass(frozen=True, slots=True)
class LeaseChanged(Message):
    """The control lease changed hands; ``role`` is this connection's role now."""

    timestamp_us: int = wire(TIMESTAMP)
    role: LeaseRole = wire(Scalar("u8", 0, 2, enum=LeaseRole))
    holder: str = wire(Text(limits.CLIENT_NAME_MAX_BYTES, doc="holder's name ('' if none)"), "")
