"""Every CAN message on the hand's internal bus, as plain data.

Classic CAN 2.0A: 11-bit ids, at most 8 data bytes, Intel (little-endian) signal layout. The codec
(:mod:`protocol.can.codec`), the DBC (:mod:`protocol.can.dbc`), the golden vectors and the docs are
all generated from this module; nothing else defines a frame.

Id scheme: ``id = (function << 4) | node``. The 7-bit function code is the priority (a lower id
wins arbitration), so the order of :data:`MESSAGES` is the order in which the bus serves them:
STOP and SYNC first, then faults, then commands, telemetry, slow status, parameters and heartbeat.
Functions ``0x58``/``0x60``/``0x70`` copy CANopen's SDO-response / SDO-request / heartbeat bases,
which bus engineers recognise in a trace.

Nodes (4 bits): 0 = the main board (bus master; broadcasts carry node 0), 1…6 = finger slots
(vendor ids 1 left, 2 right, 3 middle; 4…6 the spare slots of a 5-finger hand), 7…14 = extra
actuators on the spare ports, 15 = reserved. A node id follows the slot a finger is plugged into,
never the finger. Messages the main board sends to one node carry the *destination* node; messages
a node sends carry the *source* node.

Units (one LSB each, the same as :mod:`protocol.units`): angle 0.01 deg, velocity 0.1 deg/s,
current 1 mA, force 1 mN, temperature 0.1 degC, voltage 1 mV. Units are written in ASCII (``deg``,
``degC``) so DBC tools on any code page read them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag

from protocol import units
from protocol.params import ConfigState, ParamType

__all__ = [
    "ACTUATOR_NODES",
    "DEVICE_NODES",
    "FINGER_NODES",
    "MAIN_NODE",
    "MESSAGES",
    "FaultFlag",
    "JointMode",
    "MessageDef",
    "NodeState",
    "ParamOp",
    "ParamStatus",
    "SignalDef",
    "StopAction",
    "node_name",
]

MAIN_NODE = 0
"""The main board: bus master, sender of broadcasts."""
FINGER_NODES = tuple(range(1, 7))
"""Finger slots: 1 left, 2 right, 3 middle (vendor ``FINGER_ID_1..3``), 4…6 spare slots."""
ACTUATOR_NODES = tuple(range(7, 15))
"""Extra actuators on the main board's spare ports."""
DEVICE_NODES = FINGER_NODES + ACTUATOR_NODES
"""Every node that is not the main board."""
ALL_NODES = (MAIN_NODE, *DEVICE_NODES)
NODE_BITS = 4
FUNCTION_BITS = 7


def node_name(node: int) -> str:
    """The DBC node name of ``node`` (``MAIN``, ``FINGER_3``, ``ACTUATOR_7``)."""
    if node == MAIN_NODE:
        return "MAIN"
    if node in FINGER_NODES:
        return f"FINGER_{node}"
    if node in ACTUATOR_NODES:
        return f"ACTUATOR_{node}"
    raise ValueError(f"node {node} is not used on the bus (0…14)")


class JointMode(IntEnum):
    """Control mode of one joint (0…3 are the vendor's modes)."""

    POSITION = 0
    CURRENT = 1
    VELOCITY = 2
    FORCE = 3
    HOLD = 4
    """Hold the present angle (position loop on the angle at the moment the command arrives)."""
    OFF = 5
    """Motor driver off; the joint is free (joint 1's worm gear still holds it: hand-spec §2)."""


class StopAction(IntEnum):
    """What a STOP broadcast makes the addressed nodes do."""

    HOLD = 0
    """Emergency stop: every joint holds where it is (vendor ``hand_stop``)."""
    RELEASE = 1
    """Every motor off (vendor ``hand_release``)."""


class NodeState(IntEnum):
    """Life-cycle state of a node, in HEARTBEAT and STATUS."""

    BOOT = 0
    CALIBRATING = 1
    OPERATIONAL = 2
    FAULT = 3
    """A fault latched the motors off; a STOP(RELEASE) followed by a COMMAND clears it."""
    CONFIG = 4
    """Config or firmware being written (config.state UPDATE); motion commands are refused."""
    STOPPED = 5
    """After a STOP until the next COMMAND."""


class FaultFlag(IntFlag):
    """The fault bits of FAULT.faults, FAULT.raised and STATUS.faults."""

    NONE = 0
    OVERLOAD_J0 = 1 << 0
    """Joint 0's plunger clutch slipped (torque above its bearing limit)."""
    OVERLOAD_J1 = 1 << 1
    OVER_TEMPERATURE_J0 = 1 << 2
    OVER_TEMPERATURE_J1 = 1 << 3
    OVER_CURRENT_J0 = 1 << 4
    """Motor current above ``max_current``."""
    OVER_CURRENT_J1 = 1 << 5
    ANGLE_LIMIT_J0 = 1 << 6
    """Angle outside the sensor window (``angle_min``…``angle_max``)."""
    ANGLE_LIMIT_J1 = 1 << 7
    CAN_ERROR_WARNING = 1 << 8
    """MCP2515 EWARN: TEC or REC ≥ 96."""
    CAN_ERROR_PASSIVE = 1 << 9
    """TEC or REC ≥ 128."""
    CAN_BUS_OFF = 1 << 10
    """The node went bus-off (reported once it is back on the bus)."""
    CAN_RX_OVERFLOW = 1 << 11
    """A frame was lost: both MCP2515 receive buffers were full."""
    SUPPLY_LOW = 1 << 12
    """Supply voltage below the brown-out threshold."""
    CONFIG_BROKEN = 1 << 13
    """The stored config failed its check; factory defaults are in use."""
    BOARD_OVER_TEMPERATURE = 1 << 14
    SENSOR_FAULT = 1 << 15
    """An angle, current or force reading is out of its electrical range (open or shorted)."""


class ParamOp(IntEnum):
    """PARAM_REQUEST.op (echoed in PARAM_RESPONSE.op)."""

    READ = 0
    WRITE = 1
    SAVE = 2
    """Write the config to flash."""
    FACTORY_RESET = 3
    """Load factory defaults into RAM (SAVE makes them permanent)."""
    RTKP_RECORD = 4
    """Write a runtime-key-parameter record (vendor ``hand_rtkp_record``)."""
    RTKP_CLEAR = 5
    """Clear the runtime key parameters (vendor ``hand_rtkp_clear``)."""
    READ_RTKP = 6
    """Answer with one PARAM_RESPONSE per runtime key parameter, in id order (``hand_rtkp_get``)."""
    READ_ALL = 7
    """Answer with one PARAM_RESPONSE per config parameter, in id order."""


class ParamStatus(IntEnum):
    """PARAM_RESPONSE.status."""

    OK = 0
    UNKNOWN_ID = 1
    READ_ONLY = 2
    OUT_OF_RANGE = 3
    BUSY = 4
    """The node cannot serve the request now (e.g. a flash write in progress); retry."""
    WRONG_TYPE = 5
    """value_type does not match the parameter's type."""
    FLASH_ERROR = 6
    BAD_OP = 7
    """Unknown op, or an op not allowed in the node's state."""


@dataclass(frozen=True)
class SignalDef:
    """One signal: bits ``start`` … ``start + length - 1`` of the little-endian payload.

    Physical value = raw × ``scale`` + ``offset`` (as in a DBC), in ``unit``; ``minimum`` and
    ``maximum`` are physical and both ends of the bus reject values outside them. ``choices``
    names the values of an enumerated signal (``flags`` names the bits of a bit field).
    ``mux_ids``: the signal is present only while the message's multiplexer has one of these
    values; ``is_multiplexer`` marks that selector.
    """

    name: str
    start: int
    length: int
    signed: bool = False
    scale: float = 1
    offset: float = 0
    unit: str = ""
    minimum: float = 0
    maximum: float = 0
    comment: str = ""
    choices: type[IntEnum] | None = None
    flags: type[IntFlag] | None = None
    is_float: bool = False
    is_multiplexer: bool = False
    mux_ids: tuple[int, ...] | None = None

    @property
    def raw_minimum(self) -> int:
        """The smallest raw value allowed (integer signals)."""
        return round((self.minimum - self.offset) / self.scale)

    @property
    def raw_maximum(self) -> int:
        """The largest raw value allowed (integer signals)."""
        return round((self.maximum - self.offset) / self.scale)

    def choice_names(self) -> Mapping[int, str]:
        """Value → name of an enumerated signal (empty for others)."""
        return {int(m): m.name for m in self.choices} if self.choices else {}


@dataclass(frozen=True)
class MessageDef:
    """One CAN message: its function code, payload and who sends it.

    ``broadcast``: one id (node bits 0), sent by the main board to every node. Otherwise the
    message exists once per node in ``nodes`` (id = function << 4 | node). ``sender`` is
    ``"main"`` (main board → node) or ``"node"`` (node → main board). ``rate`` says when it is
    sent, in words.
    """

    name: str
    function: int
    dlc: int
    sender: str
    signals: tuple[SignalDef, ...]
    comment: str
    rate: str
    broadcast: bool = False
    nodes: tuple[int, ...] = field(default=DEVICE_NODES)

    def frame_id(self, node: int | None = None) -> int:
        """The 11-bit arbitration id (``node`` None for a broadcast)."""
        return (self.function << NODE_BITS) | (0 if node is None else node)

    @property
    def multiplexer(self) -> SignalDef | None:
        """The multiplexer signal, if the message has one."""
        return next((s for s in self.signals if s.is_multiplexer), None)

    def signals_for(self, mux: int | None) -> tuple[SignalDef, ...]:
        """The signals present when the multiplexer is ``mux`` (all signals when not muxed)."""
        return tuple(s for s in self.signals if s.mux_ids is None or mux in s.mux_ids)

    @property
    def mux_values(self) -> tuple[int, ...]:
        """The multiplexer values defined (empty when not muxed)."""
        mux = self.multiplexer
        return tuple(mux.choice_names()) if mux is not None else ()


# --- signal builders: one per physical quantity, with the scale from protocol.units -------------

_ANGLE = {"scale": units.ANGLE_LSB_DEG, "unit": "deg"}
_VELOCITY = {"scale": units.VELOCITY_LSB_DPS, "unit": "deg/s"}
_CURRENT = {"scale": 1, "unit": "mA"}  # 1 mA = units.CURRENT_LSB_A
_FORCE = {"scale": 1, "unit": "mN"}  # 1 mN = units.FORCE_LSB_N
_TEMPERATURE = {"scale": units.TEMPERATURE_LSB_C, "unit": "degC"}
_VOLTAGE = {"scale": 1, "unit": "mV"}  # 1 mV = units.VOLTAGE_LSB_V
_F32_MAX = 3.4028234663852886e38


def _sig(
    name: str,
    start: int,
    length: int,
    quantity: Mapping[str, object] | None = None,
    *,
    signed: bool = False,
    minimum: float | None = None,
    maximum: float | None = None,
    comment: str = "",
    choices: type[IntEnum] | None = None,
    flags: type[IntFlag] | None = None,
    unit: str = "",
    mux: tuple[int, ...] | None = None,
    is_multiplexer: bool = False,
    is_float: bool = False,
) -> SignalDef:
    q = dict(quantity or {})
    scale = q.get("scale", 1)
    assert isinstance(scale, int | float)
    unit = str(q.get("unit", unit))
    lo: int | float  # int for integer signals (exact bounds), float for scaled ones
    hi: int | float
    if is_float:
        lo, hi = -_F32_MAX, _F32_MAX
    elif signed:
        lo, hi = -(1 << (length - 1)) * scale, ((1 << (length - 1)) - 1) * scale
    else:
        lo, hi = 0, ((1 << length) - 1) * scale
    if choices is not None:
        lo, hi = int(min(choices)), int(max(choices))
    if isinstance(scale, float):
        lo, hi = round(lo, 6), round(hi, 6)
    return SignalDef(
        name=name,
        start=start,
        length=length,
        signed=signed,
        scale=scale,
        unit=unit,
        minimum=lo if minimum is None else minimum,
        maximum=hi if maximum is None else maximum,
        comment=comment,
        choices=choices,
        flags=flags,
        is_float=is_float,
        is_multiplexer=is_multiplexer,
        mux_ids=mux,
    )


def _flag(name: str, bit: int, comment: str, mux: tuple[int, ...] | None = None) -> SignalDef:
    return _sig(name, bit, 1, minimum=0, maximum=1, comment=comment, mux=mux)


def _value_signals(start: int) -> tuple[SignalDef, ...]:
    """The 32-bit parameter value, typed by the ``value_type`` multiplexer."""
    return (
        _sig(
            "value_u32", start, 32, mux=(ParamType.UINT32,), comment="value of a uint32 parameter"
        ),
        _sig(
            "value_i32",
            start,
            32,
            signed=True,
            mux=(ParamType.INT32,),
            comment="value of an int32 parameter",
        ),
        _sig(
            "value_f32",
            start,
            32,
            is_float=True,
            mux=(ParamType.FLOAT32,),
            comment="value of a float32 parameter (IEEE 754 single)",
        ),
    )


_POS, _CUR, _VEL, _FRC = (
    (JointMode.POSITION,),
    (JointMode.CURRENT,),
    (JointMode.VELOCITY,),
    (JointMode.FORCE,),
)

STOP = MessageDef(
    "STOP",
    0x00,
    3,
    "main",
    (
        _sig("action", 0, 8, choices=StopAction, comment="0 hold where you are, 1 motors off"),
        _sig("node_mask", 8, 16, comment="bit n addresses node n (0xFFFE: every node)"),
    ),
    "Emergency stop or release of the addressed nodes; wins every arbitration.",
    "on event (host stop / release, e-stop)",
    broadcast=True,
    nodes=(),
)

SYNC = MessageDef(
    "SYNC",
    0x01,
    6,
    "main",
    (
        _sig(
            "sequence", 0, 16, comment="counts SYNC frames; nodes echo it in TELEMETRY_CUR/STATUS"
        ),
        _sig("time_us", 16, 32, unit="us", comment="main-board clock at the trigger edge (wraps)"),
    ),
    "Companion of the hardware trigger line: every node samples on the trigger edge and answers "
    "this SYNC with one telemetry set (TELEMETRY_POS, TELEMETRY_CUR, TACTILE).",
    "telemetry rate (comm.telemetry_rate_hz, default 100 Hz)",
    broadcast=True,
    nodes=(),
)

FAULT = MessageDef(
    "FAULT",
    0x02,
    8,
    "node",
    (
        _sig("faults", 0, 16, flags=FaultFlag, comment="fault flags active now (FaultFlag bits)"),
        _sig(
            "raised",
            16,
            16,
            flags=FaultFlag,
            comment="flags raised since the previous FAULT frame (why this one was sent)",
        ),
        _sig("tec", 32, 8, comment="MCP2515 transmit error counter"),
        _sig("rec", 40, 8, comment="MCP2515 receive error counter"),
        _sig("supply_voltage", 48, 16, _VOLTAGE, comment="finger supply at the fault"),
    ),
    "A fault flag was raised or cleared; highest priority a node sends.",
    "on event (each change of the fault flags)",
)

COMMAND = MessageDef(
    "COMMAND",
    0x03,
    6,
    "main",
    (
        _sig(
            "mode",
            0,
            4,
            choices=JointMode,
            is_multiplexer=True,
            comment="control mode for the selected joints; selects which targets follow",
        ),
        _flag("apply_j0", 4, "1: joint 0 takes this command; 0: joint 0 is left alone"),
        _flag("apply_j1", 5, "1: joint 1 takes this command; 0: joint 1 is left alone"),
        _sig("seq", 8, 8, comment="command counter, echoed in STATUS.command_seq"),
        _sig("target_angle_j0", 16, 16, _ANGLE, signed=True, minimum=-180, maximum=180, mux=_POS),
        _sig("target_angle_j1", 32, 16, _ANGLE, signed=True, minimum=-180, maximum=180, mux=_POS),
        _sig(
            "target_current_j0",
            16,
            16,
            _CURRENT,
            signed=True,
            minimum=-2000,
            maximum=2000,
            mux=_CUR,
        ),
        _sig(
            "target_current_j1",
            32,
            16,
            _CURRENT,
            signed=True,
            minimum=-2000,
            maximum=2000,
            mux=_CUR,
        ),
        _sig(
            "target_velocity_j0",
            16,
            16,
            _VELOCITY,
            signed=True,
            minimum=-1000,
            maximum=1000,
            mux=_VEL,
        ),
        _sig(
            "target_velocity_j1",
            32,
            16,
            _VELOCITY,
            signed=True,
            minimum=-1000,
            maximum=1000,
            mux=_VEL,
        ),
        _sig("target_force_j0", 16, 16, _FORCE, signed=True, minimum=0, maximum=30000, mux=_FRC),
        _sig("target_force_j1", 32, 16, _FORCE, signed=True, minimum=0, maximum=30000, mux=_FRC),
    ),
    "Mode and targets of a node's joints. One mode per frame: joints in different modes take "
    "one frame each, the other joint left alone (apply bit 0). HOLD and OFF carry no targets. "
    "The node still checks targets against its config limits.",
    "on event (host commands, at most the host rate of 60 Hz per node)",
)

LIMITS = MessageDef(
    "LIMITS",
    0x04,
    8,
    "main",
    (
        _sig(
            "max_current_j0",
            0,
            16,
            _CURRENT,
            maximum=2000,
            comment="runtime current limit (vendor set_max_current; host caps it at 700 mA)",
        ),
        _sig(
            "max_current_j1",
            16,
            16,
            _CURRENT,
            maximum=2000,
            comment="runtime current limit (host caps it at 400 mA)",
        ),
        _sig("max_speed_j0", 32, 16, _VELOCITY, maximum=3000, comment="runtime speed limit"),
        _sig("max_speed_j1", 48, 16, _VELOCITY, maximum=3000, comment="runtime speed limit"),
    ),
    "Runtime limits of a node's joints (not saved to flash; the config's limits still apply).",
    "on event",
)

TELEMETRY_POS = MessageDef(
    "TELEMETRY_POS",
    0x08,
    8,
    "node",
    (
        _sig("angle_j0", 0, 16, _ANGLE, signed=True, comment="joint 0 angle"),
        _sig("angle_j1", 16, 16, _ANGLE, signed=True, comment="joint 1 angle"),
        _sig("velocity_j0", 32, 16, _VELOCITY, signed=True, comment="joint 0 velocity"),
        _sig("velocity_j1", 48, 16, _VELOCITY, signed=True, comment="joint 1 velocity"),
    ),
    "Joint angles and velocities, sampled at the SYNC trigger edge.",
    "telemetry rate",
)

TELEMETRY_CUR = MessageDef(
    "TELEMETRY_CUR",
    0x09,
    8,
    "node",
    (
        _sig("current_j0", 0, 16, _CURRENT, signed=True, comment="motor 0 current"),
        _sig("current_j1", 16, 16, _CURRENT, signed=True, comment="motor 1 current"),
        _sig(
            "duty_j0",
            32,
            8,
            signed=True,
            unit="%",
            minimum=-100,
            maximum=100,
            comment="motor 0 PWM duty, signed by direction",
        ),
        _sig(
            "duty_j1",
            40,
            8,
            signed=True,
            unit="%",
            minimum=-100,
            maximum=100,
            comment="motor 1 PWM duty, signed by direction",
        ),
        _sig("sync_seq", 48, 16, comment="SYNC.sequence this set was sampled on (skew checks)"),
    ),
    "Motor currents and duties of the same sample as TELEMETRY_POS.",
    "telemetry rate",
)

TACTILE = MessageDef(
    "TACTILE",
    0x0A,
    8,
    "node",
    tuple(
        _sig(
            f"force_{ch}",
            16 * ch,
            16,
            _FORCE,
            comment=f"tactile channel {ch} ({'joint-0 knuckle' if ch < 2 else 'fingertip'} "
            f"module, film sensor {ch % 2})",
        )
        for ch in range(4)
    ),
    "The four tactile channels (two film sensors per knuckle module), calibrated, in mN.",
    "telemetry rate",
)

STATUS = MessageDef(
    "STATUS",
    0x0C,
    7,
    "node",
    (
        _sig("mode_j0", 0, 4, choices=JointMode, comment="mode joint 0 runs in"),
        _sig("mode_j1", 4, 4, choices=JointMode, comment="mode joint 1 runs in"),
        _sig("state", 8, 4, choices=NodeState, comment="node state"),
        _sig("config_state", 12, 2, choices=ConfigState, comment="config.state"),
        _flag("at_target_j0", 14, "joint 0 is within its dead band of the target"),
        _flag("at_target_j1", 15, "joint 1 is within its dead band of the target"),
        _sig("faults", 16, 16, flags=FaultFlag, comment="fault flags active now (FaultFlag bits)"),
        _sig("sync_seq", 32, 16, comment="last SYNC.sequence received"),
        _sig("command_seq", 48, 8, comment="COMMAND.seq of the last command taken"),
    ),
    "Modes, state, fault summary and the last SYNC and COMMAND seen.",
    "comm.status_rate_hz (default 20 Hz) and on each change of mode or state",
)

TEMPERATURE = MessageDef(
    "TEMPERATURE",
    0x0D,
    8,
    "node",
    (
        _sig("temperature_j0", 0, 16, _TEMPERATURE, signed=True, comment="motor 0 temperature"),
        _sig("temperature_j1", 16, 16, _TEMPERATURE, signed=True, comment="motor 1 temperature"),
        _sig("temperature_board", 32, 16, _TEMPERATURE, signed=True, comment="board temperature"),
        _sig("supply_voltage", 48, 16, _VOLTAGE, comment="finger supply voltage"),
    ),
    "Motor and board temperatures and the supply voltage.",
    "comm.temperature_rate_hz (default 5 Hz)",
)

PARAM_RESPONSE = MessageDef(
    "PARAM_RESPONSE",
    0x58,
    8,
    "node",
    (
        _sig("op", 0, 4, choices=ParamOp, comment="the request's op"),
        _sig(
            "value_type",
            4,
            4,
            choices=ParamType,
            is_multiplexer=True,
            comment="type of the value that follows",
        ),
        _sig("param_id", 8, 16, comment="parameter id (protocol.params)"),
        _sig("status", 24, 8, choices=ParamStatus, comment="outcome"),
        *_value_signals(32),
    ),
    "Answer to a PARAM_REQUEST: the value read, or the value now stored after a write.",
    "on request",
)

PARAM_REQUEST = MessageDef(
    "PARAM_REQUEST",
    0x60,
    8,
    "main",
    (
        _sig("op", 0, 4, choices=ParamOp, comment="what to do"),
        _sig(
            "value_type",
            4,
            4,
            choices=ParamType,
            is_multiplexer=True,
            comment="type of the value that follows (WRITE), else UINT32 with value 0",
        ),
        _sig(
            "param_id", 8, 16, comment="parameter id (protocol.params); 0 for ops on the whole set"
        ),
        *_value_signals(32),
    ),
    "Read or write one parameter, save the config, restore defaults, record / clear / read the "
    "runtime key parameters.",
    "on event",
)

HEARTBEAT = MessageDef(
    "HEARTBEAT",
    0x70,
    8,
    "node",
    (
        _sig("firmware_major", 0, 8, comment="firmware version"),
        _sig("firmware_minor", 8, 8),
        _sig("firmware_patch", 16, 8),
        _sig("state", 24, 4, choices=NodeState, comment="node state"),
        _sig("config_state", 28, 2, choices=ConfigState, comment="config.state"),
        _flag("boot", 30, "1 in the first heartbeat after power-up (the boot announcement)"),
        _sig("config_version", 32, 16, comment="config.version"),
        _sig("uptime", 48, 16, unit="s", comment="seconds since power-up (wraps after 18.2 h)"),
    ),
    "Boot announcement and alive signal with firmware and config versions (the main board sends "
    "one too, as node 0).",
    "at boot, then every comm.heartbeat_period_ms (default 1 s)",
    nodes=ALL_NODES,
)

MESSAGES: tuple[MessageDef, ...] = (
    STOP,
    SYNC,
    FAULT,
    COMMAND,
    LIMITS,
    TELEMETRY_POS,
    TELEMETRY_CUR,
    TACTILE,
    STATUS,
    TEMPERATURE,
    PARAM_RESPONSE,
    PARAM_REQUEST,
    HEARTBEAT,
)
"""The catalogue, in priority (id) order."""


def check_catalogue(messages: tuple[MessageDef, ...] = MESSAGES) -> None:
    """Raise ``ValueError`` if a definition is inconsistent (run by the tests and at import)."""
    functions = [m.function for m in messages]
    if functions != sorted(set(functions)):
        raise ValueError("function codes must be unique and listed in priority order")
    for m in messages:
        if not 0 <= m.function < 1 << FUNCTION_BITS or not 0 <= m.dlc <= 8:
            raise ValueError(f"{m.name}: function or DLC out of range")
        if m.broadcast != (not m.nodes):
            raise ValueError(f"{m.name}: a broadcast has no node list, a per-node message has one")
        if m.sender not in ("main", "node"):
            raise ValueError(f"{m.name}: sender must be 'main' or 'node'")
        names = [s.name for s in m.signals]
        if len(set(names)) != len(names):
            raise ValueError(f"{m.name}: duplicate signal name")
        groups = [None] if m.multiplexer is None else list(m.mux_values)
        for mux in groups:
            used = 0
            for s in m.signals_for(mux):
                bits = ((1 << s.length) - 1) << s.start
                if used & bits or s.start + s.length > 8 * m.dlc:
                    raise ValueError(f"{m.name}.{s.name}: overlaps another signal or the DLC")
                used |= bits
        for s in m.signals:
            if not s.minimum <= s.maximum:
                raise ValueError(f"{m.name}.{s.name}: minimum above maximum")
            if s.is_float:
                if s.length != 32:
                    raise ValueError(f"{m.name}.{s.name}: float signals are 32 bits")
                continue
            lo = -(1 << (s.length - 1)) if s.signed else 0
            hi = (1 << (s.length - 1)) - 1 if s.signed else (1 << s.length) - 1
            for bound, raw in ((s.minimum, s.raw_minimum), (s.maximum, s.raw_maximum)):
                if not lo <= raw <= hi or abs(raw * s.scale + s.offset - bound) > 1e-9:
                    raise ValueError(f"{m.name}.{s.name}: {bound} is not a raw value of the signal")


check_catalogue()
