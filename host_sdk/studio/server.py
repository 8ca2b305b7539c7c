"""Serving the studio: uvicorn over the app, in the foreground (the CLI) or in a thread (tests,
the bench).

Only loopback by default. Another address is an explicit choice (``--host``) and then a token is
required on every request and websocket (generated and printed unless given).
"""

from __future__ import annotations

import contextlib
import ipaddress
import logging
import secrets
import socket
import threading
import time
from types import TracebackType

from host_sdk.hand import Hand
from host_sdk.studio.app import create_app
from host_sdk.studio.bus import BusMonitor
from host_sdk.studio.studio import CLIENT_NAME, Studio

__all__ = ["DEFAULT_PORT", "LOOPBACK", "StudioServer", "is_loopback", "new_token"]

log = logging.getLogger(__name__)

DEFAULT_PORT = 8020
"""The studio's default TCP port."""

LOOPBACK = "127.0.0.1"
"""Where the studio listens unless told otherwise."""

LISTEN_BACKLOG = 64
"""Connections the kernel queues while the server starts or is busy (a few pages and tests)."""

START_TIMEOUT_S = 10.0
"""How long starting the server may take, s."""


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and ``localhost``."""
    if host.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def new_token() -> str:
    """A fresh random token (128 bits, URL-safe)."""
    return secrets.token_urlsafe(16)


class StudioServer:
    """The studio on ``host:port`` over a connected :class:`Hand`.

    :param hand: connected (the studio watches until a page asks for control).
    :param port: 0 picks a free port (see :attr:`port` after :meth:`start`).
    :param token: required on every request when given; mandatory for a non-loopback ``host``.
    """

    def __init__(
        self,
        hand: Hand,
        *,
        host: str = LOOPBACK,
        port: int = DEFAULT_PORT,
        token: str | None = None,
        bus: BusMonitor | None = None,
    ) -> None:
        if not is_loopback(host) and not token:
            raise ValueError(
                f"serving the studio on {host} (not loopback) needs a token on every request"
            )
        import uvicorn

        self.hand = hand
        self.host = host
        self.token = token
        self.studio = Studio(hand, bus=bus)
        self._sock = socket.socket(
            socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM
        )
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._sock.bind((host, port))
            # listen now, not when uvicorn starts: a browser or client told the address (the
            # CLI prints it at once) queues until the server accepts instead of being refused
            self._sock.listen(LISTEN_BACKLOG)
        except OSError as exc:
            self._sock.close()
            self.studio.close()
            raise OSError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
        self.port = int(self._sock.getsockname()[1])
        allowed = None
        if is_loopback(host):
            names = {"127.0.0.1", "localhost", "[::1]", host}
            allowed = {f"{n}:{self.port}" for n in names} | names
        self.app = create_app(self.studio, token=token, allowed_hosts=allowed)
        config = uvicorn.Config(
            self.app, log_level="warning", ws="websockets-sansio", lifespan="on", access_log=False
        )
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @classmethod
    def connect(
        cls,
        url: str,
        *,
        host: str = LOOPBACK,
        port: int = DEFAULT_PORT,
        token: str | None = None,
        bus: BusMonitor | None = None,
    ) -> StudioServer:
        """Connect to the hand at ``url`` (watching, reconnecting) and build the server."""
        hand = Hand.connect(url, control="watch", reconnect=True, client_name=CLIENT_NAME)
        try:
            return cls(hand, host=host, port=port, token=token, bus=bus)
        except BaseException:
            hand.close()
            raise

    @property
    def url(self) -> str:
        """The page's address (with the token, when one is needed)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        base = f"http://{host}:{self.port}/"
        return f"{base}?token={self.token}" if self.token else base

    def serve_forever(self) -> None:
        """Serve in this thread until interrupted (Ctrl-C) or :meth:`stop`."""
        try:
            self._server.run(sockets=[self._sock])
        finally:
            self.studio.close()

    def start(self) -> StudioServer:
        """Serve in a background thread; returns once the server accepts connections."""
        self._thread = threading.Thread(target=self.serve_forever, name="studio", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the studio's server did not start")
            time.sleep(0.01)
        return self

    def stop(self) -> None:
        """Stop serving (pages are closed; a controlling page's lease is given back)."""
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(5.0)
        self.studio.close()
        with contextlib.suppress(OSError):
            self._sock.close()

    def __enter__(self) -> StudioServer:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()
