"""``dorahand reset``: every joint to zero."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``reset``."""
    p = subparsers.add_parser("reset", help="move every joint to zero (vendor hand_reset)")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Send the reset."""
    with connect(args) as hand:
        hand.reset()
    return 0
