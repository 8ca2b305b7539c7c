"""``dorahand move NAME=DEG …``: position-mode targets for named joints."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, parse_assignments, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``move``."""
    p = subparsers.add_parser(
        "move",
        help="move joints to positions in degrees (NAME=DEG …)",
        description="Move joints in position mode; joints not named stay where they are. Names: "
        "vendor names (finger_left_middle_joint), without _joint, or aliases LP RP L0 L1 R0 R1 "
        "M0 M1 (P = palm base, 0 = knuckle base, 1 = outer joint). Range ±90°.",
    )
    p.add_argument("targets", nargs="+", metavar="NAME=DEG", help="e.g. L0=30 R0=30 M1=-10")
    p.add_argument("--speed", type=float, metavar="DPS", help="set these joints' speed first")
    p.add_argument("--wait", action="store_true", help="wait until the joints arrive")
    p.add_argument("--tolerance", type=float, default=0.5, help="arrival tolerance, ° (0.5)")
    p.add_argument("--timeout", type=float, help="give up waiting after this long, s")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Send the move."""
    targets = parse_assignments(args.targets, "joint target")
    with connect(args) as hand:
        state = hand.move(
            targets,
            speed_dps=args.speed,
            wait=args.wait,
            tolerance_deg=args.tolerance,
            timeout=args.timeout,
        )
        if state is not None:
            print(
                " ".join(
                    f"{state.joints[n].alias}={state.joints[n].position_deg:.2f}"
                    for n in [hand.layout.joint(k).name for k in targets]
                )
            )
    return 0
