"""``dorahand demo``: the scripted grasp of ``make demo`` on any hand."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors
from host_sdk.demo import HOLD_S, scripted_grasp


def add_subparser(subparsers: Any) -> None:
    """Register ``demo``."""
    p = subparsers.add_parser(
        "demo",
        help="a short scripted grasp: open, pre-grasp, close in current mode, hold, release, open",
        description="Open the hand, move to a pre-grasp pose in position mode, close in current "
        "mode, hold, release (motors off), open again to let go — printing live state.",
    )
    p.add_argument("--hold", type=float, default=HOLD_S, help="hold time, s (default 1)")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Run the demo."""
    with connect(args) as hand:
        result = scripted_grasp(hand, hold_s=args.hold)
    print(f"demo done: {result.states} states, peak grasp force {result.peak_force_mn:.0f} mN")
    return 0
