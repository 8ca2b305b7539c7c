"""Hand URLs: one string says how to reach a hand.

Accepted forms::

    tcp://HOST[:PORT]                   Ethernet; port 2020 by default (the vendor's port)
    serial:///dev/ttyACM0[?baud=N]      USB CDC / FTDI serial; 2,000,000 baud by default
    serial://COM3                       (the same on Windows)
    /dev/ttyACM0, ./hand.pty, COM3      a plain device path means serial
    loop://                             an in-memory loopback (what is written is read back)

Query options: ``baud`` (serial only), ``timeout`` (seconds; connect/hello timeout, any scheme).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from urllib.parse import parse_qsl, urlsplit

from host_sdk.errors import InvalidUrl

__all__ = [
    "ACCEPTED_FORMS",
    "DEFAULT_BAUD",
    "DEFAULT_TCP_PORT",
    "TransportUrl",
    "parse_url",
]

DEFAULT_TCP_PORT = 2020
"""The hand's TCP port (vendor ``config.json`` ``socket_map``, hand-spec §5)."""

DEFAULT_BAUD = 2_000_000
"""The hand's serial bit rate (vendor ``serial_baud``, hand-spec §5). A pty ignores it."""

ACCEPTED_FORMS = (
    "tcp://HOST[:PORT] (port 2020 by default), serial:///dev/ttyACM0[?baud=2000000], "
    "a device path such as /dev/ttyACM0, or loop://"
)

_OPTIONS = {"serial": {"baud", "timeout"}, "tcp": {"timeout"}, "loop": {"timeout"}}
_HOST_PORT = re.compile(r"^\[?[\w.\-:]+?\]?:\d{1,5}$")
_WINDOWS_COM = re.compile(r"^COM\d+$", re.IGNORECASE)


@dataclass(frozen=True)
class TransportUrl:
    """A parsed hand URL.

    ``scheme``: ``serial``, ``tcp`` or ``loop`` (or a plug-in's scheme). ``target``: the device
    path (serial) or host (tcp). ``port``: TCP port. ``baud``: serial bit rate.
    ``timeout_s``: connect/hello timeout given in the URL, or None for the caller's default.
    """

    scheme: str
    target: str = ""
    port: int | None = None
    baud: int | None = None
    timeout_s: float | None = None
    extra: dict[str, str] = field(default_factory=dict, compare=False)

    def __str__(self) -> str:
        if self.scheme == "tcp":
            host = f"[{self.target}]" if ":" in self.target else self.target
            return f"tcp://{host}:{self.port}"
        if self.scheme == "serial":
            q = f"?baud={self.baud}" if self.baud and self.baud != DEFAULT_BAUD else ""
            return f"serial://{self.target}{q}"
        return f"{self.scheme}://{self.target}"


def _bad(url: str, why: str) -> InvalidUrl:
    return InvalidUrl(f"cannot use hand URL {url!r}: {why}; accepted: {ACCEPTED_FORMS}")


def _options(url: str, scheme: str, query: str) -> dict[str, str]:
    opts = dict(parse_qsl(query, keep_blank_values=True))
    allowed = _OPTIONS.get(scheme)
    if allowed is not None:
        unknown = sorted(set(opts) - allowed)
        if unknown:
            raise _bad(
                url,
                f"unknown option {', '.join(unknown)} for {scheme} "
                f"(known: {', '.join(sorted(allowed))})",
            )
    return opts


def _timeout(url: str, opts: dict[str, str]) -> float | None:
    if "timeout" not in opts:
        return None
    try:
        t = float(opts["timeout"])
    except ValueError:
        raise _bad(url, f"timeout={opts['timeout']!r} is not a number of seconds") from None
    if not t > 0:
        raise _bad(url, "timeout must be a positive number of seconds")
    return t


def _serial(url: str, path: str, opts: dict[str, str]) -> TransportUrl:
    if not path:
        raise _bad(url, "no device path")
    baud = DEFAULT_BAUD
    if "baud" in opts:
        try:
            baud = int(opts["baud"])
        except ValueError:
            raise _bad(url, f"baud={opts['baud']!r} is not an integer") from None
        if baud <= 0:
            raise _bad(url, "baud must be positive")
    return TransportUrl("serial", path, baud=baud, timeout_s=_timeout(url, opts))


def parse_url(url: str) -> TransportUrl:
    """Parse a hand URL, filling in the defaults (port 2020, 2,000,000 baud).

    :raises InvalidUrl: (a ``ValueError``) the URL is empty, malformed or of an unknown scheme;
        the message lists the accepted forms.
    """
    text = str(url).strip()
    if not text:
        raise _bad(text, "it is empty")
    if _WINDOWS_COM.match(text):
        return TransportUrl("serial", text, baud=DEFAULT_BAUD)
    if "://" not in text:
        if _HOST_PORT.match(text) and not text.startswith(("/", ".")):
            raise _bad(text, f"a host and port need a scheme: did you mean tcp://{text}?")
        path, _, query = text.partition("?")
        return _serial(text, path, _options(text, "serial", query))
    parts = urlsplit(text)
    scheme = parts.scheme.lower()
    opts = _options(text, scheme, parts.query)
    if scheme == "serial":
        return _serial(text, parts.netloc + parts.path, opts)
    if scheme == "tcp":
        if parts.path not in ("", "/"):
            raise _bad(text, f"a tcp URL has no path (got {parts.path!r})")
        try:
            host, port = parts.hostname, parts.port
        except ValueError as exc:
            raise _bad(text, f"bad port ({exc})") from None
        if not host:
            raise _bad(text, "no host")
        if port == 0:
            raise _bad(text, "port 0 is not a port")
        return TransportUrl(
            "tcp", host, port=port or DEFAULT_TCP_PORT, timeout_s=_timeout(text, opts)
        )
    if scheme == "loop":
        return TransportUrl("loop", timeout_s=_timeout(text, opts))
    if not scheme:
        raise _bad(text, "no scheme")
    # A plug-in scheme (see host_sdk.transports): pass the rest through untouched.
    return TransportUrl(
        scheme,
        parts.netloc + parts.path,
        port=None,
        timeout_s=_timeout(text, opts) if "timeout" in opts else None,
        extra={k: v for k, v in opts.items() if k != "timeout"},
    )
