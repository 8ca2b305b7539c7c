"""Queries: every query is answered by its reply, echoing what it asked about."""

from __future__ import annotations

import ipaddress

from host_sdk.conformance.registry import CheckFailed, CheckSkipped, Context, check
from protocol.host import RejectCode
from protocol.host import messages as m


def _slots(ctx: Context, *, palm: bool = True) -> tuple[int, ...]:
    slots = ctx.present_slots if palm else ctx.finger_slots
    if not slots:
        raise CheckSkipped("no board is present")
    return slots


@check("queries", "main_version", "QueryMainVersion is answered by MainVersion")
def main_version(ctx: Context) -> str:
    r = ctx.expect_reply(m.QueryMainVersion(), m.MainVersion)
    if r.version != ctx.welcome.main_version:
        raise CheckFailed(f"{r.version!r}", f"the Welcome's {ctx.welcome.main_version!r}")
    return f"main version {r.version!r}"


@check("queries", "product_type", "QueryProductType is answered by the Welcome's product")
def product_type(ctx: Context) -> str:
    r = ctx.expect_reply(m.QueryProductType(), m.ProductTypeReply)
    if r.product != ctx.welcome.product:
        raise CheckFailed(r.product.name, ctx.welcome.product.name)
    return r.product.name


@check("queries", "report_rate", "QueryReportRate is answered by ReportRate (≤ 60 Hz)")
def report_rate(ctx: Context) -> str:
    r = ctx.expect_reply(m.QueryReportRate(), m.ReportRate)
    if r.rate_hz != ctx.welcome.report_rate_hz:
        raise CheckFailed(f"{r.rate_hz} Hz", f"the Welcome's {ctx.welcome.report_rate_hz} Hz")
    return f"{r.rate_hz} Hz"


@check("queries", "network", "QueryNetwork is answered by NetworkSettings (a valid netmask)")
def network(ctx: Context) -> str:
    r = ctx.expect_reply(m.QueryNetwork(), m.NetworkSettings)
    ipaddress.IPv4Network(f"0.0.0.0/{r.netmask}")  # the decoder already checked contiguity
    ctx.notes["network"] = (r.ip, r.netmask, r.gateway)
    return f"{r.ip}/{r.netmask} via {r.gateway}"


@check("queries", "finger_versions", "QueryFingerVersion is answered for every present board")
def finger_versions(ctx: Context) -> str:
    out = []
    for slot in _slots(ctx):
        r = ctx.expect_reply(m.QueryFingerVersion(slot), m.FingerVersion)
        if r.slot != slot:
            raise CheckFailed(f"FingerVersion for slot {r.slot}", f"slot {slot}")
        out.append(f"{slot}:{r.version}")
    return "firmware " + ", ".join(out)


@check(
    "queries",
    "config_versions",
    "QueryFingerConfigVersion is answered for every present board",
)
def config_versions(ctx: Context) -> str:
    out = []
    for slot in _slots(ctx):
        r = ctx.expect_reply(m.QueryFingerConfigVersion(slot), m.FingerConfigVersion)
        if r.slot != slot:
            raise CheckFailed(f"FingerConfigVersion for slot {r.slot}", f"slot {slot}")
        out.append(f"{slot}:{r.version_name}/{r.state.name}")
    return "config " + ", ".join(out)


@check("queries", "rtkp_get", "RtkpGet is answered by RtkpReport for every present finger")
def rtkp_get(ctx: Context) -> str:
    counts = []
    for slot in _slots(ctx, palm=False):
        r = ctx.expect_reply(m.RtkpGet(slot), m.RtkpReport)
        if r.slot != slot:
            raise CheckFailed(f"RtkpReport for slot {r.slot}", f"slot {slot}")
        counts.append(f"{slot}:{len(r.params)}")
    return "parameters " + ", ".join(counts)


@check(
    "queries",
    "config_read",
    "ConfigRead page 0 is answered by ConfigPage; every page can be read",
)
def config_read(ctx: Context) -> str:
    slot = _slots(ctx, palm=False)[0]
    first = ctx.expect_reply(m.ConfigRead(slot, 0), m.ConfigPage)
    if (first.slot, first.page) != (slot, 0) or first.page_count < 1:
        raise CheckFailed(
            f"page {first.page}/{first.page_count} of slot {first.slot}", f"page 0 of slot {slot}"
        )
    total = len(first.params)
    ctx.notes["config_page0"] = (slot, first.params)
    for page in range(1, first.page_count):
        p = ctx.expect_reply(m.ConfigRead(slot, page), m.ConfigPage)
        if p.page != page:
            raise CheckFailed(f"page {p.page}", f"page {page}")
        total += len(p.params)
    past = ctx.reply(m.ConfigRead(slot, first.page_count))
    if not isinstance(past, m.Reject):
        raise CheckFailed(
            f"page {first.page_count} of {first.page_count} answered", "a Reject (OUT_OF_RANGE)"
        )
    return f"slot {slot}: {total} parameters on {first.page_count} page(s); page past end refused"


@check(
    "queries",
    "absent_slot",
    "Queries about an empty or unfitted slot are refused (UNKNOWN_JOINT or FINGER_ABSENT)",
)
def absent_slot(ctx: Context) -> str:
    slot = ctx.absent_slot()
    if slot is None:
        raise CheckSkipped("every slot 1…6 is present")
    rej = ctx.expect_reject(
        m.QueryFingerVersion(slot), (RejectCode.UNKNOWN_JOINT, RejectCode.FINGER_ABSENT)
    )
    return f"slot {slot}: Reject {rej.code.name}"
