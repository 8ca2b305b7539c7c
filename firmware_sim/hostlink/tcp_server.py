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

from firmware_sim.hostlink.connection import Connection, Overflow
from firmware_sim.hostlink.server import ByteStreamServer, SessionFactory
from firmware_sim.runtime import Clock

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 2020
"""The real hand's TCP port (hand-spec §5)."""

MAX_CLIENTS = 8
"""Connections served at once; more are accepted and closed at once. Assumption: the real hand's
limit is not given; a few watchers beside one controller is the expected use."""

RECV_SIZE = 65536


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
    :param max_clients: connections served at once.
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
    ) -> None:
        super().__init__(session_factory, clock, threaded=threaded)
        self.host = host
        self.port = port
        self.max_clients = max_clients
        self._sock: socket.socket | None = None
        self._socks: dict[int, socket.socket] = {}
        self.refused = 0
        """Clients turned away because :attr:`max_clients` were connected."""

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
            if len(self._conns) >= self.max_clients:
                self.refused += 1
                log.warning(
                    "host link: %d clients already connected; refusing %s", self.max_clients, addr
                )
                client.close()
                continue
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            peer = f"{addr[0]}:{addr[1]}"
            conn = Connection("tcp", peer, client.send, self._wake, overflow=Overflow.DISCONNECT)
            self._socks[client.fileno()] = client
            self._add_connection(client.fileno(), conn, self._read)

    def _read(self, fd: int) -> None:
        sock = self._socks.get(fd)
        conn = self._conns.get(fd)
        if sock is None or conn is None:
            return
        while True:
            try:
                data = sock.recv(RECV_SIZE)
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
        if self._sock is not None:
            self._unregister(self._sock.fileno())
            self._sock.close()
