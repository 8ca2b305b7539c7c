"""``dorahand vector MODE TYPE V…``: the vendor's flat vector command (9999 = no motion)."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors
from host_sdk.vendor import parse_vendor_vector


def add_subparser(subparsers: Any) -> None:
    """Register ``vector``."""
    p = subparsers.add_parser(
        "vector",
        help="send the vendor's flat vector command (mode, hand type, 8 targets)",
        description="The vendor's hand_joint_control vector: mode (0 position °, 1 current mA, "
        "2 velocity °/s, 3 force), hand type (0 = 3F), then joint 0 and joint 1 of palm, left, "
        "right, middle; 9999 = no motion. Each value stands on its own (the vendor sample's "
        "joint-1-gated-on-joint-0 bug is not reproduced).",
    )
    p.add_argument("values", nargs=10, type=float, metavar="V", help="the 10 vector values")
    p.add_argument(
        "--force-unit", choices=("gf", "mN"), default="gf", help="unit of force values (gf)"
    )
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Send the vector."""
    command = parse_vendor_vector(args.values, force_unit=args.force_unit)
    with connect(args) as hand:
        hand.send(command)
    print(command)
    return 0
