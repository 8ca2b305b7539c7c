"""``dorahand set``: report rate, max current and speed per joint."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli import CliError
from host_sdk.cli.subcommands._common import add_take_over, connect, parse_assignments, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``set``."""
    p = subparsers.add_parser(
        "set",
        help="set the report rate, max current or speed of joints",
        description="Settings: the state stream's rate (1…60 Hz), maximum motor current per joint "
        "(joint 0 ≤ 700 mA, joint 1 ≤ 400 mA) and move speed per joint (0.1…1000 °/s). A single "
        "number instead of NAME=VALUE pairs applies to every present joint.",
    )
    p.add_argument("--report-rate", type=int, metavar="HZ", help="state stream rate, Hz")
    p.add_argument(
        "--max-current", nargs="+", metavar="NAME=MA", help="e.g. L0=600 L1=300, or one number"
    )
    p.add_argument("--speed", nargs="+", metavar="NAME=DPS", help="e.g. L0=90, or one number")
    add_take_over(p)
    p.set_defaults(func=run)


def _values(items: list[str], what: str) -> dict[str, float] | float:
    if len(items) == 1 and "=" not in items[0]:
        try:
            return float(items[0])
        except ValueError:
            raise CliError(f"{what}: {items[0]!r} is neither a number nor NAME=VALUE") from None
    return parse_assignments(items, what)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Apply the settings given."""
    if args.report_rate is None and not args.max_current and not args.speed:
        raise CliError("nothing to set: give --report-rate, --max-current or --speed")
    max_current = _values(args.max_current, "max current") if args.max_current else None
    speed = _values(args.speed, "speed") if args.speed else None
    with connect(args) as hand:
        if args.report_rate is not None:
            hand.set_report_rate(args.report_rate)
        if max_current is not None:
            hand.set_max_current(max_current)
        if speed is not None:
            hand.set_speed(speed)
    return 0
