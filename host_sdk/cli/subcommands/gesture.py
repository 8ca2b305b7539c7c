"""``dorahand gesture NAME``: one of the vendor's 3F gestures."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors
from host_sdk.vendor import GESTURES_3F, gesture


def add_subparser(subparsers: Any) -> None:
    """Register ``gesture``."""
    p = subparsers.add_parser(
        "gesture",
        help=f"take a vendor gesture: {', '.join(GESTURES_3F)}",
        description="Move to one of the vendor GUI's gestures valid on the 3F hand (angles are "
        "this SDK's choices, see host_sdk.vendor). --list shows them.",
    )
    p.add_argument("name", nargs="?", help="gesture name (case-insensitive)")
    p.add_argument("--list", action="store_true", help="list the gestures and their angles")
    p.add_argument("--wait", action="store_true", help="wait until the hand is there")
    p.add_argument("--speed", type=float, metavar="DPS", help="joint speed for the move")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Move to the gesture, or list them."""
    if args.list or not args.name:
        for g in GESTURES_3F.values():
            angles = " ".join(
                f"{k.removeprefix('finger_').removesuffix('_joint')}={v:g}"
                for k, v in g.positions_deg.items()
            )
            print(f"{g.name:<8} {g.description}\n         {angles}")
        return 0
    g = gesture(args.name)
    with connect(args) as hand:
        hand.move(dict(g.positions_deg), speed_dps=args.speed, wait=args.wait)
    return 0
