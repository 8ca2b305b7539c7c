"""Bounded host input and its fair sharing between connections.

Why this exists: the host-link servers used to hand every received chunk to the clock's thread at
once (one queued callback per ``recv``), so a client sending faster than the main board can decode
filled an unbounded queue, made every later client's ``Hello`` wait behind all of it, and kept
connections that had already closed counted against ``MAX_CLIENTS`` while their bytes sat in the
kernel. A real hand's TCP stack does not do that: its receive window closes and the sender blocks.

* :class:`InputBuffer` — one connection's received, not yet handled bytes, bounded by
  ``limit_bytes``. The server stops reading a connection whose buffer is full (so the kernel's
  window closes and the peer's ``send`` blocks: backpressure) and reads it again once the firmware
  has handled it down to :attr:`InputBuffer.resume_bytes`.
* :func:`fair_turn` — one turn of the firmware's input handling: at most ``budget_bytes`` in all,
  split evenly between the connections that have input, starting at a rotating position, so no
  connection, however fast it sends, delays another by more than a turn.

Thread safety: the caller holds one lock around every call (the server's input lock) and hands the
bytes :func:`fair_turn` took to the sessions after releasing it; these hold no lock themselves.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence

DEFAULT_INPUT_LIMIT_BYTES = 16 * 1024
"""Received bytes a connection may have waiting to be handled before the server stops reading it
(16 KiB). Assumption: the seed gives no figure; it is the order of an embedded TCP stack's receive
window (lwIP's default TCP_WND is 4 × 1460 B) plus a USB CDC endpoint's buffering, and about
30 ms of the main board's input handling at :data:`DEFAULT_TURN_BUDGET_BYTES` per ms."""

DEFAULT_TURN_BUDGET_BYTES = 512
"""Host input the main board handles per turn, every connection together (a turn every
:data:`~firmware_sim.hostlink.server.POLL_PERIOD_S`, 1 ms, while input waits): 512 kB/s, 2.5 × the
2 Mbaud serial link (hand-spec §5). Assumption: sized so that a link flooded with malformed frames
costs the emulator's pure-Python build about two thirds of a core (it decodes and rejects about
0.8 MB/s on the project's machine) and leaves the 1 kHz tick its time."""

MIN_SHARE_BYTES = 64
"""The least a connection with input gets in a turn: more than a whole ``Hello`` frame."""


class InputBuffer:
    """One connection's received bytes not yet handled by the firmware, bounded.

    :param limit_bytes: the most bytes held; :meth:`space` is what may still be read.
    """

    __slots__ = ("_chunks", "_pending", "discarded_bytes", "limit_bytes", "paused")

    def __init__(self, limit_bytes: int = DEFAULT_INPUT_LIMIT_BYTES) -> None:
        if limit_bytes <= 0:
            raise ValueError(f"an input limit must be positive, got {limit_bytes} bytes")
        self.limit_bytes = limit_bytes
        self._chunks: deque[bytes] = deque()
        self._pending = 0
        self.paused = False
        """True while the server does not read this connection (the buffer filled up)."""
        self.discarded_bytes = 0
        """Bytes thrown away unhandled because the connection closed first."""

    def __len__(self) -> int:
        return self._pending

    @property
    def resume_bytes(self) -> int:
        """Reading resumes once no more than this is waiting (half the limit)."""
        return self.limit_bytes // 2

    def space(self) -> int:
        """Bytes that may be read into the buffer now (0 when full)."""
        return max(0, self.limit_bytes - self._pending)

    def push(self, data: bytes) -> None:
        """Append received bytes (the reader asks for at most :meth:`space`)."""
        if data:
            self._chunks.append(data)
            self._pending += len(data)

    def take(self, max_bytes: int) -> bytes:
        """Remove and return up to ``max_bytes`` from the front (b"" when empty)."""
        if max_bytes <= 0 or not self._chunks:
            return b""
        parts: list[bytes] = []
        want = max_bytes
        while want > 0 and self._chunks:
            head = self._chunks[0]
            if len(head) <= want:
                parts.append(self._chunks.popleft())
                want -= len(head)
            else:
                parts.append(head[:want])
                self._chunks[0] = head[want:]
                want = 0
        out = parts[0] if len(parts) == 1 else b"".join(parts)
        self._pending -= len(out)
        return out

    def discard(self) -> int:
        """Throw away everything waiting (the connection closed); return how many bytes."""
        n = self._pending
        self._chunks.clear()
        self._pending = 0
        self.discarded_bytes += n
        return n


def fair_turn(
    buffers: Sequence[InputBuffer],
    budget_bytes: int,
    start: int,
    *,
    min_share_bytes: int = MIN_SHARE_BYTES,
) -> list[tuple[int, bytes]]:
    """Take one turn's input from ``buffers``: ``(index, data)`` pairs to hand to the firmware.

    Every buffer with input gets an equal share of ``budget_bytes`` (at least
    ``min_share_bytes``), visited from index ``start`` round the list; a share a buffer does not
    use goes to the others in further rounds. The total taken is at most
    ``max(budget_bytes, min_share_bytes × buffers with input)``; one buffer's pieces come in order.
    """
    n = len(buffers)
    if n == 0 or budget_bytes <= 0:
        return []
    busy = [i for i in ((start + k) % n for k in range(n)) if len(buffers[i])]
    if not busy:
        return []
    share = max(min_share_bytes, budget_bytes // len(busy))
    left = max(budget_bytes, share * len(busy))
    out: list[tuple[int, bytes]] = []
    while busy and left > 0:
        still: list[int] = []
        for i in busy:
            if left <= 0:
                break
            data = buffers[i].take(min(share, left))
            left -= len(data)
            out.append((i, data))
            if len(buffers[i]):
                still.append(i)
        busy = still
    return out
