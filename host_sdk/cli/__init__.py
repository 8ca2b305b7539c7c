"""The ``dorahand`` command line.

Each subcommand is its own module in :mod:`host_sdk.cli.subcommands` (as in cantools) exposing
``add_subparser(subparsers)``, which registers its parser and sets ``func(args) -> int`` as default.
Modules are discovered at start-up, so adding a subcommand touches no shared list.

User mistakes end as one readable line on stderr and a non-zero exit status, never a traceback:
a subcommand raises :class:`CliError` (or any exception listed in ``USER_ERRORS``).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import pkgutil
import re
import sys
from collections.abc import Sequence

log = logging.getLogger(__name__)

DEFAULT_URL_ENV = "DORAHAND_URL"
"""Environment variable read for ``--url`` when the option is not given."""


class CliError(Exception):
    """A user-facing error of a subcommand: printed as one line, exit status ``code``."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


USER_ERRORS: tuple[type[BaseException], ...] = (CliError, ValueError, OSError, TimeoutError)
"""Exceptions shown as one line rather than a traceback."""


_REST_ROLE = re.compile(r":[a-z]+:`~?(?:[\w.]+\.)?([^`<]+?)`")
_REST_LITERAL = re.compile(r"``(.+?)``", re.S)


def plain_help(text: str) -> str:
    """``text`` (a docstring) with its reST markup taken out, for ``--help``: ````x```` → x,
    ``:class:`~pkg.mod.Name``` → Name."""
    return _REST_LITERAL.sub(r"\1", _REST_ROLE.sub(r"\1", text))


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every discovered subcommand."""
    parser = argparse.ArgumentParser(
        prog="dorahand",
        description="Drive a DoraHand (real or emulated) and work with its protocol.",
    )
    parser.add_argument(
        "--url",
        default=os.environ.get(DEFAULT_URL_ENV),
        help="the hand: tcp://HOST[:PORT] (port 2020 by default) or serial:///dev/ttyACM0 "
        f"or a device path (default: ${DEFAULT_URL_ENV})",
    )
    parser.add_argument(
        "-v", "--verbose", action="count", default=0, help="more log output (-vv for debug)"
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    from host_sdk.cli import subcommands

    for info in sorted(pkgutil.iter_modules(subcommands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{subcommands.__name__}.{info.name}")
        module.add_subparser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``dorahand`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = [logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except USER_ERRORS as exc:
        code = exc.code if isinstance(exc, CliError) else 1
        print(f"dorahand {args.command}: {exc}", file=sys.stderr)
        return code


if __name__ == "__main__":
    sys.exit(main())
