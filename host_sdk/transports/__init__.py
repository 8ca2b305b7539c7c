"""Byte-stream transports to a hand, chosen by URL scheme.

``open_transport("tcp://127.0.0.1")`` parses the URL (:func:`parse_url`), finds the class for its
scheme in :data:`TRANSPORTS` (imported lazily, so pyserial is only imported for serial URLs) and
opens it. Other packages add schemes through the ``dorahand.transport`` entry-point group
(``name = "package.module:ClassName"``), as python-can does with ``can.interface``.

=========  ======================================  =====================================
scheme     class                                   link
=========  ======================================  =====================================
serial     :class:`~.serialport.SerialTransport`   USB CDC/FTDI serial, the emulator's pty
tcp        :class:`~.tcp.TcpTransport`             Ethernet, TCP port 2020
loop       :class:`~.memory.LoopbackTransport`     in-memory loopback
=========  ======================================  =====================================
"""

from __future__ import annotations

import importlib
import logging
from importlib.metadata import entry_points

from host_sdk.errors import InvalidUrl
from host_sdk.transports.base import DEFAULT_CONNECT_TIMEOUT_S, TRAFFIC_LOG_LEVEL, Transport
from host_sdk.transports.memory import LoopbackTransport, MemoryTransport
from host_sdk.transports.url import (
    ACCEPTED_FORMS,
    DEFAULT_BAUD,
    DEFAULT_TCP_PORT,
    TransportUrl,
    parse_url,
)

__all__ = [
    "ACCEPTED_FORMS",
    "DEFAULT_BAUD",
    "DEFAULT_CONNECT_TIMEOUT_S",
    "DEFAULT_TCP_PORT",
    "ENTRY_POINT_GROUP",
    "TRAFFIC_LOG_LEVEL",
    "TRANSPORTS",
    "LoopbackTransport",
    "MemoryTransport",
    "Transport",
    "TransportUrl",
    "open_transport",
    "parse_url",
    "transport_class",
]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "dorahand.transport"
"""Entry-point group through which other packages register transport schemes."""

TRANSPORTS: dict[str, tuple[str, str]] = {
    "serial": ("host_sdk.transports.serialport", "SerialTransport"),
    "tcp": ("host_sdk.transports.tcp", "TcpTransport"),
    "loop": ("host_sdk.transports.memory", "LoopbackTransport"),
}
"""Scheme → (module, class name); modules are imported on first use."""


def _plugin(scheme: str) -> tuple[str, str] | None:
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == scheme:
            module, _, attr = ep.value.partition(":")
            return module, attr
    return None


def transport_class(scheme: str) -> type[Transport]:
    """The transport class registered for ``scheme``.

    :raises InvalidUrl: no transport serves this scheme, or its module cannot be imported.
    """
    target = TRANSPORTS.get(scheme) or _plugin(scheme)
    if target is None:
        raise InvalidUrl(f"no transport for scheme {scheme!r}; accepted: {ACCEPTED_FORMS}")
    module_name, class_name = target
    try:
        module = importlib.import_module(module_name)
        cls = getattr(module, class_name)
    except (ImportError, AttributeError) as exc:
        raise InvalidUrl(
            f"the {scheme} transport ({module_name}.{class_name}) cannot be loaded: {exc}"
        ) from exc
    if not (isinstance(cls, type) and issubclass(cls, Transport)):
        raise InvalidUrl(f"{module_name}.{class_name} is not a Transport")
    return cls


def open_transport(url: str | TransportUrl, *, connect_timeout_s: float | None = None) -> Transport:
    """Parse ``url``, build the transport for its scheme and open it.

    The timeout is, in order: ``connect_timeout_s``, the URL's ``?timeout=``,
    :data:`DEFAULT_CONNECT_TIMEOUT_S`.

    :raises InvalidUrl: a malformed URL or unknown scheme (a ``ValueError``).
    :raises ConnectionFailed: the link cannot be opened.
    """
    parsed = url if isinstance(url, TransportUrl) else parse_url(url)
    timeout = connect_timeout_s or parsed.timeout_s or DEFAULT_CONNECT_TIMEOUT_S
    cls = transport_class(parsed.scheme)
    log.debug("opening %s with %s", parsed, cls.__name__)
    return cls(parsed, connect_timeout_s=timeout).open()
