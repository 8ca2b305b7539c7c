"""The classical CAN frame as the simulator's chips, drivers and bus pass it around.

:class:`CanFrame` is what a controller puts on the wire and what the MCP2515 driver hands to board
firmware. At the python-can boundary it converts to and from :class:`can.Message`
(:meth:`CanFrame.to_message`, :meth:`CanFrame.from_message`) — in one place.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

from mypy_extensions import mypyc_attr

if TYPE_CHECKING:
    import can

SFF_MAX_ID = 0x7FF
"""Largest standard (11-bit) identifier."""
EFF_MAX_ID = 0x1FFF_FFFF
"""Largest extended (29-bit) identifier."""
MAX_DATA = 8
"""Classical CAN carries at most 8 data bytes."""


class FrameError(ValueError):
    """A CAN frame that classical CAN cannot carry (id out of range, too much data, …)."""


class _CanFrameFields(NamedTuple):
    arbitration_id: int
    data: bytes
    is_extended: bool
    is_remote: bool
    dlc: int | None


@mypyc_attr(native_class=False)
class CanFrame(_CanFrameFields):
    """One classical CAN 2.0 frame (data or remote); immutable and hashable.

    :param arbitration_id: 11-bit (standard) or 29-bit (extended) identifier.
    :param data: 0–8 data bytes (empty for a remote frame).
    :param is_extended: True for a 29-bit identifier (CAN 2.0B).
    :param is_remote: True for a remote (RTR) frame; it carries no data.
    :param dlc: the 4-bit DLC on the wire. None (the default) means ``len(data)`` for a data
        frame and 0 for a remote frame; a remote frame may request 0–8 bytes; values 9–15 are
        legal on the wire and still mean 8 data bytes. A value equal to the default is stored as
        None, so equal frames compare equal.
    :raises FrameError: for a frame classical CAN cannot carry.

    (A named tuple rather than a frozen dataclass: a frame is built several times per bus frame
    — chip, drivers, medium — and tuple construction is about three times cheaper.)
    """

    __slots__ = ()

    def __new__(
        cls,
        arbitration_id: int,
        data: bytes = b"",
        is_extended: bool = False,
        is_remote: bool = False,
        dlc: int | None = None,
    ) -> CanFrame:
        limit = EFF_MAX_ID if is_extended else SFF_MAX_ID
        if not 0 <= arbitration_id <= limit:
            kind = "extended" if is_extended else "standard"
            raise FrameError(f"{kind} CAN id 0x{arbitration_id:X} is out of range 0..0x{limit:X}")
        if type(data) is not bytes:
            data = bytes(data)
        n = len(data)
        if n > MAX_DATA:
            raise FrameError(f"classical CAN carries at most 8 data bytes, got {n}")
        if dlc is not None:
            if not 0 <= dlc <= 15:
                raise FrameError(f"DLC must be 0..15, got {dlc}")
            if is_remote:
                if dlc == 0:
                    dlc = None
            elif min(dlc, MAX_DATA) != n:
                raise FrameError(f"DLC {dlc} does not match {n} data bytes")
            elif dlc == n:
                dlc = None
        if is_remote and n:
            raise FrameError("a remote frame carries no data bytes")
        return tuple.__new__(cls, (arbitration_id, data, bool(is_extended), bool(is_remote), dlc))

    @classmethod
    def trusted(
        cls, arbitration_id: int, data: bytes, is_extended: bool, is_remote: bool, dlc: int | None
    ) -> CanFrame:
        """Build a frame without checks, for decoders whose input cannot be out of range (an id
        taken from 11 or 29 register bits, at most 8 data bytes). ``dlc`` must already be None
        where it equals the default. Not for data from outside the simulator."""
        return tuple.__new__(cls, (arbitration_id, data, is_extended, is_remote, dlc))

    @property
    def wire_dlc(self) -> int:
        """The DLC field as transmitted."""
        if self.dlc is not None:
            return self.dlc
        return 0 if self.is_remote else len(self.data)

    def to_message(self, timestamp: float = 0.0, channel: str | int | None = None) -> can.Message:
        """This frame as a :class:`can.Message` (timestamp in seconds)."""
        import can

        return can.Message(
            timestamp=timestamp,
            arbitration_id=self.arbitration_id,
            is_extended_id=self.is_extended,
            is_remote_frame=self.is_remote,
            dlc=self.wire_dlc if self.is_remote else len(self.data),
            data=None if self.is_remote else self.data,
            channel=channel,
            check=False,
        )

    @classmethod
    def from_message(cls, msg: can.Message) -> CanFrame:
        """A :class:`can.Message` as a frame.

        :raises FrameError: for an error frame, a CAN FD frame, or one classical CAN cannot carry.
        """
        if msg.is_error_frame:
            raise FrameError("an error frame is a bus event, not a frame a controller can send")
        if msg.is_fd:
            raise FrameError("CAN FD frames are not supported by the MCP2515 (classical CAN only)")
        if msg.is_remote_frame:
            return cls(msg.arbitration_id, b"", msg.is_extended_id, True, min(msg.dlc, 15))
        return cls(msg.arbitration_id, bytes(msg.data[: msg.dlc]), msg.is_extended_id)

    def __str__(self) -> str:
        ident = f"{self.arbitration_id:08X}" if self.is_extended else f"{self.arbitration_id:03X}"
        if self.is_remote:
            return f"{ident}#R{self.wire_dlc if self.wire_dlc else ''}"
        return f"{ident}#{self.data.hex().upper()}"
