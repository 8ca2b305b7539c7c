"""Reject codes of the host link, as data: every code has a description a user can act on.

A device answers a command it will not carry out with a
:class:`~protocol.host.messages.Reject` carrying one of these codes and a human-readable reason;
:func:`reject_code_for` maps the protocol's exceptions to codes, so both ends name the same
failures the same way.
"""

from __future__ import annotations

import enum

from protocol.errors import (
    FrameError,
    PayloadError,
    ProtocolError,
    RangeError,
    UnknownMessage,
    UnsupportedVersion,
)


class RejectCode(enum.IntEnum):
    """Why a command was refused (wire u8). ``description`` says what it means and what to do."""

    description: str

    def __new__(cls, value: int, description: str) -> RejectCode:
        obj = int.__new__(cls, value)
        obj._value_ = value
        obj.description = description
        return obj

    OK = 0, "accepted (never sent in a Reject; used for status fields)"
    UNKNOWN_MESSAGE = 1, "the message type is not defined by this protocol version"
    BAD_VERSION = 2, "the frame's protocol version is not spoken here; upgrade one end"
    BAD_PAYLOAD = 3, "the payload's size or layout does not fit its message type"
    OUT_OF_RANGE = 4, "a value lies outside the range the protocol or the joint allows"
    UNKNOWN_JOINT = 5, "no such slot or joint on this hand variant"
    FINGER_ABSENT = 6, "the addressed finger is not plugged in (or not yet operational)"
    MODE_NOT_SUPPORTED = 7, "the joint does not support that control mode (palm: position only)"
    NOT_LEASE_HOLDER = 8, "another client holds the control lease: acquire or take it over first"
    LEASE_HELD = 9, "the lease is held by another client; take it over explicitly"
    BUSY = 10, "the hand is busy with an earlier request; retry later"
    CONFIG_BROKEN = 11, "the finger's configuration is broken; rewrite it before commanding"
    TIMEOUT = 12, "a board did not answer the main board in time"
    UNKNOWN_PARAMETER = 13, "no parameter with that id in the catalogue"
    READ_ONLY = 14, "the parameter cannot be written"
    NOT_SUPPORTED = 15, "this hand variant or firmware does not offer the command"
    INTERNAL = 16, "an internal error of the device; its log has details"


def reject_code_for(exc: ProtocolError) -> RejectCode:
    """The reject code a device sends for a request that raised ``exc`` while decoding."""
    from protocol.host.messages import ModeNotSupported, ReadOnlyParameter, UnknownParameter

    if isinstance(exc, UnsupportedVersion):
        return RejectCode.BAD_VERSION
    if isinstance(exc, UnknownMessage):
        return RejectCode.UNKNOWN_MESSAGE
    if isinstance(exc, ModeNotSupported):
        return RejectCode.MODE_NOT_SUPPORTED
    if isinstance(exc, UnknownParameter):
        return RejectCode.UNKNOWN_PARAMETER
    if isinstance(exc, ReadOnlyParameter):
        return RejectCode.READ_ONLY
    if isinstance(exc, RangeError):
        return RejectCode.OUT_OF_RANGE
    if isinstance(exc, PayloadError | FrameError):
        return RejectCode.BAD_PAYLOAD
    return RejectCode.INTERNAL
