"""``dorahand open``: open the hand (every present finger to the OPEN gesture)."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``open``."""
    p = subparsers.add_parser(
        "open",
        help="open the hand: every finger to the OPEN gesture (lets go of an object)",
        description="Move every present finger to the OPEN gesture in position mode "
        "(knuckles bent back to -30°, outer joints and palm bases at 0°) and hold it there. "
        "Unlike `release` (motors off), the joints move.",
    )
    p.add_argument("--wait", action="store_true", help="wait until the hand is open")
    p.add_argument("--speed", type=float, metavar="DPS", help="joint speed for the move")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Open the hand."""
    with connect(args) as hand:
        hand.open(wait=args.wait, speed_dps=args.speed)
    return 0
