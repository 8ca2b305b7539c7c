"""``dorahand record DIR --seconds S``: record a session in the Eagle Shoal dataset layout."""

from __future__ import annotations

import argparse
import time
from typing import Any

from host_sdk.cli import CliError
from host_sdk.cli.subcommands._common import connect, user_errors
from host_sdk.dataset import DATASET_STEP_S, AttemptKey
from host_sdk.recorder import SessionRecorder


def add_subparser(subparsers: Any) -> None:
    """Register ``record``."""
    p = subparsers.add_parser(
        "record",
        help="record the hand's state into tactile.txt / pos.txt (dataset layout)",
        description="Record S seconds of state (watching only) into DIR in the layout of the "
        "Eagle Shoal dataset: tactile.txt (steps × 16, mN), pos.txt (steps × 8, °), resampled "
        "to the dataset's 0.06 s step by default (--step 0.016667 keeps a 60 Hz stream's every "
        "state), and recording.json beside them: the step, rate, column names, the hand and its "
        "versions. With --object/--current/--weight/--direction/--attempt the files go to "
        "DIR/object/current_weight/direction/attempt/.",
    )
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--seconds", type=float, required=True, help="how long to record, s")
    p.add_argument(
        "--step",
        type=float,
        default=DATASET_STEP_S,
        metavar="S",
        help=f"time step of the files, s (default {DATASET_STEP_S:g}, the public dataset's)",
    )
    p.add_argument("--object")
    p.add_argument("--current", type=int, metavar="MA")
    p.add_argument("--weight", type=int, metavar="G")
    p.add_argument("--direction", choices=("back", "right", "top"))
    p.add_argument("--attempt", type=int)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Record and write."""
    if not args.seconds > 0:
        raise CliError("--seconds must be positive")
    if not args.step > 0:
        raise CliError("--step must be positive")
    parts = (args.object, args.current, args.weight, args.direction, args.attempt)
    if any(x is not None for x in parts) and not all(x is not None for x in parts):
        raise CliError("give all of --object --current --weight --direction --attempt, or none")
    key = AttemptKey(*parts) if all(x is not None for x in parts) else None
    with (
        connect(args, watch=True) as hand,
        SessionRecorder(hand, step_s=args.step, auto_marks=False) as rec,
    ):
        hand.state()
        time.sleep(args.seconds)
    if rec.samples == 0:
        raise CliError("no state arrived while recording")
    folder = rec.save(args.dir, key)
    print(f"recorded {rec.samples} states into {folder}")
    return 0
