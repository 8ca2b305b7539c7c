"""``dorahand monitor``: a live table of joints, tactile modules and faults."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli import CliError
from host_sdk.cli.subcommands._common import connect, user_errors
from host_sdk.liveview import LiveView


def add_subparser(subparsers: Any) -> None:
    """Register ``monitor``."""
    p = subparsers.add_parser(
        "monitor",
        help="live table of joints, tactile and faults (Ctrl-C to stop)",
        description="Show the hand's state live, refreshed at the report rate (watches only).",
    )
    p.add_argument("--seconds", type=float, help="stop after this long (default: until Ctrl-C)")
    p.add_argument(
        "--refresh", type=float, help="refreshes per second (default: the hand's report rate)"
    )
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Run the live view."""
    if args.seconds is not None and args.seconds <= 0:
        raise CliError("--seconds must be positive")
    with connect(args, watch=True) as hand:
        refresh = args.refresh or float(hand.report_rate_hz or 60)
        if refresh <= 0:
            raise CliError("--refresh must be positive")
        LiveView(hand, refresh_hz=refresh).run(args.seconds)
    return 0
