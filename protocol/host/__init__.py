"""The host link: one framing for byte streams (USB serial and TCP) and every host message.

Public API::

    from protocol.host import (
        PROTOCOL_VERSION, MAX_PAYLOAD, MAX_FRAME, Frame, FrameDecoder, encode_frame, decode_frame,
        encode_message, decode_message, messages, RejectCode,
    )

    data = encode_message(messages.SetReportRate(30), seq=7)   # bytes for the wire
    decoder = FrameDecoder()
    for frame in decoder.feed(data):                           # resynchronising stream decoder
        msg = decode_message(frame)                            # -> messages.SetReportRate(30)

See ``framing`` for the frame layout, ``messages`` for the message set, ``codes`` for reject
codes, ``doc`` for the generated reference tables.
"""

from __future__ import annotations

from protocol.host import messages
from protocol.host.codes import RejectCode, reject_code_for
from protocol.host.enums import (
    ALL,
    PALM_SLOT,
    CanErrorState,
    FaultBits,
    JointMode,
    LeaseRole,
    Posture,
    ProductType,
    WatchdogBehaviour,
)
from protocol.host.framing import (
    HEADER_SIZE,
    MAGIC,
    MAX_FRAME,
    MAX_PAYLOAD,
    PROTOCOL_VERSION,
    TRAILER_SIZE,
    DecoderCounters,
    Frame,
    FrameDecoder,
    RejectedFrame,
    decode_frame,
    encode_frame,
)
from protocol.host.messages import Message, decode, encode

__all__ = [
    "ALL",
    "HEADER_SIZE",
    "MAGIC",
    "MAX_FRAME",
    "MAX_PAYLOAD",
    "PALM_SLOT",
    "PROTOCOL_VERSION",
    "TRAILER_SIZE",
    "CanErrorState",
    "DecoderCounters",
    "FaultBits",
    "Frame",
    "FrameDecoder",
    "JointMode",
    "LeaseRole",
    "Message",
    "Posture",
    "ProductType",
    "RejectCode",
    "RejectedFrame",
    "WatchdogBehaviour",
    "decode",
    "decode_frame",
    "decode_message",
    "encode",
    "encode_frame",
    "encode_message",
    "messages",
    "reject_code_for",
]


def encode_message(msg: Message, seq: int) -> bytes:
    """A complete frame (header, payload, CRC) carrying ``msg`` with sequence number ``seq``."""
    return encode_frame(msg.TYPE, seq, encode(msg))


def decode_message(frame: Frame) -> Message:
    """The message a frame carries (UnknownMessage, PayloadError or RangeError if it is bad)."""
    return decode(frame.type, frame.payload)
