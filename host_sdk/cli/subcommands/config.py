"""``dorahand config``: a board's configuration — read, write, save, load, diff, reset."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from host_sdk.cli import CliError
from host_sdk.cli.subcommands._common import (
    add_take_over,
    connect,
    parse_assignments,
    print_json,
    user_errors,
)
from host_sdk.hand import FingerConfig


def add_subparser(subparsers: Any) -> None:
    """Register ``config`` and its actions."""
    p = subparsers.add_parser(
        "config",
        help="read, write, save, load or diff a board's configuration",
        description="A finger (or palm) board's flash configuration, parameter by parameter "
        "(names of protocol.params, e.g. j0.current.max_current).",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = actions.add_parser("read", help="print a board's configuration")
    r.add_argument("finger", help="palm, left, right or middle")
    r.add_argument("--json", action="store_true", help="print one JSON object")
    w = actions.add_parser("write", help="write NAME=VALUE parameters (and save to flash)")
    w.add_argument("finger")
    w.add_argument("values", nargs="+", metavar="NAME=VALUE")
    w.add_argument("--no-save", action="store_true", help="do not store them in flash")
    add_take_over(w)
    s = actions.add_parser("save", help="read a board's configuration into a JSON file")
    s.add_argument("finger")
    s.add_argument("file", metavar="FILE.json")
    ld = actions.add_parser("load", help="write a JSON configuration file to a board")
    ld.add_argument("file", metavar="FILE.json")
    ld.add_argument("--finger", help="the board to write (default: the one named in the file)")
    ld.add_argument("--no-save", action="store_true", help="do not store it in flash")
    add_take_over(ld)
    d = actions.add_parser(
        "diff",
        help="parameters that differ from the catalogue's template values (a board fresh from "
        "the factory also lists its own calibration)",
    )
    d.add_argument("source", help="a board (palm, left, …) or a JSON configuration file")
    d.add_argument("--json", action="store_true", help="print one JSON object")
    rs = actions.add_parser(
        "reset",
        help="restore a finger's factory configuration and store it in flash",
        description="Restore a finger board's factory configuration (its own image: the "
        "catalogue's defaults and its factory calibration) and save it, replacing a changed "
        "stored configuration (what `config diff` shows).",
    )
    rs.add_argument("finger", nargs="?", help="left, right or middle (or give --slot)")
    rs.add_argument("--slot", type=int, help="the finger's slot number (1…6)")
    rs.add_argument("--no-save", action="store_true", help="only in RAM, not in flash")
    add_take_over(rs)
    p.set_defaults(func=run)


@user_errors
def run(args: argparse.Namespace) -> int:
    """Dispatch the action."""
    action = args.action
    if action == "read":
        with connect(args, watch=True) as hand:
            cfg = hand.config_read(args.finger)
        if args.json:
            print_json({"finger": cfg.finger, "values": dict(cfg.values)})
        else:
            for name, value in cfg.values.items():
                print(f"{name} = {value:g}")
        return 0
    if action == "write":
        values = parse_assignments(args.values, "parameter")
        with connect(args) as hand:
            hand.config_write(args.finger, values, save=not args.no_save)
        return 0
    if action == "save":
        with connect(args, watch=True) as hand:
            cfg = hand.config_read(args.finger)
        print(f"wrote {cfg.save(args.file)} ({len(cfg.values)} parameters)")
        return 0
    if action == "load":
        cfg = FingerConfig.load(args.file)
        finger = args.finger or cfg.finger
        if not finger:
            raise CliError(f"{args.file} names no board: give --finger")
        with connect(args) as hand:
            hand.config_write(finger, cfg, save=not args.no_save)
        return 0
    if action == "reset":
        if (args.finger is None) == (args.slot is None):
            raise CliError("config reset: name the finger (left, right, middle) or give --slot N")
        target: str | int = args.finger if args.finger is not None else args.slot
        with connect(args) as hand:
            hand.config_reset(target, save=not args.no_save)
        where = args.finger or f"slot {args.slot}"
        print(f"{where}: factory configuration restored" + ("" if args.no_save else " and saved"))
        return 0
    # diff
    if Path(args.source).suffix == ".json" or Path(args.source).is_file():
        cfg = FingerConfig.load(args.source)
    else:
        with connect(args, watch=True) as hand:
            cfg = hand.config_read(args.source)
    diffs = cfg.diff()
    if args.json:
        print_json(
            [
                {"name": d.name, "unit": d.unit, "factory": d.factory, "value": d.value}
                for d in diffs
            ]
        )
    elif not diffs:
        print("same as the catalogue's template values")
    else:
        for d in diffs:
            print(d)
    return 0
