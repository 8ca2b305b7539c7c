"""``dorahand run STRATEGY.json``: run a vendor strategy file (timed steps)."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import add_take_over, connect, user_errors
from host_sdk.runner import run_strategy
from host_sdk.vendor import StrategyStep, load_strategy


def add_subparser(subparsers: Any) -> None:
    """Register ``run``."""
    p = subparsers.add_parser(
        "run",
        help="run a vendor strategy file (state_N nodes of timed targets)",
        description="Run a strategy file in the vendor GUI's format: nodes state_N with "
        "control_num, finger_id[], joint_id[], target_type (position|speed|force|current), "
        "target_value[] and duration_time (ms), in the order of N. The whole file is checked "
        "before the first step is sent.",
    )
    p.add_argument("strategy", metavar="STRATEGY.json")
    p.add_argument("--repeat", type=int, default=1, help="passes through the file (default 1)")
    p.add_argument(
        "--force-unit", choices=("gf", "mN"), default="gf", help="unit of force values (gf)"
    )
    p.add_argument("--check", action="store_true", help="only check the file and list its steps")
    add_take_over(p)
    p.set_defaults(func=run)


def _describe(i: int, step: StrategyStep) -> None:
    print(f"{i:>3} {step.name:<10} {step.duration_s * 1000:>7.0f} ms  {step.command}", flush=True)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Check and run the strategy."""
    strategy = load_strategy(args.strategy, force_unit=args.force_unit)
    if args.check:
        for i, step in enumerate(strategy.steps):
            _describe(i, step)
        print(f"{len(strategy)} steps, {strategy.duration_s:g} s per pass")
        return 0
    with connect(args) as hand:
        run_strategy(hand, strategy, repeat=args.repeat, on_step=_describe)
    return 0
