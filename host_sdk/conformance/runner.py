"""Run the conformance checks against one device and collect a :class:`ConformanceReport`.

The runner opens the main link, says Hello, takes the control lease (or, with ``take_over``,
takes it from whoever holds it), keeps the hand's watchdog fed with heartbeats, and runs every
selected check in order. A check that fails does not stop the run; a lost link does (the
remaining checks are reported as errors). At the end it stops the joints, gives the lease back
and closes the link. The hand moves during the ``commands`` checks: clear its workspace.
"""

from __future__ import annotations

import fnmatch
import logging
import time
import traceback
from collections.abc import Callable, Sequence

from host_sdk.conformance.link import DEFAULT_REPLY_TIMEOUT_S, RawLink
from host_sdk.conformance.registry import (
    CHECKS,
    GROUPS,
    Check,
    CheckFailed,
    CheckSkipped,
    Context,
    describe,
)
from host_sdk.conformance.report import CheckResult, ConformanceReport, Status
from protocol.host import LeaseRole, WatchdogBehaviour
from protocol.host import messages as m

__all__ = ["ConformanceError", "run_conformance", "selected_checks"]

log = logging.getLogger(__name__)

RUN_WATCHDOG_MS = 1000
"""The host watchdog armed for the run, ms (heartbeats every 100 ms keep it fed)."""


class ConformanceError(Exception):
    """The run could not start (no connection, no Welcome, the lease is held elsewhere)."""


def selected_checks(patterns: Sequence[str] | None = None) -> list[Check]:
    """The registered checks whose ``group.name`` matches one of the glob ``patterns``
    (all of them when none are given), in run order."""
    import host_sdk.conformance.checks  # noqa: F401 - registers the checks

    chosen = [
        c
        for c in CHECKS
        if not patterns
        or any(fnmatch.fnmatchcase(c.id, p) or fnmatch.fnmatchcase(c.group, p) for p in patterns)
    ]
    return sorted(chosen, key=lambda c: GROUPS.index(c.group))


def _start(url: str, reply_timeout_s: float, take_over: bool) -> tuple[RawLink, m.Welcome]:
    try:
        link = RawLink.open(url, name="dorahand-conformance")
    except Exception as exc:
        raise ConformanceError(f"cannot open {url}: {exc}") from exc
    try:
        welcome = link.hello(max(2.0, reply_timeout_s))
        if not isinstance(welcome, m.Welcome):
            raise ConformanceError(
                f"{url} answered the Hello with {describe(welcome)}; is it a DoraHand?"
            )
        if welcome.lease is LeaseRole.OTHER and not take_over:
            raise ConformanceError(
                "another client controls the hand; stop it, or pass --take-over to take control"
            )
        lease_msg = m.LeaseTakeOver(link.name) if take_over else m.LeaseAcquire(link.name)
        got = link.request(lease_msg, reply_timeout_s)
        if not isinstance(got, m.Ack):
            raise ConformanceError(f"could not take the control lease: {describe(got)}")
        link.heartbeats.set()
        got = link.request(m.ConfigureWatchdog(RUN_WATCHDOG_MS, WatchdogBehaviour.HOLD))
        if not isinstance(got, m.Ack):
            raise ConformanceError(f"could not arm the host watchdog: {describe(got)}")
    except BaseException:
        link.close()
        raise
    return link, welcome


def _run_one(ctx: Context, c: Check) -> CheckResult:
    t0 = time.monotonic()
    status, observed, expected, detail = Status.PASS, "", c.expected, ""
    try:
        observed = c.func(ctx)
    except CheckFailed as exc:
        status, observed, expected, detail = Status.FAIL, exc.observed, exc.expected, exc.detail
    except CheckSkipped as exc:
        status, observed = Status.SKIP, str(exc)
    except Exception as exc:  # noqa: BLE001 - a check that breaks is reported, and the run goes on
        status, observed = Status.ERROR, f"{type(exc).__name__}: {exc}"
        detail = "".join(traceback.format_exception(exc)[-3:]).rstrip()
    ctx.link.drop_replies()
    return CheckResult(
        c.group, c.name, c.description, status, observed, expected, detail, time.monotonic() - t0
    )


def run_conformance(
    url: str,
    *,
    select: Sequence[str] | None = None,
    reply_timeout_s: float = DEFAULT_REPLY_TIMEOUT_S,
    take_over: bool = False,
    progress: Callable[[CheckResult], None] | None = None,
) -> ConformanceReport:
    """Check the device at ``url`` against the protocol.

    ``select``: glob patterns of check ids or groups (``"stream"``, ``"malformed.bad_*"``).
    ``progress``: called with each result as it is known (for live output).

    :raises ConformanceError: the run could not start (the message says why).
    """
    checks = selected_checks(select)
    if not checks:
        raise ConformanceError(f"no check matches {list(select or [])}")
    started = time.monotonic()
    link, welcome = _start(url, reply_timeout_s, take_over)
    ctx = Context(url, link, welcome, reply_timeout_s)
    report = ConformanceReport(
        url,
        device={
            "product": welcome.product.name,
            "main_version": welcome.main_version,
            "protocol": str(welcome.protocol_version),
            "report_rate_hz": str(welcome.report_rate_hz),
            "present_slots": ",".join(map(str, ctx.present_slots)),
        },
    )
    try:
        for c in checks:
            if link.lost is not None:
                result = CheckResult(
                    c.group, c.name, c.description, Status.ERROR, f"link lost: {link.lost}"
                )
            else:
                result = _run_one(ctx, c)
            report.results.append(result)
            if progress is not None:
                progress(result)
    finally:
        if link.lost is None:
            link.request(m.Stop(), reply_timeout_s)
            link.request(m.LeaseRelease(), reply_timeout_s)
        link.close()
        report.duration_s = time.monotonic() - started
    return report
