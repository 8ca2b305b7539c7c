"""``dorahand rtkp``: a board's runtime key parameters — get, record, clear."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, print_json, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``rtkp``."""
    p = subparsers.add_parser(
        "rtkp",
        help="runtime key parameters of a board: get, record, clear",
        description="The vendor's runtime key parameters (flash sector, record count, CAN error "
        "count, temperature history, totals and limit counters).",
    )
    p.add_argument("action", choices=("get", "record", "clear"))
    p.add_argument("finger", help="palm, left, right or middle")
    p.add_argument("--json", action="store_true", help="print one JSON object (get)")
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Run the action."""
    with connect(args, watch=args.action == "get") as hand:
        if args.action == "get":
            values = hand.rtkp_get(args.finger)
            if args.json:
                print_json(values)
            else:
                for name, value in values.items():
                    print(f"{name} = {value:g}")
        elif args.action == "record":
            hand.rtkp_record(args.finger)
        else:
            hand.rtkp_clear(args.finger)
    return 0
