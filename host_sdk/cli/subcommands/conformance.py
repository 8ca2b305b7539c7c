"""``dorahand conformance``: check a device (virtual or real) against the host-link protocol.

::

    dorahand conformance --url tcp://192.168.1.20 --junit conformance.xml
    dorahand conformance --url /dev/DoraHand_ttyUSB --select 'malformed.*' --select stream

Prints one line per check (PASS / FAIL / SKIP / ERROR with what was observed), a summary, and
exits 0 when every check passed (skips allowed), 1 when one failed, 2 when the run could not
start. The hand moves during the command checks: clear its workspace first.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from host_sdk.cli import CliError

EXIT_FAILED = 1
EXIT_NOT_STARTED = 2


def add_subparser(subparsers: Any) -> None:
    """Register ``conformance``."""
    p = subparsers.add_parser(
        "conformance",
        help="check a device against the host-link protocol (handshake, commands, stream, "
        "malformed input)",
        description="Run the protocol conformance checks against a DoraHand (real or emulated) "
        "and print pass/fail per check with the observed value. The hand moves during the "
        "command checks.",
    )
    p.add_argument(
        "--url",
        dest="conformance_url",
        metavar="URL",
        help="the device (default: the global --url or $DORAHAND_URL)",
    )
    p.add_argument("--junit", metavar="FILE", help="also write a JUnit XML report to FILE")
    p.add_argument("--json", action="store_true", help="print the report as one JSON object")
    p.add_argument(
        "--select",
        action="append",
        metavar="PATTERN",
        help="run only checks whose id or group matches (glob; repeatable), e.g. 'malformed.*'",
    )
    p.add_argument(
        "--take-over",
        action="store_true",
        help="take the control lease from another client instead of refusing to start",
    )
    p.add_argument(
        "--timeout", type=float, default=1.0, help="reply timeout per request, s (default 1)"
    )
    p.add_argument("--list", action="store_true", help="list the checks and exit")
    p.add_argument("-q", "--quiet", action="store_true", help="print only failures and the summary")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the checks and print the report."""
    from host_sdk.conformance import (
        CheckResult,
        ConformanceError,
        Status,
        run_conformance,
        selected_checks,
        write_junit,
    )

    if args.list:
        for c in selected_checks(args.select):
            print(f"{c.id:<45} {c.description}")
        return 0
    url = args.conformance_url or args.url
    if not url:
        raise CliError("give the device with --url URL (e.g. tcp://127.0.0.1:2020)", 2)
    if not args.timeout > 0:
        raise CliError("--timeout must be positive", 2)
    live = not args.json and sys.stdout.isatty() and not args.quiet

    def progress(r: CheckResult) -> None:
        if live or (args.quiet and r.status in (Status.FAIL, Status.ERROR)):
            print(f"{r.status.name:<5} {r.id}  {r.observed}", flush=True)

    try:
        report = run_conformance(
            url,
            select=args.select,
            reply_timeout_s=args.timeout,
            take_over=args.take_over,
            progress=progress,
        )
    except ConformanceError as exc:
        print(f"dorahand conformance: {exc}", file=sys.stderr)
        return EXIT_NOT_STARTED
    if args.junit:
        path = write_junit(report, args.junit)
        print(f"JUnit XML written to {path}", file=sys.stderr)
    if args.json:
        print(json.dumps(report.as_json(), indent=2))
    elif args.quiet:
        print(report.render().splitlines()[-1])
    elif not live:
        print(report.render())
    else:
        print(report.render().splitlines()[-1])
    return 0 if report.passed else EXIT_FAILED
