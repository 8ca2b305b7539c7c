"""``dorahand versions``: main board, finger firmware and configuration versions."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import connect, print_json, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``versions``."""
    p = subparsers.add_parser(
        "versions",
        help="print the main board's and every board's firmware and config versions",
        description="Ask the hand for its protocol, main-board, finger firmware and finger "
        "configuration versions (watches only: never takes control).",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Print the versions."""
    with connect(args, watch=True) as hand:
        v = hand.versions()
    if args.json:
        print_json(v.as_json())
    else:
        print(v)
    return 0
