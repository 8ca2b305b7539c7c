"""A seeded mutation fuzzer for the host link, run through the real servers (TCP and pty).

:class:`FrameMutator` makes a bounded, reproducible stream of inputs from the golden vectors
(``protocol/vectors/host.json``): bit flips, overwritten, inserted and deleted bytes, truncation,
splices of two frames, lies in the length field (with the header CRC made to fit, so the decoder
believes them), other versions and types, and random payloads framed with *valid* CRCs, so the
payload decoders (not just the CRC check) see garbage. Why a mutation loop and not hypothesis:
the target is a live server over a socket, and what matters is a long, seeded, cheap stream of
near-valid frames with a count of what was tried; hypothesis' shrinking would be of no use on a
stateful peer and its per-example overhead would cut the number of inputs tenfold.

:func:`fuzz_link` sends every input followed by a probe request and waits for the probe's answer,
so the device has resynchronised before the next input, and keeps a *reference* decoder
(:class:`protocol.host.FrameDecoder`) fed with exactly the bytes sent. Afterwards the device's
error counters must equal the reference's: the device dropped, counted and answered exactly what
the protocol says, and lost nothing.
"""

from __future__ import annotations

import logging
import random
import struct
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from host_sdk.conformance.link import RawLink
from protocol.errors import ProtocolError
from protocol.host import (
    MAGIC,
    MAX_PAYLOAD,
    PROTOCOL_VERSION,
    DecoderCounters,
    FrameDecoder,
    decode_message,
    encode_frame,
    encode_message,
    messages,
)
from protocol.host.framing import crc16
from protocol.host.vectors import load

__all__ = ["FrameMutator", "FuzzResult", "fuzz_link", "seed_frames"]

log = logging.getLogger(__name__)

PROBE_TIMEOUT_S = 1.0
"""How long the probe after an input may take to be answered, s."""

_MOTION_TYPES = frozenset(
    cls.TYPE
    for cls in (
        messages.Reset,
        messages.Release,
        messages.SetPosture,
        messages.GraspDistance,
        messages.GraspCurrent,
        messages.JointControl,
        messages.SetNetwork,
        messages.ResetNetwork,
        messages.ConfigWrite,
        messages.ConfigReset,
        messages.RtkpClear,
        messages.RtkpRecord,
        messages.ConfigureWatchdog,
    )
)
"""Types whose *valid* frames the fuzzer never sends unchanged: they would move the hand,
rewrite its flash or its network settings. Mutated ones it sends (they must be refused)."""


def seed_frames() -> list[bytes]:
    """Frames to mutate: every golden vector (host → hand messages and the malformed ones)."""
    out = []
    for v in load():
        if (
            "message" in v
            and messages.REGISTRY[v["type"]].DIRECTION is not messages.Direction.TO_HAND
        ):
            continue
        out.append(bytes.fromhex(v["frame"]))
    return out


def _reframe(head: bytes, payload: bytes) -> bytes:
    """A frame with ``head``'s version/type/seq and ``payload``, both CRCs valid."""
    version, msg_type = head[2], head[3]
    (seq,) = struct.unpack_from("<H", head, 4)
    return encode_frame(msg_type, seq, payload[:MAX_PAYLOAD], version=version)


class FrameMutator:
    """A seeded stream of mutated frames.

    :param seed: the random seed (the same seed gives the same inputs).
    :param seeds: frames to mutate (default :func:`seed_frames`).
    """

    def __init__(self, seed: int, seeds: list[bytes] | None = None) -> None:
        self.rng = random.Random(seed)
        self.seeds = seeds if seeds is not None else seed_frames()
        self.valid_seeds = [s for s in self.seeds if self._valid_harmless(s)]
        self.counts: Counter[str] = Counter()
        self._ops: list[tuple[str, Callable[[bytes], bytes]]] = [
            ("bit_flip", self._bit_flip),
            ("byte_set", self._byte_set),
            ("truncate", self._truncate),
            ("extend", self._extend),
            ("insert", self._insert),
            ("delete", self._delete),
            ("garbage", self._garbage),
            ("random_payload", self._random_payload),
            ("mutated_payload", self._mutated_payload),
            ("length_lie", self._length_lie),
            ("version", self._version),
            ("type", self._type),
            ("splice", self._splice),
            ("repeat", self._repeat),
            ("valid", self._valid),
        ]

    @staticmethod
    def _valid_harmless(frame: bytes) -> bool:
        try:
            decode_message(FrameDecoder().feed(frame)[0])
        except (IndexError, ProtocolError):
            return False
        return frame[3] not in _MOTION_TYPES and frame[3] in messages.REGISTRY

    def next(self) -> tuple[str, bytes]:
        """The next input: (mutation name, bytes)."""
        name, op = self.rng.choice(self._ops)
        base = self.rng.choice(self.seeds)
        data = op(base)
        self.counts[name] += 1
        return name, data

    # ---- mutations ----

    def _bit_flip(self, f: bytes) -> bytes:
        b = bytearray(f)
        for _ in range(self.rng.randint(1, 3)):
            i = self.rng.randrange(len(b))
            b[i] ^= 1 << self.rng.randrange(8)
        return bytes(b)

    def _byte_set(self, f: bytes) -> bytes:
        b = bytearray(f)
        for _ in range(self.rng.randint(1, 4)):
            b[self.rng.randrange(len(b))] = self.rng.randrange(256)
        return bytes(b)

    def _truncate(self, f: bytes) -> bytes:
        return f[: self.rng.randrange(1, len(f))]

    def _extend(self, f: bytes) -> bytes:
        return f + self.rng.randbytes(self.rng.randint(1, 32))

    def _insert(self, f: bytes) -> bytes:
        i = self.rng.randrange(len(f))
        return f[:i] + self.rng.randbytes(self.rng.randint(1, 16)) + f[i:]

    def _delete(self, f: bytes) -> bytes:
        i = self.rng.randrange(len(f))
        return f[:i] + f[i + self.rng.randint(1, 8) :]

    def _garbage(self, f: bytes) -> bytes:
        data = bytearray(self.rng.randbytes(self.rng.randint(1, 256)))
        if self.rng.random() < 0.5 and len(data) > 2:  # false frame starts
            i = self.rng.randrange(len(data) - 1)
            data[i : i + 2] = MAGIC
        return bytes(data)

    def _random_payload(self, f: bytes) -> bytes:
        msg_type = self.rng.choice(sorted(messages.REGISTRY))
        payload = self.rng.randbytes(
            self.rng.choice((0, 1, 2, 3, 5, 6, 12, self.rng.randint(0, 80)))
        )
        return encode_frame(msg_type, 1, payload)

    def _mutated_payload(self, f: bytes) -> bytes:
        if len(f) < 12:
            return self._random_payload(f)
        payload = bytearray(f[10:-2])
        if payload:
            for _ in range(self.rng.randint(1, 3)):
                payload[self.rng.randrange(len(payload))] = self.rng.randrange(256)
        if self.rng.random() < 0.3:
            payload += self.rng.randbytes(self.rng.randint(1, 4))
        return _reframe(f[:10], bytes(payload))

    def _length_lie(self, f: bytes) -> bytes:
        if len(f) < 10:
            return self._truncate(f)
        (length,) = struct.unpack_from("<H", f, 6)
        new = self.rng.choice(
            (
                MAX_PAYLOAD + 1 + self.rng.randrange(1000),
                max(0, length - self.rng.randint(1, 4)),
                length + self.rng.randint(1, 40),
                0xFFFF,
            )
        )
        head = bytearray(f[:8])
        struct.pack_into("<H", head, 6, new & 0xFFFF)
        return bytes(head) + struct.pack("<H", crc16(bytes(head))) + f[10:]

    def _version(self, f: bytes) -> bytes:
        if len(f) < 12:
            return self._bit_flip(f)
        head = bytearray(f[:10])
        head[2] = self.rng.choice([v for v in range(256) if v != PROTOCOL_VERSION])
        return _reframe(bytes(head), f[10:-2])

    def _type(self, f: bytes) -> bytes:
        if len(f) < 12:
            return self._bit_flip(f)
        head = bytearray(f[:10])
        head[3] = self.rng.randrange(256)
        return _reframe(bytes(head), f[10:-2])

    def _splice(self, f: bytes) -> bytes:
        other = self.rng.choice(self.seeds)
        return f[: self.rng.randrange(1, len(f))] + other[self.rng.randrange(len(other)) :]

    def _repeat(self, f: bytes) -> bytes:
        return self._byte_set(f) * 2

    def _valid(self, f: bytes) -> bytes:
        return self.rng.choice(self.valid_seeds) if self.valid_seeds else self._bit_flip(f)


@dataclass
class FuzzResult:
    """What a fuzz run did and saw."""

    inputs: int = 0
    bytes_sent: int = 0
    mutations: Counter[str] = field(default_factory=Counter)
    reference: DecoderCounters = field(default_factory=DecoderCounters)
    """What a protocol-conforming decoder counts for exactly the bytes sent (probes included)."""
    rejects_received: int = 0
    acks_received: int = 0
    replies_received: int = 0
    probes: int = 0
    probes_unanswered: int = 0
    """Probes a protocol-conforming decoder delivers but the device did not answer."""
    probes_lost_by_decoder: int = 0
    """Probes the reference decoder itself does not deliver (an input that eats the next frame's
    first bytes): not answered by a conforming device either, so not waited for."""
    duration_s: float = 0.0

    def summary(self) -> str:
        """One line for the run's report."""
        top = ", ".join(f"{k} {v}" for k, v in sorted(self.mutations.items()))
        return (
            f"{self.inputs} inputs ({self.bytes_sent} bytes) in {self.duration_s:.1f} s; "
            f"{self.rejects_received} rejects, {self.acks_received} acks; "
            f"{self.probes_unanswered} of {self.probes} probes unanswered, "
            f"{self.probes_lost_by_decoder} swallowed by the reference decoder too; "
            f"mutations: {top}"
        )


def fuzz_link(
    link: RawLink,
    *,
    seed: int,
    inputs: int,
    time_budget_s: float | None = None,
    mutator: FrameMutator | None = None,
) -> FuzzResult:
    """Send ``inputs`` mutated frames over ``link`` (stopping early at ``time_budget_s``).

    Each input goes out in one write with a probe (QueryReportRate) right behind it; the next
    input waits for the probe's answer. The link should already have said Hello.
    """
    mut = mutator or FrameMutator(seed)
    result = FuzzResult()
    reference = FrameDecoder()
    started = time.monotonic()
    for _ in range(inputs):
        if time_budget_s is not None and time.monotonic() - started > time_budget_s:
            break
        name, data = mut.next()
        seq = link.next_seq()
        probe = encode_message(messages.QueryReportRate(), seq)
        chunk = data + probe
        delivered = any(
            f.seq == seq and f.type == messages.QueryReportRate.TYPE for f in reference.feed(chunk)
        )
        reference.pop_rejected()
        link.send_raw(chunk)
        result.inputs += 1
        result.bytes_sent += len(chunk)
        result.probes += 1
        if not delivered:  # the protocol's own decoder drops the probe too: expect no answer
            result.probes_lost_by_decoder += 1
            log.info("a %s input (%s) swallows the probe behind it", name, data.hex())
            continue
        got = link.wait_reply(seq, PROBE_TIMEOUT_S, ref_type=messages.QueryReportRate.TYPE)
        if got is None:
            result.probes_unanswered += 1
            log.warning("probe after a %s input (%s) was not answered", name, data.hex())
            if link.lost is not None:
                break
    time.sleep(0.05)  # answers to the last input
    result.rejects_received = link.received["Reject"]
    result.acks_received = link.received["Ack"]
    result.replies_received = sum(link.received.values()) - link.received["HandState"]
    result.mutations = Counter(mut.counts)
    result.reference = reference.counters
    result.duration_s = time.monotonic() - started
    return result
