"""Benchmark figures of DoraHand Studio, measured in a real headless Chromium.

One run serves both figures (it is measured once and cached): ``dorahand-sim`` in its own process
streams at 60 Hz over TCP; the studio (in this process) fans every state out to a page open in
headless Chromium (:mod:`host_sdk.studio.browser`) on its Live tab, plotting, for
:func:`run_seconds` s.

- ``studio_stream_latency_ms``: p99 of the time from the SDK receiving a state to the page's
  ``onmessage`` for it (both read the same wall clock: the state carries the SDK's receipt time,
  the page takes ``Date.now()``). The baseline is the aim itself (30 ms), so the ratio says how
  far under it the studio stays; ``extra`` has p50 and max, and the same p99 seen at the same
  time by a plain Python websocket client of the studio (``server_only_p99_ms``: the server's
  share, without the browser; on a loaded machine both show its scheduling).
- ``studio_samples_dropped``: states the studio received that never reached the page (gaps in
  the hub's running index as the page sees them). Baseline: none (the aim is 0). ``extra``: how
  many states the page got, states lost before the studio (gaps in the hand's sequence), and the
  measured rate.

The issue asks for 60 s: the default run is :data:`DEFAULT_SECONDS` to keep ``python -m
tools.bench`` short; set ``DORAHAND_STUDIO_BENCH_S=60`` for the full minute.
"""

from __future__ import annotations

import functools
import math
import os
import threading
import time
from typing import Any

from tools.benchkit import Measurement, figure

DEFAULT_SECONDS = 15.0
"""How long the page watches by default, s (900 states at 60 Hz)."""

SECONDS_ENV = "DORAHAND_STUDIO_BENCH_S"
"""Environment variable for the run's length, s (60 for the issue's full minute)."""

LATENCY_AIM_MS = 30.0
"""The aim for the stream's p99 latency, ms (issue #16)."""

RATE_HZ = 60
"""The hand's report rate during the run, Hz (hand-spec §5's maximum)."""


def run_seconds() -> float:
    """The run's length: ``$DORAHAND_STUDIO_BENCH_S`` or :data:`DEFAULT_SECONDS`."""
    raw = os.environ.get(SECONDS_ENV)
    if not raw:
        return DEFAULT_SECONDS
    value = float(raw)
    if not 1.0 <= value <= 3600.0:
        raise ValueError(f"${SECONDS_ENV} must be 1…3600 s, got {raw!r}")
    return value


def _p(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))] if s else math.nan


def _plain_client(port: int, seconds: float, out: list[float]) -> None:
    """Latency of every state as a bare websocket client (no browser) sees it, ms."""
    import asyncio
    import json

    import websockets

    async def run() -> None:
        async with websockets.connect(f"ws://127.0.0.1:{port}/ws") as ws:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                msg = json.loads(await ws.recv())
                if msg.get("type") == "state":
                    out.append(time.time() * 1000.0 - msg["rx"])

    asyncio.run(run())


@functools.lru_cache(maxsize=1)
def _browser_run() -> dict[str, Any]:
    """Stream to a headless page for :func:`run_seconds`; what the page counted."""
    from host_sdk.studio.browser import browser_unavailable, headless
    from host_sdk.studio.server import StudioServer
    from tools.demo import start_emulator, stop_emulator

    why = browser_unavailable()
    if why is not None:
        raise RuntimeError(f"the studio figures need a headless browser: {why}")
    seconds = run_seconds()
    proc, url = start_emulator(["--no-pty", "--report-rate", str(RATE_HZ)], echo=False)
    try:
        with StudioServer.connect(url, port=0) as server, headless() as browser:
            page = browser.new_page()
            page.goto(server.url)
            page.wait_for_function("window.studio.page && window.studio.stats.received > 30")
            page.evaluate(
                "() => { const s = window.studio.stats; s.received = 0; s.gapsN = 0;"
                " s.gapsSeq = 0; s.latencies = []; }"
            )
            sdk_missed0 = server.hand.stats["states_missed"]
            plain: list[float] = []
            client = threading.Thread(
                target=_plain_client, args=(server.port, seconds, plain), daemon=True
            )
            t0 = time.monotonic()
            client.start()
            time.sleep(seconds)
            client.join(10.0)
            stats = page.evaluate("() => window.studio.stats")
            elapsed = time.monotonic() - t0
            sdk_missed = server.hand.stats["states_missed"] - sdk_missed0
            errors = page.evaluate("() => document.querySelector('#conn').dataset.state")
    finally:
        stop_emulator(proc)
    latencies = [float(x) for x in stats["latencies"]]
    return {
        "seconds": elapsed,
        "received": float(stats["received"]),
        "dropped": float(stats["gapsN"]),
        "lost_before_studio": float(stats["gapsSeq"]),
        "sdk_states_missed": float(sdk_missed),
        "p50": _p(latencies, 0.50),
        "p99": _p(latencies, 0.99),
        "max": max(latencies) if latencies else math.nan,
        "plain_p99": _p(plain, 0.99),
        "connected": 1.0 if errors == "up" else 0.0,
    }


@figure(
    "studio_stream_latency_ms",
    unit="ms",
    higher_is_better=False,
    aim=f"p99 < {LATENCY_AIM_MS:g} ms from the SDK to the page at 60 Hz",
)
def studio_stream_latency_ms() -> Measurement:
    """p99 latency of the studio's stream, hand state (SDK receipt) to the page's handler."""
    r = _browser_run()
    return Measurement(
        value=r["p99"],
        baseline=LATENCY_AIM_MS,
        baseline_label="the aim",
        extra={
            "p50_ms": r["p50"],
            "max_ms": r["max"],
            "server_only_p99_ms": r["plain_p99"],
            "seconds": r["seconds"],
        },
    )


@figure(
    "studio_samples_dropped",
    unit="states",
    higher_is_better=False,
    aim="0 states dropped between the studio and the page at 60 Hz",
)
def studio_samples_dropped() -> Measurement:
    """States the studio received that did not reach the page (default 15 s; 60 s by env)."""
    r = _browser_run()
    return Measurement(
        value=r["dropped"],
        extra={
            "states_received_by_page": r["received"],
            "lost_before_the_studio": r["lost_before_studio"],
            "page_rate_hz": r["received"] / r["seconds"] if r["seconds"] else math.nan,
            "seconds": r["seconds"],
        },
    )
