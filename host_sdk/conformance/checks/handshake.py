"""Handshake: Hello is answered by a Welcome that describes the device; nothing streams before."""

from __future__ import annotations

import time

from host_sdk.conformance.registry import CheckFailed, Context, check, describe
from protocol.host import MAX_PAYLOAD, PROTOCOL_VERSION, LeaseRole, ProductType, RejectCode
from protocol.host import messages as m
from protocol.host.limits import REPORT_RATE_MAX_HZ, REPORT_RATE_MIN_HZ

QUIET_BEFORE_HELLO_S = 0.3
"""How long a fresh connection is watched for unsolicited states, s (18 periods at 60 Hz)."""


@check(
    "handshake",
    "hello_welcome",
    "Hello is answered by a Welcome: version, product, rate and slots within the protocol",
)
def hello_welcome(ctx: Context) -> str:
    w = ctx.welcome
    problems = []
    if w.protocol_version != PROTOCOL_VERSION:
        problems.append(f"protocol_version {w.protocol_version}")
    if w.product not in tuple(ProductType):
        problems.append(f"product {w.product}")
    if not REPORT_RATE_MIN_HZ <= w.report_rate_hz <= REPORT_RATE_MAX_HZ:
        problems.append(f"report_rate_hz {w.report_rate_hz}")
    if w.max_payload < MAX_PAYLOAD:
        problems.append(f"max_payload {w.max_payload} < {MAX_PAYLOAD}")
    if not w.main_version:
        problems.append("empty main_version")
    observed = (
        f"Welcome v{w.protocol_version}, {w.product.name}, main {w.main_version!r}, "
        f"{w.report_rate_hz} Hz, slots {','.join(map(str, ctx.present_slots)) or 'none'}, "
        f"lease {w.lease.name}"
    )
    if problems:
        raise CheckFailed(observed + ": " + "; ".join(problems), "fields within the protocol")
    return observed


@check(
    "handshake",
    "no_stream_before_hello",
    "A connection that has not said Hello gets no state stream and no events",
)
def no_stream_before_hello(ctx: Context) -> str:
    with ctx.second_link("conformance-quiet", hello=False) as other:
        time.sleep(QUIET_BEFORE_HELLO_S)
        n = len(other.states) + len(other.events)
        if n:
            raise CheckFailed(f"{n} frames before Hello", "none until Hello")
        w = other.hello(ctx.reply_timeout_s)
        if not isinstance(w, m.Welcome):
            raise CheckFailed(f"Hello answered by {describe(w)}", "Welcome")
        if w.lease is LeaseRole.HOLDER:
            raise CheckFailed("a watcher was told it holds the lease", "role OTHER")
        got = other.next_state(1.0)
        if got is None:
            raise CheckFailed("no state after Hello", "the state stream starts after Hello")
    return f"silent for {QUIET_BEFORE_HELLO_S:g} s; stream started after Hello"


@check(
    "handshake",
    "hello_other_version",
    "A Hello for another protocol version is refused with BAD_VERSION",
)
def hello_other_version(ctx: Context) -> str:
    with ctx.second_link("conformance-v2", hello=False) as other:
        rej = ctx.expect_reject(
            m.Hello(PROTOCOL_VERSION + 1, "conformance-v2"), RejectCode.BAD_VERSION, other
        )
    return f"Reject BAD_VERSION ({rej.reason!r})"


@check(
    "handshake",
    "welcome_matches_stream",
    "The Welcome's present_mask matches the first states",
)
def welcome_matches_stream(ctx: Context) -> str:
    state = ctx.link.latest_state(1.0)
    if state is None:
        raise CheckFailed("no state stream after Hello", "states at the report rate")
    if state.present_mask != ctx.welcome.present_mask:
        raise CheckFailed(
            f"state present_mask {state.present_mask:#04x}",
            f"the Welcome's {ctx.welcome.present_mask:#04x}",
        )
    return f"present_mask {state.present_mask:#04x} in both"
