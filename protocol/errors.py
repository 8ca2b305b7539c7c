"""The exception tree of the protocol package.

Every decoder in :mod:`protocol` raises only these (never ``IndexError``, ``struct.error``,
``construct`` errors and the like): callers catch :class:`ProtocolError` and know the input was bad.

::

    ProtocolError
    ├── FrameError          a byte-stream frame is malformed (bad magic, version, length, CRC)
    │   ├── CrcError
    │   ├── FrameTooLarge
    │   └── UnsupportedVersion
    ├── UnknownMessage      an id or message type that the catalogue does not define
    ├── PayloadError        a payload of the wrong size or layout for its message
    └── RangeError          a value outside the range the definition allows (also a ValueError)
"""

from __future__ import annotations


class ProtocolError(Exception):
    """Base of every error raised by :mod:`protocol` for bad input."""


class FrameError(ProtocolError):
    """A byte-stream frame is malformed."""


class CrcError(FrameError):
    """A frame's CRC does not match its contents."""


class FrameTooLarge(FrameError):
    """A frame declares a payload longer than the protocol allows."""


class UnsupportedVersion(FrameError):
    """A frame carries a protocol version this implementation does not speak."""


class UnknownMessage(ProtocolError):
    """A CAN id or host message type that the catalogue does not define."""


class PayloadError(ProtocolError):
    """A payload whose size or layout does not fit its message."""


class RangeError(ProtocolError, ValueError):
    """A value outside the range its definition allows (both ends reject the same values)."""
