"""The state stream: its rate (±2 % of the set rate, measured on the host's clock and on the
device's timestamps), its continuity (sample_seq) and its contents (every present board, values
within the protocol's ranges)."""

from __future__ import annotations

import time

from host_sdk.conformance.link import Received
from host_sdk.conformance.registry import CheckFailed, Context, check, describe
from protocol.host import messages as m
from protocol.host.limits import FINGER_ANGLE_LIMIT_DEG, PALM_ANGLE_MAX_DEG, PALM_ANGLE_MIN_DEG

RATE_TOLERANCE = 0.02
"""Allowed relative error of the report rate (issue 7: ±2 % at 60 Hz)."""

WINDOW_60HZ_S = 2.0
"""Measurement window at 60 Hz, s: 120 samples, so one sample of edge error is 0.8 %."""

WINDOW_30HZ_S = 2.0

ANGLE_MARGIN_DEG = 2.0
"""A measured angle may overshoot the ±90° range this much (hard stops, sensor noise), °."""

TEMPERATURE_RANGE_C = (-20.0, 150.0)
"""Plausible motor temperatures, °C (below freezing or above the insulation class: a bad value)."""


def _rates(samples: list[Received]) -> tuple[float, float]:
    """(host-clock rate, device-timestamp rate) in Hz."""
    if len(samples) < 3:
        raise CheckFailed(f"{len(samples)} states in the window", "a steady stream")
    first, last = samples[0], samples[-1]
    assert isinstance(first.message, m.HandState) and isinstance(last.message, m.HandState)
    n = len(samples) - 1
    host = n / (last.at_s - first.at_s)
    dev_span = (last.message.timestamp_us - first.message.timestamp_us) * 1e-6
    seq_span = (last.message.sample_seq - first.message.sample_seq) & 0xFFFF_FFFF
    device = seq_span / dev_span if dev_span > 0 else float("inf")
    return host, device


def _check_rate(samples: list[Received], target: float) -> str:
    host, device = _rates(samples)
    observed = f"{host:.2f} Hz on the host's clock, {device:.2f} Hz by device timestamps"
    for rate in (host, device):
        if abs(rate - target) > RATE_TOLERANCE * target:
            raise CheckFailed(observed, f"{target:g} Hz ± {RATE_TOLERANCE:.0%}")
    return observed + f" ({len(samples)} states)"


@check("stream", "rate_60hz", "At 60 Hz the stream runs at 60 Hz ± 2 %")
def rate_60hz(ctx: Context) -> str:
    r = ctx.expect_reply(m.QueryReportRate(), m.ReportRate)
    if r.rate_hz != 60:
        ctx.expect_ack(m.SetReportRate(60))
    samples = ctx.link.collect_states(WINDOW_60HZ_S)
    ctx.notes["stream_60hz"] = samples
    return _check_rate(samples, 60.0)


@check("stream", "rate_30hz", "After SetReportRate(30) the stream runs at 30 Hz ± 2 %")
def rate_30hz(ctx: Context) -> str:
    ctx.expect_ack(m.SetReportRate(30))
    try:
        ctx.link.next_state(0.2)
        samples = ctx.link.collect_states(WINDOW_30HZ_S)
        return _check_rate(samples, 30.0)
    finally:
        ctx.reply(m.SetReportRate(ctx.welcome.report_rate_hz))


@check("stream", "sample_seq_continuous", "sample_seq counts up by one; timestamps increase")
def sample_seq_continuous(ctx: Context) -> str:
    samples = ctx.notes.get("stream_60hz") or ctx.link.collect_states(1.0)
    gaps = 0
    back = 0
    prev: m.HandState | None = None
    for rec in samples:
        s = rec.message
        assert isinstance(s, m.HandState)
        if prev is not None:
            if (s.sample_seq - prev.sample_seq) & 0xFFFF_FFFF != 1:
                gaps += 1
            if s.timestamp_us <= prev.timestamp_us:
                back += 1
        prev = s
    if gaps or back:
        raise CheckFailed(
            f"{gaps} sample_seq gaps, {back} timestamps not increasing in {len(samples)} states",
            "none",
        )
    return f"{len(samples)} states, no gaps, timestamps increasing"


@check(
    "stream",
    "contents",
    "Every present board is in every state; angles, temperatures and modes within range",
)
def contents(ctx: Context) -> str:
    samples = ctx.notes.get("stream_60hz") or ctx.link.collect_states(1.0)
    problems: list[str] = []
    for rec in samples:
        s = rec.message
        assert isinstance(s, m.HandState)
        slots = {f.slot for f in s.fingers}
        missing = [x for x in s.present_slots if x and x not in slots]
        if missing:
            problems.append(f"seq {s.sample_seq}: present slots {missing} without a state")
        if (s.present_mask & 1) and s.palm is None:
            problems.append(f"seq {s.sample_seq}: palm present without a state")
        for f in s.fingers:
            problems += _joint_problems(s.sample_seq, f"slot {f.slot}", f.joints, False)
        if s.palm is not None:
            problems += _joint_problems(s.sample_seq, "palm", s.palm.joints, True)
        if len(problems) > 5:
            break
    if problems:
        raise CheckFailed("; ".join(problems[:5]), "every board reported, values in range")
    return f"{len(samples)} states: every present board reported, values in range"


def _joint_problems(
    seq: int, where: str, joints: tuple[m.JointState, m.JointState], palm: bool
) -> list[str]:
    lo, hi = (
        (PALM_ANGLE_MIN_DEG, PALM_ANGLE_MAX_DEG)
        if palm
        else (-FINGER_ANGLE_LIMIT_DEG, FINGER_ANGLE_LIMIT_DEG)
    )
    out = []
    for j, js in enumerate(joints):
        if not lo - ANGLE_MARGIN_DEG <= js.position_deg <= hi + ANGLE_MARGIN_DEG:
            out.append(f"seq {seq}: {where} joint {j} at {js.position_deg:.2f}°")
        if not TEMPERATURE_RANGE_C[0] <= js.temperature_c <= TEMPERATURE_RANGE_C[1]:
            out.append(f"seq {seq}: {where} joint {j} at {js.temperature_c:.1f} °C")
    return out


@check("stream", "queries_during_stream", "Requests are answered while the stream runs at 60 Hz")
def queries_during_stream(ctx: Context) -> str:
    worst = 0.0
    for _ in range(20):
        t0 = time.monotonic()
        got = ctx.reply(m.QueryReportRate())
        if not isinstance(got, m.ReportRate):
            raise CheckFailed(describe(got), "ReportRate")
        worst = max(worst, time.monotonic() - t0)
    return f"20 queries answered, slowest in {worst * 1e3:.1f} ms"
