"""The control lease: one client commands, others watch; taking over is explicit and announced."""

from __future__ import annotations

import time

from host_sdk.conformance.checks._motion import assert_unmoved, settle, snapshot
from host_sdk.conformance.registry import CheckFailed, CheckSkipped, Context, check, describe
from protocol.host import JointMode, LeaseRole, RejectCode
from protocol.host import messages as m

EVENT_TIMEOUT_S = 1.0


@check("lease", "second_client_watches", "A second client is welcomed as a watcher and may query")
def second_client_watches(ctx: Context) -> str:
    with ctx.second_link("conformance-watcher", hello=False) as other:
        w = other.hello(ctx.reply_timeout_s)
        if not isinstance(w, m.Welcome):
            raise CheckFailed(f"Hello answered by {describe(w)}", "Welcome")
        if w.lease is not LeaseRole.OTHER:
            raise CheckFailed(f"role {w.lease.name} while the main link holds it", "OTHER")
        ctx.expect_reply(m.QueryReportRate(), m.ReportRate, other)
        if other.next_state(1.0) is None:
            raise CheckFailed("no states for the watcher", "the state stream")
    return "Welcome with role OTHER; queries answered; states streamed"


@check(
    "lease",
    "second_client_cannot_command",
    "A client without the lease is refused NOT_LEASE_HOLDER and nothing moves",
)
def second_client_cannot_command(ctx: Context) -> str:
    if not ctx.finger_slots:
        raise CheckSkipped("no finger is present")
    slot = ctx.finger_slots[0]
    before = snapshot(settle(ctx.link))
    with ctx.second_link("conformance-intruder") as other:
        target = m.JointTarget(slot, 0, JointMode.POSITION, 30.0)
        ctx.expect_reject(m.JointControl((target,)), RejectCode.NOT_LEASE_HOLDER, other)
        ctx.expect_reject(m.Reset(), RejectCode.NOT_LEASE_HOLDER, other)
        ctx.expect_reject(m.SetReportRate(10), RejectCode.NOT_LEASE_HOLDER, other)
    time.sleep(0.2)
    after = ctx.link.next_state(1.0)
    if after is None:
        raise CheckFailed("no state after the refused commands", "the stream goes on")
    return "JointControl, Reset, SetReportRate refused; " + assert_unmoved(
        before, snapshot(after), "the refused commands"
    )


@check(
    "lease",
    "acquire_and_release_refused",
    "LeaseAcquire while held is refused LEASE_HELD; LeaseRelease by a non-holder NOT_LEASE_HOLDER",
)
def acquire_and_release_refused(ctx: Context) -> str:
    with ctx.second_link("conformance-greedy") as other:
        ctx.expect_reject(m.LeaseAcquire("conformance-greedy"), RejectCode.LEASE_HELD, other)
        ctx.expect_reject(m.LeaseRelease(), RejectCode.NOT_LEASE_HOLDER, other)
    return "LEASE_HELD and NOT_LEASE_HOLDER"


@check(
    "lease",
    "take_over_is_announced",
    "LeaseTakeOver is acknowledged, the old holder is told (LeaseChanged) and refused after",
)
def take_over_is_announced(ctx: Context) -> str:
    with ctx.second_link("conformance-operator") as other:
        since = time.monotonic()
        ctx.expect_ack(m.LeaseTakeOver("conformance-operator"), other)
        ev = ctx.link.wait_event(
            lambda e: isinstance(e, m.LeaseChanged), EVENT_TIMEOUT_S, since=since
        )
        if ev is None:
            raise CheckFailed(
                "the old holder got no LeaseChanged", "LeaseChanged to the old holder"
            )
        changed = ev.message
        assert isinstance(changed, m.LeaseChanged)
        if changed.role is not LeaseRole.OTHER or changed.holder != "conformance-operator":
            raise CheckFailed(
                f"LeaseChanged role {changed.role.name}, holder {changed.holder!r}",
                "role OTHER, holder 'conformance-operator'",
            )
        ctx.expect_reject(m.Reset(), RejectCode.NOT_LEASE_HOLDER)
        since = time.monotonic()
        ctx.expect_ack(m.LeaseTakeOver(ctx.link.name))
        back = other.wait_event(
            lambda e: isinstance(e, m.LeaseChanged) and e.role is LeaseRole.OTHER,
            EVENT_TIMEOUT_S,
            since=since,
        )
        if back is None:
            raise CheckFailed("no LeaseChanged when the lease was taken back", "LeaseChanged")
    return "taken over, announced to the old holder (role OTHER), old holder refused, taken back"


@check(
    "lease",
    "holder_disconnect_frees_lease",
    "When the holder's connection closes its lease is freed",
)
def holder_disconnect_frees_lease(ctx: Context) -> str:
    with ctx.second_link("conformance-leaver") as other:
        ctx.expect_ack(m.LeaseTakeOver("conformance-leaver"), other)
    deadline = time.monotonic() + 1.0
    got: m.Message | None = None
    while time.monotonic() < deadline:
        got = ctx.reply(m.LeaseAcquire(ctx.link.name))
        if isinstance(got, m.Ack):
            return "the lease could be acquired after the holder disconnected"
        time.sleep(0.05)
    ctx.reply(m.LeaseTakeOver(ctx.link.name))
    raise CheckFailed(f"LeaseAcquire answered {describe(got)} for 1 s", "Ack once the holder left")


@check(
    "lease",
    "stop_from_watcher",
    "A watcher's Stop is acknowledged (an e-stop any client may send) or refused "
    "NOT_LEASE_HOLDER; never ignored",
)
def stop_from_watcher(ctx: Context) -> str:
    with ctx.second_link("conformance-estop") as other:
        seq = other.send(m.Stop())
        got = other.wait_reply(seq, ctx.reply_timeout_s)
    if isinstance(got, m.Ack):
        return "Ack: Stop works as an e-stop from any client"
    if isinstance(got, m.Reject) and got.code is RejectCode.NOT_LEASE_HOLDER:
        return "Reject NOT_LEASE_HOLDER: only the holder may stop"
    raise CheckFailed(describe(got), "Ack or Reject NOT_LEASE_HOLDER")
