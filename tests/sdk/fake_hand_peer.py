"""FakeHandPeer: a TEST DOUBLE of the hand's host-link side, for the SDK's unit tests.

It is *not* the emulator (that is ``firmware_sim``, which the SDK never imports): it speaks real
``protocol.host`` frames over a real TCP socket or pty so the SDK's client code runs exactly as
against a hand, but behind the wire it keeps only a toy model — joints that slew towards position
targets at a fixed speed, a lease, a configuration dictionary. Tests use its hooks to script
situations (unplug a finger, reject a command, fall silent, speak another version) and its
``received`` list to assert what the SDK sent.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

from protocol import params as catalogue
from protocol.errors import ProtocolError
from protocol.host import (
    PROTOCOL_VERSION,
    FaultBits,
    FrameDecoder,
    JointMode,
    LeaseRole,
    ProductType,
    RejectCode,
    decode_message,
    encode_frame,
    encode_message,
)
from protocol.host import messages as m

M = TypeVar("M", bound=m.Message)

PRESENT_3F = 0b1111  # palm, left, right, middle


@dataclass
class _Joint:
    position: float = 0.0
    target: float = 0.0
    mode: JointMode = JointMode.IDLE
    current: float = 0.0
    velocity: float = 0.0


@dataclass
class _Conn:
    send_raw: Callable[[bytes], None]
    close: Callable[[], None]
    name: str = ""
    role: LeaseRole = LeaseRole.NONE
    seq: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)
    closed: bool = False

    def send(self, msg: m.Message) -> None:
        with self.lock:
            if self.closed:
                return
            self.seq = (self.seq + 1) & 0xFFFF
            try:
                self.send_raw(encode_message(msg, self.seq))
            except OSError:
                self.closed = True


class FakeHandPeer:
    """Serves the host link on ``tcp://127.0.0.1:<port>`` (and, with :meth:`open_pty`, a pty)."""

    def __init__(
        self,
        *,
        product: ProductType = ProductType.HAND_3F,
        present_mask: int = PRESENT_3F,
        report_rate_hz: int = 60,
        slew_dps: float = 900.0,
        protocol_version: int = PROTOCOL_VERSION,
    ) -> None:
        self.product = product
        self.present_mask = present_mask
        self.report_rate_hz = report_rate_hz
        self.slew_dps = slew_dps
        self.protocol_version = protocol_version
        self.silent = False
        self.streaming = True
        self.received: list[m.Message] = []
        self.rejects: dict[type[m.Message], tuple[RejectCode, str]] = {}
        self.faults: dict[int, FaultBits] = {}
        self.watchdog_ms = 0
        self.speeds: dict[tuple[int, int], float] = {}
        self.max_currents: dict[tuple[int, int], float] = {}
        self.config: dict[int, dict[str, float]] = {}
        self.network = ("192.168.1.20", "255.255.255.0", "192.168.1.1")
        self.joints = {(s, j): _Joint() for s in range(4) for j in (0, 1)}
        self._conns: list[_Conn] = []
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._sample = 0
        self._t0 = time.monotonic()
        self._server = socket.socket()
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._server.bind(("127.0.0.1", 0))
        self._server.listen(4)
        self.port = self._server.getsockname()[1]
        self._threads = [
            threading.Thread(target=self._accept_loop, daemon=True),
            threading.Thread(target=self._state_loop, daemon=True),
        ]
        for th in self._threads:
            th.start()

    @property
    def url(self) -> str:
        return f"tcp://127.0.0.1:{self.port}"

    # ------------------------------------------------------------------ hooks for tests

    def received_of(self, cls: type[M]) -> list[M]:
        with self._lock:
            return [x for x in self.received if isinstance(x, cls)]

    def emit(self, msg: m.Message) -> None:
        """Send an event (or any message) to every connection."""
        for c in list(self._conns):
            c.send(msg)

    def unplug(self, slot: int) -> None:
        with self._lock:
            self.present_mask &= ~(1 << slot)
        self.emit(m.FingerLeft(self._now_us(), slot))

    def plug(self, slot: int) -> None:
        with self._lock:
            self.present_mask |= 1 << slot
        self.emit(m.FingerJoined(self._now_us(), slot))

    def drop_connections(self) -> None:
        for c in list(self._conns):
            c.close()
        with self._lock:
            self._conns.clear()

    def open_pty(self) -> str:
        """Serve one connection over a new pty; returns the slave's path."""
        master, slave = os.openpty()
        tty.setraw(slave)
        path = os.ttyname(slave)
        closed = threading.Event()

        def send(data: bytes) -> None:
            os.write(master, data)

        def close() -> None:
            if not closed.is_set():
                closed.set()
                with contextlib.suppress(OSError):
                    os.close(master)

        conn = _Conn(send, close)

        def reader() -> None:
            while not self._stop.is_set() and not closed.is_set():
                r, _, _ = select.select([master], [], [], 0.1)
                if not r:
                    continue
                try:
                    data = os.read(master, 4096)
                except OSError:
                    continue  # no client has the slave open yet (EIO)
                self._feed(conn, decoder, data)

        decoder = FrameDecoder()
        self._slave_keepalive = slave  # keep one slave fd open so the master never sees EIO
        with self._lock:
            self._conns.append(conn)
        th = threading.Thread(target=reader, daemon=True)
        th.start()
        self._threads.append(th)
        return path

    def close(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            self._server.shutdown(socket.SHUT_RDWR)  # wakes the accept() of the accept loop
        self._server.close()
        self.drop_connections()
        for th in self._threads:
            th.join(1.0)

    def __enter__(self) -> FakeHandPeer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ serving

    def _now_us(self) -> int:
        return int((time.monotonic() - self._t0) * 1e6)

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                sock, _ = self._server.accept()
            except OSError:
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

            def close(s: socket.socket = sock) -> None:
                with contextlib.suppress(OSError):
                    s.shutdown(socket.SHUT_RDWR)
                s.close()

            conn = _Conn(sock.sendall, close)
            with self._lock:
                self._conns.append(conn)
            th = threading.Thread(target=self._serve_socket, args=(sock, conn), daemon=True)
            th.start()

    def _serve_socket(self, sock: socket.socket, conn: _Conn) -> None:
        decoder = FrameDecoder()
        while not self._stop.is_set():
            try:
                data = sock.recv(4096)
            except OSError:
                break
            if not data:
                break
            self._feed(conn, decoder, data)
        conn.closed = True
        self._forget(conn)

    def _forget(self, conn: _Conn) -> None:
        with self._lock:
            if conn in self._conns:
                self._conns.remove(conn)
            if conn.role is LeaseRole.HOLDER:
                conn.role = LeaseRole.NONE

    def _feed(self, conn: _Conn, decoder: FrameDecoder, data: bytes) -> None:
        for frame in decoder.feed(data):
            try:
                msg = decode_message(frame)
            except ProtocolError as exc:
                conn.send(m.Reject(frame.seq, frame.type, RejectCode.BAD_PAYLOAD, str(exc)[:190]))
                continue
            with self._lock:
                self.received.append(msg)
            if self.silent:
                continue
            self._answer(conn, frame.seq, msg)
        for rej in decoder.pop_rejected():
            conn.send(m.Reject(rej.seq, rej.type, RejectCode.UNKNOWN_MESSAGE, "unknown"))

    def _holder(self) -> _Conn | None:
        for c in self._conns:
            if c.role is LeaseRole.HOLDER:
                return c
        return None

    def _answer(self, conn: _Conn, seq: int, msg: m.Message) -> None:
        ack = m.Ack(seq, msg.TYPE)
        scripted = self.rejects.pop(type(msg), None)
        if scripted is not None:
            conn.send(m.Reject(seq, msg.TYPE, scripted[0], scripted[1]))
            return
        if isinstance(msg, m.Heartbeat):
            return
        if isinstance(msg, m.Hello):
            if self.protocol_version != PROTOCOL_VERSION:
                # speak our own (other) version: the frame's version byte differs
                payload = m.encode(
                    m.Welcome(
                        seq, PROTOCOL_VERSION, self.product, "main-9.9", 1024, 60, 0, LeaseRole.NONE
                    )
                )
                with conn.lock:
                    conn.send_raw(
                        encode_frame(m.Welcome.TYPE, 1, payload, version=self.protocol_version)
                    )
                return
            conn.name = msg.client_name
            holder = self._holder()
            role = LeaseRole.NONE if holder is None else LeaseRole.OTHER
            conn.role = role
            conn.send(
                m.Welcome(
                    seq,
                    PROTOCOL_VERSION,
                    self.product,
                    "main-1.2.3",
                    1024,
                    self.report_rate_hz,
                    self.present_mask,
                    role,
                )
            )
            return
        if isinstance(msg, m.LeaseAcquire | m.LeaseTakeOver):
            with self._lock:
                holder = self._holder()
                if holder is not None and holder is not conn and isinstance(msg, m.LeaseAcquire):
                    conn.send(
                        m.Reject(seq, msg.TYPE, RejectCode.LEASE_HELD, f"held by {holder.name}")
                    )
                    return
                if holder is not None and holder is not conn:
                    holder.role = LeaseRole.OTHER
                    holder.send(m.LeaseChanged(self._now_us(), LeaseRole.OTHER, msg.client_name))
                conn.role = LeaseRole.HOLDER
                conn.name = msg.client_name
            conn.send(ack)
            return
        if isinstance(msg, m.LeaseRelease):
            if conn.role is not LeaseRole.HOLDER:
                conn.send(m.Reject(seq, msg.TYPE, RejectCode.NOT_LEASE_HOLDER, "not the holder"))
                return
            conn.role = LeaseRole.NONE
            conn.send(ack)
            return
        if isinstance(msg, m.ConfigureWatchdog):
            self.watchdog_ms = msg.timeout_ms
            conn.send(ack)
            return
        if isinstance(msg, m.QueryMainVersion):
            conn.send(m.MainVersion(seq, "main-1.2.3"))
            return
        if isinstance(msg, m.QueryFingerVersion):
            conn.send(m.FingerVersion(seq, msg.slot, f"finger-0.{msg.slot}"))
            return
        if isinstance(msg, m.QueryFingerConfigVersion):
            conn.send(
                m.FingerConfigVersion(seq, msg.slot, 7, "factory", catalogue.ConfigState.NORMAL)
            )
            return
        if isinstance(msg, m.QueryProductType):
            conn.send(m.ProductTypeReply(seq, self.product))
            return
        if isinstance(msg, m.QueryReportRate):
            conn.send(m.ReportRate(seq, self.report_rate_hz))
            return
        if isinstance(msg, m.QueryNetwork):
            conn.send(m.NetworkSettings(seq, *self.network))
            return
        if isinstance(msg, m.RtkpGet):
            params = tuple(m.ParamValue(p.id, p.default) for p in catalogue.RUNTIME_KEY_PARAMETERS)[
                :128
            ]
            conn.send(m.RtkpReport(seq, msg.slot, params))
            return
        if isinstance(msg, m.ConfigRead):
            values = self._config(msg.slot)
            items = [m.ParamValue.named(k, v) for k, v in values.items()]
            pages = [items[i : i + 128] for i in range(0, len(items), 128)]
            if msg.page >= len(pages):
                conn.send(m.Reject(seq, msg.TYPE, RejectCode.OUT_OF_RANGE, "no such page"))
                return
            conn.send(m.ConfigPage(seq, msg.slot, msg.page, len(pages), tuple(pages[msg.page])))
            return
        if isinstance(msg, m.Stop):  # an emergency stop is accepted from every client
            with self._lock:
                for (s, jid), j in self.joints.items():
                    if msg.slot in (255, s) and msg.joint in (255, jid):
                        j.mode = JointMode.IDLE
            conn.send(ack)
            return
        # everything below needs the lease
        if conn.role is not LeaseRole.HOLDER:
            conn.send(m.Reject(seq, msg.TYPE, RejectCode.NOT_LEASE_HOLDER, "not the lease holder"))
            return
        if isinstance(msg, m.ConfigWrite):
            cfg = self._config(msg.slot)
            for p in msg.params:
                cfg[p.param.name] = p.value
            conn.send(ack)
            return
        if isinstance(msg, m.JointControl):
            for t in msg.targets:
                if not self.present_mask & (1 << t.slot):
                    conn.send(
                        m.Reject(seq, msg.TYPE, RejectCode.FINGER_ABSENT, f"slot {t.slot} absent")
                    )
                    return
            with self._lock:
                for t in msg.targets:
                    j = self.joints[(t.slot, t.joint)]
                    j.mode = t.mode
                    if t.mode is JointMode.POSITION:
                        j.target = t.value
                    elif t.mode is JointMode.CURRENT:
                        j.current = t.value
                    elif t.mode is JointMode.VELOCITY:
                        j.velocity = t.value
            conn.send(ack)
            return
        if isinstance(msg, m.Reset | m.Release):
            with self._lock:
                for j in self.joints.values():
                    j.mode, j.target = JointMode.POSITION, 0.0
            conn.send(ack)
            return
        if isinstance(msg, m.SetReportRate):
            self.report_rate_hz = msg.rate_hz
            conn.send(ack)
            return
        if isinstance(msg, m.SetSpeed):
            for sp in msg.speeds:
                self.speeds[(sp.slot, sp.joint)] = sp.speed_dps
            conn.send(ack)
            return
        if isinstance(msg, m.SetMaxCurrent):
            for lim in msg.limits:
                self.max_currents[(lim.slot, lim.joint)] = lim.current_ma
            conn.send(ack)
            return
        if isinstance(msg, m.SetNetwork):
            self.network = (msg.ip, msg.netmask, msg.gateway)
            conn.send(ack)
            return
        conn.send(ack)

    def _config(self, slot: int) -> dict[str, float]:
        return self.config.setdefault(slot, catalogue.factory_defaults())

    def _state_loop(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(1.0 / max(1, self.report_rate_hz)):
            now = time.monotonic()
            dt, last = now - last, now
            with self._lock:
                for j in self.joints.values():
                    if j.mode is JointMode.POSITION:
                        step = self.slew_dps * dt
                        delta = j.target - j.position
                        j.position += max(-step, min(step, delta))
                    elif j.mode is JointMode.VELOCITY:
                        j.position = max(-90.0, min(90.0, j.position + j.velocity * dt))
                state = self._state_message()
            if self.streaming and not self.silent:
                self.emit(state)

    def _state_message(self) -> m.HandState:
        self._sample += 1

        def joint(slot: int, jid: int) -> m.JointState:
            j = self.joints[(slot, jid)]
            cur = j.current if j.mode is JointMode.CURRENT else 10.0
            return m.JointState(j.mode, round(j.position, 2), 0.0, cur, 30.0)

        palm = None
        if self.present_mask & 1:
            palm = m.PalmState(
                self.faults.get(0, FaultBits.NONE),
                (joint(0, 0), joint(0, 1)),
                (100.0, 200.0, 300.0, 400.0),
                1000.0,
                1.5,
                -2.5,
            )
        fingers = []
        for slot in (1, 2, 3):
            if not self.present_mask & (1 << slot):
                continue
            fingers.append(
                m.FingerState(
                    slot,
                    self.faults.get(slot, FaultBits.NONE),
                    (joint(slot, 0), joint(slot, 1)),
                    (10.0 * slot, 20.0 * slot, 30.0 * slot, 40.0 * slot),
                    (m.KnuckleContact(30.0 * slot, 5.0), m.KnuckleContact(70.0 * slot, -3.0)),
                )
            )
        return m.HandState(self._now_us(), self._sample, self.present_mask, palm, tuple(fingers))
