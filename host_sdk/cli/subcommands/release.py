"""``dorahand release``: every motor off (vendor RELEASE); ``dorahand open`` opens the hand."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``release``."""
    p = subparsers.add_parser(
        "release",
        help="every motor off: the joints stay where they are (to open the hand: open)",
        description="The vendor's RELEASE: every joint stops being driven and stays where it "
        "is; it does not open the hand (an assumption: the vendor does not document it). "
        "To let go of an object, use `dorahand open`.",
    )
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Send the release."""
    with connect(args) as hand:
        hand.release()
    return 0
