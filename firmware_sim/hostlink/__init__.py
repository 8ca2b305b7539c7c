"""The host link's transports: emulated USB (a pty) and emulated Ethernet (TCP :2020).

* :class:`PtyServer` — a pseudo-terminal whose slave path a host opens like the CDC device;
* :class:`TcpServer` — TCP, 127.0.0.1:2020 by default, several clients at once;
* :class:`Connection` / :class:`Session` — one host's byte stream and the firmware's side of it.

The servers only move bytes: framing, commands, leases and the host watchdog are the main board
firmware's (:mod:`firmware_sim.firmware.main`).
"""

from firmware_sim.hostlink.connection import Connection, Overflow, Session
from firmware_sim.hostlink.pty_server import PtyServer
from firmware_sim.hostlink.server import POLL_PERIOD_S, ByteStreamServer, ServerClosed
from firmware_sim.hostlink.tcp_server import (
    DEFAULT_HOST,
    DEFAULT_PORT,
    TcpServer,
    is_loopback,
    parse_host_port,
)

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "POLL_PERIOD_S",
    "ByteStreamServer",
    "Connection",
    "Overflow",
    "PtyServer",
    "ServerClosed",
    "Session",
    "TcpServer",
    "is_loopback",
    "parse_host_port",
]
