"""Emulated Ethernet: the host link over TCP, port 2020 as on the real hand (hand-spec §5).

Every client gets its own :class:`~firmware_sim.hostlink.connection.Connection` and session; several
may be connected at once (which of them controls the hand is the protocol's lease, not this
server's business). The server binds 127.0.0.1 unless another address is asked for explicitly: an
emulator listening on every interface would let anyone on the network move the hand.
"""

from __future__ import annotations

import contextlib
import errno
import ipaddress
import logging
import socket
import time

from firmware_sim.hostlink.connection import Connection, Overflow
from firmware_sim.hostlink.input import DEFAULT_INPUT_LIMIT_BYTES, DEFAULT_TURN_BUDGET_BYTES
from firmware_sim.hostlink.server import ByteStreamServer, SessionFactory
from firmware_sim.runtime import Clock
from protocol.host import FrameDecoder, RejectCode, encode_message, messages

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 2020
"""The real hand's TCP port (hand-spec §5)."""

MAX_CLIENTS = 8
"""Connections served at once. Assumption: the real hand's limit is not given; a few watchers
beside one controller is the expected use. A client beyond it is refused with a reason: see
:class:`TcpServer`."""

RECV_SIZE = 65536

RCVBUF_BYTES = 32 * 1024
"""The kernel receive buffer asked for every client's socket (Linux doubles it for its own
book-keeping). Assumption: an embedded TCP stack's window is a few kB, not the megabytes a loopback
socket grows to by default; a small one makes a flooding sender's ``send`` block soon after the
main board stops reading it, instead of megabytes of its input waiting in the kernel (and its
connection still counted against :data:`MAX_CLIENTS` after it closed)."""

REFUSAL_WAIT_S = 0.5
"""How long a refused client has to send its first frame (its ``Hello``), so the ``Reject`` can
answer that frame's sequence number, s. Assumption."""

REFUSAL_LINGER_S = 1.0
"""How long a refused connection is kept half-closed after its ``Reject``, its input read and
dropped, so that closing it does not reset it before the client has read the reason, s."""

PEER_CHECK_S = 0.05
"""How often a connection that is not being read (its input is full) is checked for a peer that
has closed or reset it, s: such a connection is closed and its unhandled input dropped, rather
than holding a client slot until the firmware has worked through what it sent. Assumption."""

_TCP_CLOSE = 7
_TCP_CLOSE_WAIT = 8
"""``tcpi_state`` values (Linux ``include/net/tcp_states.h``): reset, and closed by the peer."""

MAX_REFUSING = 32
"""Refused clients being answered at once; more are closed without an answer (and logged)."""


def _peer_gone(sock: socket.socket) -> bool:
    """True when the peer of ``sock`` has closed or reset it (seen without reading it)."""
    try:
        if sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR):
            return True
        tcp_info = getattr(socket, "TCP_INFO", None)
        if tcp_info is None:
            return False
        state = sock.getsockopt(socket.IPPROTO_TCP, tcp_info, 1)[0]
    except OSError:
        return True
    return state in (_TCP_CLOSE, _TCP_CLOSE_WAIT)


class _Refusal:
    """A client beyond :data:`MAX_CLIENTS` being told why (see :meth:`TcpServer._refuse`)."""

    __slots__ = ("answered", "deadline", "decoder", "peer", "reason", "sock")

    def __init__(self, sock: socket.socket, peer: str, reason: str, deadline: float) -> None:
        self.sock = sock
        self.peer = peer
        self.reason = reason
        self.deadline = deadline
        self.decoder = FrameDecoder()
        self.answered = False


def parse_host_port(text: str, *, default_port: int = DEFAULT_PORT) -> tuple[str, int]:
    """``"HOST:PORT"``, ``"HOST"``, ``":PORT"`` or ``"[v6]:PORT"`` → (host, port).

    :raises ValueError: for a malformed address or a port outside 0…65535.
    """
    text = text.strip()
    if not text:
        raise ValueError("empty TCP address; expected HOST:PORT, e.g. 127.0.0.1:2020")
    if text.startswith("["):
        host, sep, rest = text[1:].partition("]")
        if not sep:
            raise ValueError(f"malformed IPv6 address {text!r}; expected [ADDR]:PORT")
        port_text = rest[1:] if rest.startswith(":") else rest
    elif text.count(":") > 1:
        host, port_text = text, ""
    else:
        host, _, port_text = text.partition(":")
    host = host or DEFAULT_HOST
    if not port_text:
        return host, default_port
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"port {port_text!r} in {text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"port {port} in {text!r} is outside 0…65535")
    return host, port


def is_loopback(host: str) -> bool:
    """True for a loopback address or ``localhost``."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class TcpServer(ByteStreamServer):
    """The host link over TCP.

    :param session_factory: makes the firmware's session for each client.
    :param clock: the simulation's clock.
    :param host: address to bind (default 127.0.0.1; anything else is logged as a warning).
    :param port: port to bind (default 2020; 0 picks a free one, see :attr:`address`).
    :param max_clients: connections served at once. A client beyond them is accepted and
        answered with a ``Reject`` (``BUSY``, with the reason) to its first frame — its ``Hello``
        — or after :data:`REFUSAL_WAIT_S` unasked, then closed gracefully; never reset silently.
    :param input_limit_bytes, turn_budget_bytes: see
        :class:`~firmware_sim.hostlink.server.ByteStreamServer`.
    """

    transport = "tcp"

    def __init__(
        self,
        session_factory: SessionFactory,
        clock: Clock,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        max_clients: int = MAX_CLIENTS,
        threaded: bool | None = None,
        input_limit_bytes: int = DEFAULT_INPUT_LIMIT_BYTES,
        turn_budget_bytes: int = DEFAULT_TURN_BUDGET_BYTES,
    ) -> None:
        super().__init__(
            session_factory,
            clock,
            threaded=threaded,
            input_limit_bytes=input_limit_bytes,
            turn_budget_bytes=turn_budget_bytes,
        )
        self.host = host
        self.port = port
        self.max_clients = max_clients
        self._sock: socket.socket | None = None
        self._socks: dict[int, socket.socket] = {}
        self.refused = 0
        """Clients turned away because :attr:`max_clients` were connected."""
        self._refusing: dict[int, _Refusal] = {}
        self._next_peer_check = 0.0
        self.gone_before_accept = 0
        """Connections whose client had closed them before they were accepted (dropped)."""

    def _open(self) -> None:
        if not is_loopback(self.host):
            log.warning(
                "host link listening on %s, not loopback: any machine that reaches it can command "
                "the hand",
                self.host,
            )
        infos = socket.getaddrinfo(
            self.host, self.port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE
        )
        family, _, _, _, sockaddr = infos[0]
        sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)  # inherited
            sock.bind(sockaddr)
            sock.listen(16)
        except OSError as exc:
            sock.close()
            hint = (
                " (is another dorahand-sim running? --tcp HOST:0 picks a free port)"
                if exc.errno == errno.EADDRINUSE
                else ""
            )
            raise OSError(
                exc.errno,
                f"cannot listen on {self.host}:{self.port} for the host link: "
                f"{exc.strerror or exc}{hint}",
            ) from exc
        sock.setblocking(False)
        self._sock = sock
        self._register_listener(sock.fileno(), self._accept)

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port); the port is the real one after binding port 0."""
        if self._sock is None:
            return self.host, self.port
        name = self._sock.getsockname()
        return str(name[0]), int(name[1])

    @property
    def url(self) -> str:
        """``tcp://HOST:PORT`` (IPv6 hosts in brackets)."""
        host, port = self.address
        if ":" in host:
            host = f"[{host}]"
        return f"tcp://{host}:{port}"

    def _accept(self, fd: int) -> None:
        assert self._sock is not None
        while True:
            try:
                client, addr = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                log.warning("accept failed on %s: %s", self.url, exc)
                return
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            peer = f"{addr[0]}:{addr[1]}"
            if _peer_gone(client):
                # closed before it was accepted (a connection storm): nothing to answer
                self.gone_before_accept += 1
                log.info("host %s closed before it was accepted; dropping it", peer)
                client.close()
                continue
            if len(self._conns) >= self.max_clients:
                self._reap_gone(paused_only=False)
            if len(self._conns) >= self.max_clients:
                self._refuse(client, peer)
                continue
            conn = Connection(
                "tcp",
                peer,
                client.send,
                self._wake,
                overflow=Overflow.DISCONNECT,
                input_limit_bytes=self.input_limit_bytes,
            )
            self._socks[client.fileno()] = client
            self._add_connection(client.fileno(), conn, self._read)

    # ---- refusing clients beyond max_clients ----

    def _refuse(self, client: socket.socket, peer: str) -> None:
        self.refused += 1
        reason = (
            f"the hand serves at most {self.max_clients} clients at once and "
            f"{len(self._conns)} are connected; close one and retry"
        )
        log.warning("host link: refusing %s: %s", peer, reason)
        if len(self._refusing) >= MAX_REFUSING:
            log.warning("host link: %d refusals under way; closing %s", MAX_REFUSING, peer)
            client.close()
            return
        fd = client.fileno()
        self._refusing[fd] = _Refusal(client, peer, reason, time.monotonic() + REFUSAL_WAIT_S)
        self._register_listener(fd, self._refusal_read)

    def _answer_refusal(self, ref: _Refusal, seq: int, msg_type: int) -> None:
        reject = messages.Reject(
            ref_seq=seq, ref_type=msg_type & 0xFF, code=RejectCode.BUSY, reason=ref.reason
        )
        with contextlib.suppress(OSError):
            ref.sock.send(encode_message(reject, 0))
            ref.sock.shutdown(socket.SHUT_WR)
        ref.answered = True
        ref.deadline = time.monotonic() + REFUSAL_LINGER_S

    def _refusal_read(self, fd: int) -> None:
        ref = self._refusing.get(fd)
        if ref is None:
            return
        try:
            data = ref.sock.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._end_refusal(fd)
            return
        if not ref.answered:
            frames = ref.decoder.feed(data)
            rejected = ref.decoder.pop_rejected()
            if frames:
                self._answer_refusal(ref, frames[0].seq, frames[0].type)
            elif rejected:
                self._answer_refusal(ref, rejected[0].seq, rejected[0].type)

    def _end_refusal(self, fd: int) -> None:
        ref = self._refusing.pop(fd, None)
        if ref is not None:
            self._unregister(fd)
            ref.sock.close()

    def _reap_gone(self, *, paused_only: bool) -> None:
        """Close connections whose client has gone (its unhandled input is dropped)."""
        for fd, conn in list(self._conns.items()):
            sock = self._socks.get(fd)
            if (conn.input.paused or not paused_only) and sock is not None and _peer_gone(sock):
                self._close_conn(fd, "closed by the host while its input waited")

    def _next_deadline(self) -> float | None:
        deadlines = [r.deadline for r in self._refusing.values()]
        if any(c.input.paused for c in self._conns.values()):
            deadlines.append(self._next_peer_check)
        return min(deadlines) if deadlines else None

    def _housekeeping(self) -> None:
        now = time.monotonic()
        if now >= self._next_peer_check:
            self._next_peer_check = now + PEER_CHECK_S
            self._reap_gone(paused_only=True)
        if not self._refusing:
            return
        for fd, ref in list(self._refusing.items()):
            if now < ref.deadline:
                continue
            if ref.answered:
                self._end_refusal(fd)
            else:
                self._answer_refusal(ref, 0, 0)

    def _read(self, fd: int) -> None:
        sock = self._socks.get(fd)
        conn = self._conns.get(fd)
        if sock is None or conn is None:
            return
        while True:
            size = self._read_size(conn, RECV_SIZE)
            if size == 0:
                return  # input full: not read again until the firmware has handled half of it
            try:
                data = sock.recv(size)
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                self._close_conn(fd, f"receive failed: {exc}")
                return
            if not data:
                self._close_conn(fd, "closed by the host")
                return
            self._received(conn, data)

    def _close_fd(self, fd: int, conn: Connection) -> None:
        sock = self._socks.pop(fd, None)
        if sock is not None:
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            sock.close()

    def _close_transport(self) -> None:
        for fd in list(self._refusing):
            self._end_refusal(fd)
        if self._sock is not None:
            self._unregister(self._sock.fileno())
            self._sock.close()
