"""``dorahand plot DIR``: PNG plots of a recording (like the seed's figures 7.6–7.8)."""

from __future__ import annotations

import argparse
from typing import Any

from host_sdk.cli.subcommands._common import user_errors


def add_subparser(subparsers: Any) -> None:
    """Register ``plot``."""
    p = subparsers.add_parser(
        "plot",
        help="plot tactile channels and joint positions of a recording as PNG",
        description="Draw tactile.png (channels in mN over time, command times marked) and "
        "pos.png (joint positions) for an attempt folder (ours or the Eagle Shoal dataset's). "
        "Needs no hand.",
    )
    p.add_argument("dir", metavar="DIR", help="a folder with tactile.txt (and pos.txt, label.txt)")
    p.add_argument("--out", metavar="OUT_DIR", help="where to write the PNGs (default: DIR)")
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Plot."""
    from host_sdk.plots import plot_record

    for path in plot_record(args.dir, args.out):
        print(path)
    return 0
