"""TCP transport: the hand's Ethernet port (TCP 2020, hand-spec §5) or the emulator's server.

Nagle is off (``TCP_NODELAY``): a 60 Hz command stream of small frames must not wait for ACKs.
Keep-alive is on so a half-open connection (cable pulled) is noticed, and sends time out after
:data:`TCP_SEND_TIMEOUT_S` instead of hanging on a peer that stopped reading. Reads wait in
``select``; ``close()`` shuts the socket down, which returns a blocked reader at once.
"""

from __future__ import annotations

import contextlib
import select
import socket
import struct

from host_sdk.errors import ConnectionFailed
from host_sdk.transports.base import DEFAULT_CONNECT_TIMEOUT_S, Transport
from host_sdk.transports.url import DEFAULT_TCP_PORT, TransportUrl

__all__ = ["TCP_SEND_TIMEOUT_S", "TcpTransport"]

TCP_SEND_TIMEOUT_S = 2.0
"""A send blocked this long (the peer stopped reading, its window is full) fails, s."""


class TcpTransport(Transport):
    """A TCP connection (``tcp://HOST[:PORT]``, port 2020 by default)."""

    scheme = "tcp"

    def __init__(
        self, url: TransportUrl, *, connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S
    ) -> None:
        super().__init__(url, connect_timeout_s=connect_timeout_s)
        self._sock: socket.socket | None = None

    def _open(self) -> None:
        host, port = self.url.target, self.url.port or DEFAULT_TCP_PORT
        where = f"tcp://{host}:{port}"
        try:
            sock = socket.create_connection((host, port), timeout=self.connect_timeout_s)
        except ConnectionRefusedError as exc:
            raise ConnectionFailed(
                f"nothing listens on {where} (connection refused): is the hand or dorahand-sim "
                "running, and is the port right?"
            ) from exc
        except TimeoutError as exc:
            raise ConnectionFailed(
                f"no answer from {where} within {self.connect_timeout_s:g} s "
                "(wrong address, or the hand is off the network)"
            ) from exc
        except socket.gaierror as exc:
            raise ConnectionFailed(f"unknown host {host!r} ({exc.strerror})") from exc
        except OSError as exc:
            raise ConnectionFailed(f"cannot connect to {where}: {exc}") from exc
        sock.settimeout(None)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)
        try:
            secs = int(TCP_SEND_TIMEOUT_S)
            usecs = int((TCP_SEND_TIMEOUT_S - secs) * 1e6)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDTIMEO, struct.pack("ll", secs, usecs))
        except OSError:  # a platform without SO_SNDTIMEO: sends may block longer
            pass
        self._sock = sock

    def _close(self) -> None:
        sock = self._sock
        if sock is None:
            return
        with contextlib.suppress(OSError):  # not connected any more
            sock.shutdown(socket.SHUT_RDWR)
        sock.close()

    def _write(self, data: bytes) -> None:
        assert self._sock is not None
        self._sock.sendall(data)

    def _read(self, max_bytes: int, timeout_s: float | None) -> bytes | None:
        sock = self._sock
        if sock is None:
            return None
        ready, _, _ = select.select([sock], [], [], timeout_s)
        if not self.is_open:
            return None
        if not ready:
            return b""
        data = sock.recv(max_bytes)
        return data if data else None
