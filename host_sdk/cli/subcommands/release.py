"""``dorahand release``: open the hand and let go of an object."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``release``."""
    p = subparsers.add_parser("release", help="open the hand and release an object")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Send the release."""
    with connect(args) as hand:
        hand.release()
    return 0
