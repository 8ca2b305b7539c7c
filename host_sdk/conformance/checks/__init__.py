"""The conformance checks, one module per group; importing this package registers them all."""

from host_sdk.conformance.checks import (
    commands,
    handshake,
    lease,
    link,
    malformed,
    queries,
    stream,
    watchdog,
)

__all__ = [
    "commands",
    "handshake",
    "lease",
    "link",
    "malformed",
    "queries",
    "stream",
    "watchdog",
]
