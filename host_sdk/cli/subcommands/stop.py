"""``dorahand stop [JOINT]``: stop driving every joint, one joint, or one finger."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``stop``."""
    p = subparsers.add_parser(
        "stop",
        help="stop driving joints (the vendor's STOP; all joints by default)",
        description="Stop driving every joint, one joint (by name), or both joints of a finger. "
        "Works while another client controls the hand (an emergency stop is never refused).",
    )
    p.add_argument("joint", nargs="?", help="a joint name or alias (default: every joint)")
    p.add_argument("--finger", help="stop both joints of this finger (palm, left, right, middle)")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Send the stop."""
    with connect(args, watch=not args.take_over) as hand:
        hand.stop(args.joint, finger=args.finger)
    return 0
