"""The host link's byte-stream framing, shared by USB serial (pty) and TCP :2020.

Frame layout (all multi-byte fields little-endian)::

    offset  size  field
    0       2     magic        0xA5 0x5A
    2       1     version      PROTOCOL_VERSION (1)
    3       1     type         message type code (protocol.host.messages)
    4       2     seq          sender's sequence number, +1 per frame, wraps at 65536
    6       2     length       payload length n, 0 … MAX_PAYLOAD (1024)
    8       2     header_crc   CRC-16 of bytes 0…7
    10      n     payload
    10+n    2     crc          CRC-16 of bytes 0 … 9+n (header, header CRC and payload)

The CRC is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final XOR; check value
0x29B1 for ``b"123456789"``), computed by :func:`binascii.crc_hqx` in C. Why: it is the common
16-bit CRC of serial links, its Hamming distance is 4 for frames up to 4095 bytes (so every 1-, 2-
and 3-bit error in a frame of up to MAX_FRAME bytes is caught), and the C implementation keeps
the 60 Hz stream far from being CPU-bound. The header has its own CRC so that a corrupted length
is caught at once: a decoder never waits for (or skips) a payload whose length it cannot trust.
The header layout (magic, version, type, seq, length, header CRC) is the same in every protocol
version, so a decoder can skip a frame of a version it does not speak.

:class:`FrameDecoder` resynchronises on any byte stream: garbage, truncated frames and bad CRCs
are counted and skipped, and the next valid frame after them is found. Its buffer never holds more
than one maximum frame (:data:`MAX_FRAME` bytes).
"""

from __future__ import annotations

import binascii
import logging
import struct
from collections import deque
from dataclasses import dataclass, field

import construct as cs

from protocol.errors import (
    CrcError,
    FrameError,
    FrameTooLarge,
    ProtocolError,
    UnknownMessage,
    UnsupportedVersion,
)

log = logging.getLogger(__name__)
TRACE = 5
"""Log level below DEBUG for per-frame messages, so a 60 Hz stream cannot flood the log."""

PROTOCOL_VERSION = 1
"""The host-link protocol version this package speaks (byte 2 of every frame)."""
MAGIC = b"\xa5\x5a"
"""Start-of-frame marker (alternating bit patterns, easy to spot in a hex dump)."""
MAX_PAYLOAD = 1024
"""Largest payload in bytes; a frame declaring more is rejected (FrameTooLarge)."""
HEADER_SIZE = 10
TRAILER_SIZE = 2
MAX_FRAME = HEADER_SIZE + MAX_PAYLOAD + TRAILER_SIZE
"""Largest frame in bytes (1036)."""
CRC_INIT = 0xFFFF

HEADER_LAYOUT = cs.Struct(
    "magic" / cs.Const(MAGIC),
    "version" / cs.Int8ul,
    "type" / cs.Int8ul,
    "seq" / cs.Int16ul,
    "length" / cs.Int16ul,
    "header_crc" / cs.Int16ul,
)
"""The header as a construct layout (the reference definition; the stream decoder uses the
equivalent :data:`_HEADER` ``struct`` format on its hot path, 3× faster for 10 bytes)."""

_HEADER = struct.Struct("<2sBBHHH")
_HEAD = struct.Struct("<2sBBHH")
_CRC = struct.Struct("<H")
assert _HEADER.size == HEADER_SIZE == HEADER_LAYOUT.sizeof()


def crc16(data: bytes | bytearray | memoryview, crc: int = CRC_INIT) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (``crc`` continues an earlier computation)."""
    return binascii.crc_hqx(data, crc)


@dataclass(frozen=True, slots=True)
class Frame:
    """One frame's contents: message type code, sequence number and payload bytes."""

    type: int
    seq: int
    payload: bytes
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True, slots=True)
class RejectedFrame:
    """A frame whose header and CRC were intact but which could not be delivered.

    A device answers these with a Reject (the seq is trustworthy): ``error`` is an
    :class:`UnsupportedVersion` or :class:`UnknownMessage`.
    """

    type: int
    seq: int
    version: int
    error: ProtocolError


def encode_frame(
    msg_type: int, seq: int, payload: bytes, *, version: int = PROTOCOL_VERSION
) -> bytes:
    """A complete frame: header, header CRC, payload, CRC.

    Raises :class:`FrameTooLarge` for a payload above :data:`MAX_PAYLOAD` and :class:`FrameError`
    for a type, seq or version outside its field.
    """
    if len(payload) > MAX_PAYLOAD:
        raise FrameTooLarge(f"payload of {len(payload)} bytes; at most {MAX_PAYLOAD} allowed")
    if not 0 <= msg_type <= 0xFF:
        raise FrameError(f"message type {msg_type} does not fit a byte")
    if not 0 <= seq <= 0xFFFF:
        raise FrameError(f"sequence number {seq} outside 0…65535")
    if not 0 <= version <= 0xFF:
        raise FrameError(f"version {version} does not fit a byte")
    head = _HEAD.pack(MAGIC, version, msg_type, seq, len(payload))
    head += _CRC.pack(crc16(head))
    body = head + payload
    return body + _CRC.pack(crc16(body))


def decode_frame(data: bytes, *, known_types: frozenset[int] | None = None) -> Frame:
    """Decode exactly one frame (no bytes before or after it), raising on any defect.

    Checks in order: magic (FrameError), header length (FrameError), header CRC (CrcError),
    version (UnsupportedVersion), length (FrameTooLarge), completeness and trailing bytes
    (FrameError), CRC (CrcError), and — when ``known_types`` is given — the type
    (UnknownMessage). The stream decoder applies the same checks.
    """
    data = bytes(data)
    if data[:2] != MAGIC:
        raise FrameError(f"frame does not start with the magic bytes {MAGIC.hex()}")
    if len(data) < HEADER_SIZE:
        raise FrameError(f"truncated frame: {len(data)} bytes, a header needs {HEADER_SIZE}")
    try:
        head = HEADER_LAYOUT.parse(data[:HEADER_SIZE])
    except cs.ConstructError as exc:  # pragma: no cover - the magic was checked above
        raise FrameError(f"bad header: {exc}") from exc
    if crc16(data[:8]) != head.header_crc:
        raise CrcError(f"header CRC {head.header_crc:#06x} does not match {crc16(data[:8]):#06x}")
    if head.version != PROTOCOL_VERSION:
        raise UnsupportedVersion(
            f"frame version {head.version}; this end speaks version {PROTOCOL_VERSION}"
        )
    if head.length > MAX_PAYLOAD:
        raise FrameTooLarge(f"frame declares {head.length} payload bytes; at most {MAX_PAYLOAD}")
    total = HEADER_SIZE + head.length + TRAILER_SIZE
    if len(data) < total:
        raise FrameError(f"truncated frame: {len(data)} of {total} bytes")
    if len(data) > total:
        raise FrameError(f"{len(data) - total} bytes after the end of the frame")
    (crc,) = _CRC.unpack_from(data, total - TRAILER_SIZE)
    if crc16(data[: total - TRAILER_SIZE]) != crc:
        raise CrcError(f"frame CRC {crc:#06x} does not match its contents")
    if known_types is not None and head.type not in known_types:
        raise UnknownMessage(f"no host message has type code {head.type:#04x}")
    return Frame(head.type, head.seq, data[HEADER_SIZE : total - TRAILER_SIZE], head.version)


@dataclass
class DecoderCounters:
    """What a :class:`FrameDecoder` has seen since it was made (or reset).

    ``garbage_bytes``: bytes discarded while hunting for a frame start (including the bytes of a
    header whose CRC failed, and the body of a frame that declared more than MAX_PAYLOAD).
    The others count frames: delivered (``frames_ok``), dropped for a bad CRC (``crc_errors``),
    cut short by the start of another frame or by the end of the stream (``truncated``),
    declaring a payload above MAX_PAYLOAD (``too_large``), of another protocol version
    (``bad_version``), or of a type the decoder does not know (``unknown_type``). ``seq_gaps``
    counts frames whose sequence number did not follow the previous frame's.
    """

    frames_ok: int = 0
    garbage_bytes: int = 0
    crc_errors: int = 0
    truncated: int = 0
    too_large: int = 0
    bad_version: int = 0
    unknown_type: int = 0
    seq_gaps: int = 0

    def as_dict(self) -> dict[str, int]:
        """The counters by name."""
        return {
            "frames_ok": self.frames_ok,
            "garbage_bytes": self.garbage_bytes,
            "crc_errors": self.crc_errors,
            "truncated": self.truncated,
            "too_large": self.too_large,
            "bad_version": self.bad_version,
            "unknown_type": self.unknown_type,
            "seq_gaps": self.seq_gaps,
        }


@dataclass
class FrameDecoder:
    """A resynchronising decoder of a host-link byte stream.

    ``feed(data)`` returns the frames completed by ``data``; everything else is counted in
    :attr:`counters` (e.g. ``decoder.counters.crc_errors``) and skipped. It
    never raises for bad input, never loops without consuming bytes, and never buffers more than
    :data:`MAX_FRAME` bytes. ``known_types`` (default: every registered message type) decides
    which types are delivered; frames of other types, and of other versions, are counted and kept
    in :meth:`pop_rejected` (up to ``max_rejected``) so a device can answer them with a Reject.
    """

    known_types: frozenset[int] | None = None
    max_rejected: int = 32
    counters: DecoderCounters = field(default_factory=DecoderCounters)
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _rejected: deque[RejectedFrame] = field(default_factory=deque, repr=False)
    _last_seq: int | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.known_types is None:
            from protocol.host.messages import REGISTRY

            self.known_types = frozenset(REGISTRY)
        self._rejected = deque(maxlen=self.max_rejected)

    @property
    def buffered(self) -> int:
        """Bytes held waiting for the rest of a frame (never more than MAX_FRAME)."""
        return len(self._buf)

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Consume ``data``; return the frames it completed, in order."""
        out: list[Frame] = []
        view = memoryview(data).cast("B")
        pos = 0
        n = len(view)
        buf = self._buf
        while pos < n:
            room = MAX_FRAME - len(buf)
            take = view[pos : pos + room]
            buf += take
            pos += len(take)
            self._parse(out)
        return out

    def flush(self) -> None:
        """End of stream (or link lost): a partial frame still buffered counts as truncated."""
        buf = self._buf
        if buf:
            if buf.startswith(MAGIC) and len(buf) >= 2:
                self.counters.truncated += 1
            else:
                self.counters.garbage_bytes += len(buf)
            buf.clear()

    def reset(self) -> None:
        """Forget buffered bytes, counters, rejected frames and the last sequence number."""
        self._buf.clear()
        self._rejected.clear()
        self.counters = DecoderCounters()
        self._last_seq = None

    def pop_rejected(self) -> list[RejectedFrame]:
        """Intact frames that were not delivered (unknown type, other version), oldest first."""
        out = list(self._rejected)
        self._rejected.clear()
        return out

    # -- internals --------------------------------------------------------------------------

    def _header_ok(self, buf: bytearray, i: int) -> bool:
        """Whether a complete header with a valid header CRC starts at ``i``."""
        if len(buf) - i < HEADER_SIZE:
            return False
        (hcrc,) = _CRC.unpack_from(buf, i + 8)
        return crc16(memoryview(buf)[i : i + 8]) == hcrc

    def _next_header(self, buf: bytearray, start: int, end: int) -> int:
        """The offset of the first valid header in ``start`` … ``end`` (−1: none)."""
        j = buf.find(MAGIC, start, end + len(MAGIC))
        while j >= 0:
            if self._header_ok(buf, j):
                return j
            j = buf.find(MAGIC, j + 1, end + len(MAGIC))
        return -1

    def _complete_frame_after(self, buf: bytearray, start: int, n: int) -> int:
        """Offset of the first complete frame with valid CRCs in ``start`` … ``n`` (−1: none)."""
        j = buf.find(MAGIC, start)
        while 0 <= j <= n - HEADER_SIZE - TRAILER_SIZE:
            if self._header_ok(buf, j):
                (length,) = struct.unpack_from("<H", buf, j + 6)
                end = j + HEADER_SIZE + length
                if length <= MAX_PAYLOAD and end + TRAILER_SIZE <= n:
                    (crc,) = _CRC.unpack_from(buf, end)
                    if crc16(memoryview(buf)[j:end]) == crc:
                        return j
            j = buf.find(MAGIC, j + 1)
        return -1

    def _parse(self, out: list[Frame]) -> None:
        buf = self._buf
        c = self.counters
        known = self.known_types
        assert known is not None
        i = 0
        n = len(buf)
        while True:
            j = buf.find(MAGIC, i)
            if j < 0:
                keep = 1 if n > i and buf[n - 1] == MAGIC[0] else 0
                c.garbage_bytes += n - i - keep
                i = n - keep
                break
            c.garbage_bytes += j - i
            i = j
            if n - i < HEADER_SIZE:
                break
            _, version, msg_type, seq, length, hcrc = _HEADER.unpack_from(buf, i)
            if crc16(memoryview(buf)[i : i + 8]) != hcrc:
                c.garbage_bytes += 1
                i += 1
                continue
            if length > MAX_PAYLOAD:
                c.too_large += 1
                c.garbage_bytes += HEADER_SIZE
                i += HEADER_SIZE
                log.log(TRACE, "frame declares %d payload bytes: skipped", length)
                continue
            total = HEADER_SIZE + length + TRAILER_SIZE
            if n - i < total:
                # Incomplete. If a complete, valid frame already starts inside it, this one was
                # cut short: skip to that frame rather than wait for bytes that may never come.
                k = self._complete_frame_after(buf, i + 1, n)
                if k < 0:
                    break
                c.truncated += 1
                i = k
                continue
            end = i + total - TRAILER_SIZE
            (crc,) = _CRC.unpack_from(buf, end)
            if crc16(memoryview(buf)[i:end]) != crc:
                k = self._next_header(buf, i + 1, i + total - 1)
                if k >= 0:
                    c.truncated += 1
                    i = k
                else:
                    c.crc_errors += 1
                    i += total
                log.log(TRACE, "frame type %#04x seq %d: bad CRC", msg_type, seq)
                continue
            frame_seq = seq
            if version != PROTOCOL_VERSION:
                c.bad_version += 1
                self._rejected.append(
                    RejectedFrame(
                        msg_type,
                        seq,
                        version,
                        UnsupportedVersion(
                            f"frame version {version}; this end speaks {PROTOCOL_VERSION}"
                        ),
                    )
                )
            elif msg_type not in known:
                c.unknown_type += 1
                self._rejected.append(
                    RejectedFrame(
                        msg_type,
                        seq,
                        version,
                        UnknownMessage(f"no host message has type code {msg_type:#04x}"),
                    )
                )
            else:
                c.frames_ok += 1
                out.append(Frame(msg_type, seq, bytes(buf[i + HEADER_SIZE : end]), version))
            last = self._last_seq
            if last is not None and frame_seq != (last + 1) & 0xFFFF:
                c.seq_gaps += 1
            self._last_seq = frame_seq
            i += total
        if i:
            del buf[:i]
