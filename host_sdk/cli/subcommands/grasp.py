"""``dorahand grasp``: parallel grasp by posture with a distance or a current pair."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``grasp``."""
    p = subparsers.add_parser(
        "grasp",
        help="parallel grasp: --distance MM or --current J0_MA J1_MA (or just --posture)",
        description="Parallel grasp in a posture (three fingers, two, or two opposite), closing "
        "to a distance (0…200 mm) or at a current pair (joint 0 ≤ 700 mA, joint 1 ≤ 400 mA). "
        "With neither, only turns the palm bases to the posture.",
    )
    p.add_argument(
        "--posture",
        default="three",
        choices=("three", "two", "two_opposite"),
        help="finger posture (default: three)",
    )
    how = p.add_mutually_exclusive_group()
    how.add_argument("--distance", type=float, metavar="MM", help="close to this distance, mm")
    how.add_argument(
        "--current", type=float, nargs=2, metavar=("J0_MA", "J1_MA"), help="grasp currents, mA"
    )
    add_take_over(p)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Send the grasp."""
    with connect(args) as hand:
        if args.distance is None and args.current is None:
            hand.set_posture(args.posture)
        elif args.distance is not None:
            hand.grasp(args.posture, distance_mm=args.distance)
        else:
            hand.grasp(args.posture, currents_ma=(args.current[0], args.current[1]))
    return 0
