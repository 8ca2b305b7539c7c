"""``dorahand studio``: the browser studio (live plots, tactile view, control, config, CPA).

The web stack is the optional ``studio`` extra; it is imported only when this command runs.
"""

from __future__ import annotations

import argparse
import webbrowser
from typing import Any

from host_sdk.cli import DEFAULT_URL_ENV, CliError
from host_sdk.cli.subcommands._common import user_errors

DEFAULT_PORT = 8020
"""The studio's default port (host_sdk.studio.server.DEFAULT_PORT; repeated here so ``--help``
does not import the web stack)."""


def add_subparser(subparsers: Any) -> None:
    """Register ``studio``."""
    p = subparsers.add_parser(
        "studio",
        help="serve DoraHand Studio, the browser page for the hand (Ctrl-C to stop)",
        description="Serve DoraHand Studio on 127.0.0.1: live state, plots and tactile view, "
        "control under the lease (watching by default; STOP always works), gestures, strategy "
        "files, configuration and CPA step tests. Another --host needs a token on every "
        "request (printed at start).",
    )
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (default 8020)")
    p.add_argument(
        "--host",
        default=None,
        help="listen on this address instead of 127.0.0.1 (then a token is required)",
    )
    p.add_argument("--token", default=None, help="the token to require (default: a random one)")
    p.add_argument("--open", action="store_true", help="open the page in a web browser")
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C."""
    if not args.url:
        raise CliError(f"no hand given: pass --url tcp://HOST[:PORT] or set ${DEFAULT_URL_ENV}")
    if not 0 <= args.port <= 65535:
        raise CliError(f"--port {args.port} is not a TCP port")
    try:
        from host_sdk.studio.server import LOOPBACK, StudioServer, new_token
    except ImportError as exc:
        raise CliError(
            f"the studio needs its web stack ({exc.name or exc}): "
            "pip install 'dorahand-virtual[studio]'"
        ) from None
    host = args.host or LOOPBACK
    token = args.token
    if args.host is not None:  # an explicit address, loopback or not, always asks for a token
        token = token or new_token()
    server = StudioServer.connect(args.url, host=host, port=args.port, token=token)
    print(f"DoraHand Studio for {args.url}: {server.url}", flush=True)
    if token:
        print(f"token (required on every request): {token}", flush=True)
    if args.open:
        webbrowser.open(server.url)
    try:
        server.serve_forever()
    finally:
        server.hand.close()
    return 0
