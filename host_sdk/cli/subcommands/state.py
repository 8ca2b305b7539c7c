"""``dorahand state``: one snapshot of joints, tactile modules and faults."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import connect, print_json, user_errors
from host_sdk.liveview import render_state


def add_subparser(subparsers: Any) -> None:
    """Register ``state``."""
    p = subparsers.add_parser(
        "state",
        help="print the hand's latest state",
        description="Print one state snapshot: joints (°, °/s, mA, mode), tactile modules (mN), "
        "present fingers and faults. --json prints one object: joints keyed by vendor joint name "
        "with position_deg, velocity_dps, current_ma and mode; tactile; fingers_present; faults; "
        "timestamp; seq.",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--timeout", type=float, default=2.0, help="wait this long for a state (s, default 2)"
    )
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Print one state."""
    with connect(args, watch=True) as hand:
        state = hand.state(timeout=args.timeout)
    if args.json:
        print_json(state.as_json())
    else:
        print(render_state(state))
    return 0
