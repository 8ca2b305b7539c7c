"""The hand's internal CAN bus: catalogue, codec, DBC export, bus-load budget, docs.

Public API (see :mod:`protocol.can.codec` and :mod:`protocol.can.catalogue`)::

    encode(name, signals, node=None) -> (arbitration_id, data)
    decode(arbitration_id, data, *, strict=True) -> DecodedFrame(name, node, signals)
    message_id(name, node=None) -> int
    message_def(name) -> MessageDef;  message_for_id(arbitration_id) -> (MessageDef, node)
"""

from protocol.can.catalogue import (
    ACTUATOR_NODES,
    DEVICE_NODES,
    FINGER_NODES,
    MAIN_NODE,
    MESSAGES,
    FaultFlag,
    JointMode,
    MessageDef,
    NodeState,
    ParamOp,
    ParamStatus,
    SignalDef,
    StopAction,
    node_name,
)
from protocol.can.codec import (
    DecodedFrame,
    decode,
    encode,
    message_def,
    message_for_id,
    message_id,
)
from protocol.params import ConfigState, ParamType

__all__ = [
    "ACTUATOR_NODES",
    "DEVICE_NODES",
    "FINGER_NODES",
    "MAIN_NODE",
    "MESSAGES",
    "ConfigState",
    "DecodedFrame",
    "FaultFlag",
    "JointMode",
    "MessageDef",
    "NodeState",
    "ParamOp",
    "ParamStatus",
    "ParamType",
    "SignalDef",
    "StopAction",
    "decode",
    "encode",
    "message_def",
    "message_for_id",
    "message_id",
    "node_name",
]
