"""A virtual-time test rig: one emulated hand, one raw host-link client, the fault API.

Everything a measurement does to the hand goes through the public host protocol
(:mod:`protocol.host` frames over the hand's TCP server, as any host program speaks it) or the
emulator's fault-injection API (:class:`firmware_sim.faults.FaultInjector`); what it reads back is
the hand's state stream and events. The plant is looked at only for figures the host cannot see
(the clutch's own slip count, to check that an event matches a real slip): those reads are named
``truth_*``.

Virtual time: the rig advances the hand's clock itself, so a run is deterministic for a seed and
as fast as the CPU allows.
"""

from __future__ import annotations

import socket
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

from firmware_sim.assembly.hand import VirtualHand
from firmware_sim.faults import FaultInjector
from firmware_sim.plant.joint import JointAxis
from protocol.host import FrameDecoder, JointMode, decode_message, encode_message, messages

M = TypeVar("M", bound=messages.Message)

POLL_S = 0.001
"""How often the rig reads the socket while it advances the hand, s."""


class RigError(RuntimeError):
    """The hand did not answer or refused a request the rig needed."""


@dataclass
class Rig:
    """An emulated hand in virtual time and a host connected to it over TCP."""

    seed: int = 1
    variant: str = "3f"
    inbox: list[tuple[float, messages.Message]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.hand = VirtualHand.start(self.variant, seed=self.seed, pty=False)
        self.hand.advance(0.2)
        server = self.hand.tcp_server
        if server is None:
            raise RigError("the emulated hand has no TCP server")
        self._sock = socket.create_connection(server.address)
        self._sock.setblocking(False)
        self._decoder = FrameDecoder()
        self._seq = 0
        self.hand.advance(0.002)
        reply = self.request(messages.Hello(protocol_version=1, client_name="characterize"))
        if not isinstance(reply, messages.Welcome):
            raise RigError(f"Hello answered with {reply!r}")
        self.request(messages.ConfigureWatchdog(timeout_ms=0))

    # ---- life cycle
    def close(self) -> None:
        """Disconnect and stop the hand."""
        self._sock.close()
        self.hand.stop()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- time
    @property
    def now(self) -> float:
        """Device time, s."""
        return self.hand.now

    @property
    def faults(self) -> FaultInjector:
        """The emulator's fault-injection API."""
        return self.hand.faults

    def run(self, seconds: float, each: Callable[[float], None] | None = None) -> None:
        """Advance the hand by ``seconds``, reading the link every ms; ``each(t)`` before each ms
        (``t`` from the start of this call)."""
        clock = self.hand.clock
        step_ns = round(POLL_S * 1e9)
        start_ns = clock.now_ns
        end_ns = start_ns + round(seconds * 1e9)
        while clock.now_ns < end_ns:
            if each is not None:
                each((clock.now_ns - start_ns) / 1e9)
            self.hand.advance(min(step_ns, end_ns - clock.now_ns) / 1e9)
            self._read()

    def _read(self) -> None:
        while True:
            try:
                data = self._sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            if not data:
                return
            for frame in self._decoder.feed(data):
                self.inbox.append((self.hand.now, decode_message(frame)))

    # ---- requests
    def send(self, msg: messages.Message) -> int:
        """Send one message; its sequence number."""
        self._seq = (self._seq + 1) & 0xFFFF
        self._sock.sendall(encode_message(msg, self._seq))
        return self._seq

    def request(self, msg: messages.Message, timeout_s: float = 0.5) -> messages.Message:
        """Send ``msg`` and return its answer (Ack, Reject or the reply)."""
        seq = self.send(msg)
        end = self.now + timeout_s
        while self.now < end:
            for _, m in self.inbox:
                if getattr(m, "ref_seq", None) == seq:
                    return m
            self.run(0.001)
        raise RigError(f"no answer to {type(msg).__name__} within {timeout_s} s")

    def command(self, targets: dict[tuple[int, int], tuple[JointMode, float]]) -> None:
        """JointControl: ``{(slot, joint): (mode, value)}`` (wire units: °, mA, °/s, mN)."""
        jts = tuple(messages.JointTarget(s, j, mode, v) for (s, j), (mode, v) in targets.items())
        reply = self.request(messages.JointControl(targets=jts))
        if not isinstance(reply, messages.Ack):
            raise RigError(f"JointControl refused: {reply!r}")

    def set_max_current(self, slot: int, joint: int, ma: float) -> None:
        """SetMaxCurrent for one joint."""
        lim = (messages.JointCurrentLimit(slot, joint, ma),)
        reply = self.request(messages.SetMaxCurrent(limits=lim))
        if not isinstance(reply, messages.Ack):
            raise RigError(f"SetMaxCurrent refused: {reply!r}")

    # ---- what came back
    def take(self, cls: type[M]) -> list[tuple[float, M]]:
        """Every (arrival time, message) of ``cls`` so far, removed from the inbox."""
        out = [(t, m) for t, m in self.inbox if isinstance(m, cls)]
        self.inbox = [(t, m) for t, m in self.inbox if not isinstance(m, cls)]
        return out

    def clear(self) -> None:
        """Forget everything received so far."""
        self.inbox.clear()

    def state(self) -> messages.HandState:
        """The latest state report."""
        for _, m in reversed(self.inbox):
            if isinstance(m, messages.HandState):
                return m
        self.run(0.02)
        for _, m in reversed(self.inbox):
            if isinstance(m, messages.HandState):
                return m
        raise RigError("no state report")

    def finger_state(self, slot: int) -> messages.FingerState:
        """The latest state of the finger in ``slot``."""
        f = self.state().finger(slot)
        if f is None:
            raise RigError(f"no finger in slot {slot}")
        return f

    # ---- ground truth (not visible to a host; for checking events against reality)
    def truth_axis(self, slot: int, joint: int) -> JointAxis:
        """The plant's joint (clutch state, true angle, coupling torque)."""
        board = self.faults.finger(slot)
        if board is None:
            raise RigError(f"no finger in slot {slot}")
        return board.plant.joints[joint]
