"""The device's own output over the whole run: clean frames, consecutive sequence numbers."""

from __future__ import annotations

from host_sdk.conformance.registry import CheckFailed, Context, check


@check(
    "link",
    "device_output_clean",
    "Everything the device sent decoded: no bad CRCs, garbage, truncated frames or seq gaps",
)
def device_output_clean(ctx: Context) -> str:
    c = ctx.link.decoder.counters
    bad = {k: v for k, v in c.as_dict().items() if k != "frames_ok" and v}
    if ctx.link.malformed:
        bad["undecodable_payloads"] = len(ctx.link.malformed)
    if bad:
        detail = "\n".join(f"type {t:#04x}: {e}" for t, e in ctx.link.malformed[:5])
        raise CheckFailed(", ".join(f"{k} {v}" for k, v in bad.items()), "all zero", detail)
    return f"{c.frames_ok} frames, all valid, sequence numbers consecutive"
