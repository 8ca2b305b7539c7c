"""The host watchdog: a silent lease holder makes the hand apply its configured behaviour, and
the hand reports both the firing and the host's return."""

from __future__ import annotations

import struct
import time

from host_sdk.conformance.registry import CheckFailed, CheckSkipped, Context, check, describe
from protocol.host import JointMode, RejectCode, WatchdogBehaviour, encode_frame
from protocol.host import messages as m

WATCHDOG_TIMEOUT_MS = 100
"""The timeout armed by these checks, ms (the protocol's minimum is 50 ms)."""

FIRE_MARGIN_S = 0.15
"""How late the watchdog may fire after its timeout, s (a real hand checks it on its tick; the
host's own scheduling adds some)."""


def _silence(ctx: Context, behaviour: WatchdogBehaviour) -> tuple[m.WatchdogFired, float]:
    """Arm the watchdog, go silent, and return the WatchdogFired event and its delay."""
    link = ctx.link
    ctx.expect_ack(m.ConfigureWatchdog(WATCHDOG_TIMEOUT_MS, behaviour))
    link.heartbeats.clear()
    time.sleep(0.05)
    ctx.expect_reply(m.QueryReportRate(), m.ReportRate)  # the last frame the hand hears
    silent_from = time.monotonic()
    ev = link.wait_event(
        lambda e: isinstance(e, m.WatchdogFired),
        WATCHDOG_TIMEOUT_MS / 1e3 + FIRE_MARGIN_S + 0.5,
        since=silent_from,
    )
    if ev is None:
        raise CheckFailed("no WatchdogFired", f"WatchdogFired after {WATCHDOG_TIMEOUT_MS} ms")
    fired = ev.message
    assert isinstance(fired, m.WatchdogFired)
    return fired, ev.at_s - silent_from


def _come_back(ctx: Context) -> m.HostReturned:
    since = time.monotonic()
    ctx.link.send(m.Heartbeat(0))
    ev = ctx.link.wait_event(lambda e: isinstance(e, m.HostReturned), 1.0, since=since)
    if ev is None:
        raise CheckFailed("no HostReturned after a Heartbeat", "HostReturned")
    back = ev.message
    assert isinstance(back, m.HostReturned)
    return back


def _restore(ctx: Context) -> None:
    ctx.link.heartbeats.set()
    ctx.link.send(m.Heartbeat(0))
    ctx.reply(m.ConfigureWatchdog(1000, WatchdogBehaviour.HOLD))


@check(
    "watchdog",
    "fires_and_host_returns",
    "A silent holder: WatchdogFired after the timeout (HOLD); a Heartbeat: HostReturned",
)
def fires_and_host_returns(ctx: Context) -> str:
    try:
        fired, delay = _silence(ctx, WatchdogBehaviour.HOLD)
        limit = WATCHDOG_TIMEOUT_MS / 1e3
        if fired.timeout_ms != WATCHDOG_TIMEOUT_MS or fired.behaviour is not WatchdogBehaviour.HOLD:
            raise CheckFailed(
                f"WatchdogFired({fired.timeout_ms} ms, {fired.behaviour.name})",
                f"({WATCHDOG_TIMEOUT_MS} ms, HOLD)",
            )
        if not limit * 0.9 <= delay <= limit + FIRE_MARGIN_S:
            raise CheckFailed(
                f"fired {delay * 1e3:.0f} ms after the last frame",
                f"{WATCHDOG_TIMEOUT_MS}…{WATCHDOG_TIMEOUT_MS + FIRE_MARGIN_S * 1e3:.0f} ms",
            )
        back = _come_back(ctx)
        if back.silent_ms < WATCHDOG_TIMEOUT_MS:
            raise CheckFailed(
                f"HostReturned silent_ms {back.silent_ms}", f"≥ {WATCHDOG_TIMEOUT_MS}"
            )
    finally:
        _restore(ctx)
    return (
        f"fired {delay * 1e3:.0f} ms after the last frame (timeout {WATCHDOG_TIMEOUT_MS} ms); "
        f"HostReturned after {back.silent_ms} ms"
    )


@check(
    "watchdog",
    "stop_behaviour",
    "With behaviour STOP the watchdog stops driving every joint (IDLE in the stream)",
)
def stop_behaviour(ctx: Context) -> str:
    if not ctx.finger_slots:
        raise CheckSkipped("no finger is present")
    try:
        fired, delay = _silence(ctx, WatchdogBehaviour.STOP)
        if fired.behaviour is not WatchdogBehaviour.STOP:
            raise CheckFailed(f"behaviour {fired.behaviour.name}", "STOP")
        deadline = time.monotonic() + 0.5
        modes: list[JointMode] = []
        while time.monotonic() < deadline:
            s = ctx.link.next_state(0.5)
            if s is None:
                continue
            modes = [js.mode for f in s.fingers for js in f.joints]
            if modes and all(md is JointMode.IDLE for md in modes):
                break
        else:
            raise CheckFailed(
                "modes " + ",".join(md.name for md in modes) + " 0.5 s after the watchdog",
                "every finger joint IDLE",
            )
        _come_back(ctx)
    finally:
        _restore(ctx)
    return f"fired after {delay * 1e3:.0f} ms; {len(modes)} finger joints IDLE"


@check(
    "watchdog",
    "timeout_below_minimum",
    "ConfigureWatchdog with 10 ms (below the 50 ms minimum) is refused OUT_OF_RANGE",
)
def timeout_below_minimum(ctx: Context) -> str:
    seq = ctx.link.next_seq()
    ctx.link.send_raw(encode_frame(m.ConfigureWatchdog.TYPE, seq, struct.pack("<HB", 10, 0)))
    got = ctx.link.wait_reply(seq, ctx.reply_timeout_s)
    if not isinstance(got, m.Reject) or got.code is not RejectCode.OUT_OF_RANGE:
        raise CheckFailed(describe(got), "Reject OUT_OF_RANGE")
    return f"Reject OUT_OF_RANGE ({got.reason!r})"
