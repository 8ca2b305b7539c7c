"""``dorahand dbc [-o FILE]``: the internal CAN bus as a DBC file, generated from the catalogue.

Load it in cantools, SavvyCAN or Wireshark to read the bus, e.g. ``candump vcan0 | cantools decode
hand.dbc``. Without ``-o`` the DBC goes to stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from host_sdk.cli import plain_help


def _run(args: argparse.Namespace) -> int:
    from protocol.can.dbc import dbc_string

    text = dbc_string()
    if args.output is None or str(args.output) == "-":
        sys.stdout.write(text)
    else:
        # cantools writes DBC files in cp1252; the catalogue's text is ASCII, so either reads it
        Path(args.output).write_text(text, encoding="cp1252")
        messages = text.count("\nBO_ ")
        print(f"wrote {args.output}: {messages} CAN messages", file=sys.stderr)
    return 0


def add_subparser(subparsers: Any) -> None:
    """Register ``dbc`` with the ``dorahand`` parser."""
    parser = subparsers.add_parser(
        "dbc",
        help="write the internal CAN bus as a DBC file",
        description=plain_help(__doc__ or ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "-o", "--output", type=Path, metavar="FILE", help="write to FILE (default: stdout)"
    )
    parser.set_defaults(func=_run)
