"""One host connection's session on the main board: framing in, replies and stream out.

The session decodes the byte stream with :class:`protocol.host.FrameDecoder` (which resynchronises
past garbage and counts it), answers frames it cannot deliver (unknown type, other version) and
payloads that do not decode with a ``Reject`` carrying the protocol's code and the decoder's reason,
and hands every good message to the firmware. Outgoing frames carry the session's own sequence
numbers.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from firmware_sim.hostlink.connection import Connection
from protocol.errors import ProtocolError
from protocol.host import (
    FrameDecoder,
    RejectCode,
    decode_message,
    encode_frame,
    encode_message,
    messages,
    reject_code_for,
)
from protocol.host.limits import REASON_MAX_BYTES

if TYPE_CHECKING:
    from firmware_sim.firmware.main.firmware import MainBoardFirmware

log = logging.getLogger(__name__)


def fit_text(text: str, max_bytes: int = REASON_MAX_BYTES) -> str:
    """``text`` cut to at most ``max_bytes`` UTF-8 bytes (on a character boundary)."""
    raw = text.encode("utf-8")
    if len(raw) <= max_bytes:
        return text
    return raw[: max(0, max_bytes - 3)].decode("utf-8", "ignore") + "…"


class HostSession:
    """The main board's side of one host connection (a :class:`~firmware_sim.hostlink.Session`).

    :param firmware: the main board firmware that handles the messages.
    :param conn: the byte stream.
    """

    def __init__(self, firmware: MainBoardFirmware, conn: Connection) -> None:
        self._fw = firmware
        self.conn = conn
        self.decoder = FrameDecoder()
        self._seq = 0
        self.welcomed = False
        """True once the host said Hello: the state stream and events go to it."""
        self.client_name = ""
        self.closed = False
        self.rejects_sent = 0
        self.frames_in = 0

    def __repr__(self) -> str:
        name = f" {self.client_name!r}" if self.client_name else ""
        return f"<HostSession {self.conn.url}{name}>"

    @property
    def label(self) -> str:
        """A readable name: the client's name, else the connection."""
        return self.client_name or self.conn.url

    # ---- Session protocol ----

    def on_data(self, data: bytes) -> None:
        """Decode and dispatch everything ``data`` completes."""
        for frame in self.decoder.feed(data):
            self.frames_in += 1
            try:
                msg = decode_message(frame)
            except ProtocolError as exc:
                self._fw.heard_from(self)
                self.reject(frame.seq, frame.type, reject_code_for(exc), str(exc))
                continue
            self._fw.handle(self, msg, frame.seq)
        for rejected in self.decoder.pop_rejected():
            self._fw.heard_from(self)
            self.reject(
                rejected.seq, rejected.type, reject_code_for(rejected.error), str(rejected.error)
            )

    def on_close(self) -> None:
        """The host went away."""
        if self.closed:
            return
        self.closed = True
        self.decoder.flush()
        self._fw.session_closed(self)

    # ---- sending ----

    def _next_seq(self) -> int:
        seq = self._seq
        self._seq = (seq + 1) & 0xFFFF
        return seq

    def send(self, msg: messages.Message) -> None:
        """Send one message (nothing happens once the connection is closed)."""
        if self.closed:
            return
        self.conn.send(encode_message(msg, self._next_seq()))

    def send_payload(self, msg_type: int, payload: bytes) -> None:
        """Send an already encoded payload (the state stream encodes once for every session)."""
        if self.closed:
            return
        self.conn.send(encode_frame(msg_type, self._next_seq(), payload))

    def ack(self, ref_seq: int, ref_type: int) -> None:
        """Acknowledge request ``ref_seq``."""
        self.send(messages.Ack(ref_seq=ref_seq, ref_type=ref_type))

    def reject(self, ref_seq: int, ref_type: int, code: RejectCode, reason: str) -> None:
        """Refuse request ``ref_seq`` with ``code`` and a reason a person can act on."""
        self.rejects_sent += 1
        log.info(
            "reject %s seq %d type %#04x: %s (%s)", self.label, ref_seq, ref_type, code.name, reason
        )
        self.send(
            messages.Reject(
                ref_seq=ref_seq, ref_type=ref_type & 0xFF, code=code, reason=fit_text(reason)
            )
        )
