"""Figures of the host link under load: ``hostlink_flood_hello_ms`` and ``fuzz_frames_per_s``.

``hostlink_flood_hello_ms`` — how long a new TCP client waits for its ``Welcome`` (connect, send
``Hello``, first ``Welcome`` decoded) while another connection floods the link at full speed with
mutated frames (:class:`hil_tests.flood.Flooder`, which reads and drops the replies so that it
stays connected), against ``dorahand-sim`` in its own process as a lab runs it. Value: the p99 of
:data:`HELLOS` hellos; baseline: the p99 on the quiet link, same process, same run. Aim (issue 13):
≤ 100 ms. Extras: p50s, the flood's rate and the emulator's resident memory before and after.

``fuzz_frames_per_s`` — a ``tools.fuzz`` campaign's rate (frames sent per wall second, sessions
checked after every burst) against ``dorahand-sim``; no rival: the value is reported (baseline:
none). Extras: rejects, sessions checked, memory.
"""

from __future__ import annotations

import socket
import time

import numpy as np

from hil_tests.flood import Flooder, SimProcess
from protocol.host import PROTOCOL_VERSION, FrameDecoder, decode_message, encode_message, messages
from tools.benchkit import Measurement, figure

HELLOS = 60
"""Hellos timed per condition (quiet, flooded)."""

WARMUP_S = 2.0
"""Flooding before the first timed hello (every buffer on the way filled), s."""

HELLO_LIMIT_S = 5.0
"""A hello not answered within this fails the figure, s."""

FUZZ_FRAMES = 20_000
"""Frames of the ``fuzz_frames_per_s`` campaign."""


def timed_hello(host: str, port: int, name: str = "bench") -> float:
    """Seconds from connecting to the ``Welcome`` of a fresh TCP client.

    :raises TimeoutError: no ``Welcome`` within :data:`HELLO_LIMIT_S`.
    """
    t0 = time.perf_counter()
    with socket.create_connection((host, port), timeout=HELLO_LIMIT_S) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.sendall(encode_message(messages.Hello(PROTOCOL_VERSION, name), 1))
        decoder = FrameDecoder()
        deadline = t0 + HELLO_LIMIT_S
        while time.perf_counter() < deadline:
            sock.settimeout(max(0.01, deadline - time.perf_counter()))
            data = sock.recv(4096)
            if not data:
                raise ConnectionError("the hand closed the connection during the hello")
            for frame in decoder.feed(data):
                if frame.type == messages.Welcome.TYPE:
                    decode_message(frame)
                    return time.perf_counter() - t0
    raise TimeoutError(f"no Welcome within {HELLO_LIMIT_S:g} s")


def _hellos(host: str, port: int, n: int) -> list[float]:
    out = []
    for i in range(n):
        out.append(timed_hello(host, port, f"bench-{i}"))
        time.sleep(0.02)
    return out


@figure("hostlink_flood_hello_ms", unit="ms", higher_is_better=False, aim="p99 <= 100 ms")
def hostlink_flood_hello_ms() -> Measurement:
    """p99 hello time of a new client while another connection floods; baseline: quiet link."""
    with SimProcess(["--seed", "1"]) as sim:
        time.sleep(1.0)  # fingers detected, powered, booted
        quiet = _hellos(sim.host, sim.port, HELLOS)
        rss_before = sim.rss_kib()
        with Flooder(sim.host, sim.port, seed=7) as flood:
            time.sleep(WARMUP_S)
            sent0, t0 = flood.bytes_sent, time.perf_counter()
            flooded = _hellos(sim.host, sim.port, HELLOS)
            rate = (flood.bytes_sent - sent0) / (time.perf_counter() - t0)
            connections = flood.connections
        rss_after = sim.rss_kib()
    q99, f99 = (float(np.percentile(x, 99)) * 1e3 for x in (quiet, flooded))
    return Measurement(
        value=f99,
        baseline=q99,
        baseline_label="p99 on a quiet link",
        extra={
            "flooded_p50_ms": float(np.percentile(flooded, 50)) * 1e3,
            "quiet_p50_ms": float(np.percentile(quiet, 50)) * 1e3,
            "flood_kB_per_s": rate / 1e3,
            "flood_connections": float(connections),
            "rss_before_MiB": rss_before / 1024,
            "rss_after_MiB": rss_after / 1024,
        },
    )


@figure("fuzz_frames_per_s", unit="frames/s", higher_is_better=True, aim="report")
def fuzz_frames_per_s() -> Measurement:
    """A tools.fuzz campaign's rate against dorahand-sim in its own process (reported)."""
    from tools.fuzz import run_campaign

    with SimProcess(["--seed", "2"]) as sim:
        time.sleep(1.0)
        result = run_campaign(sim.url, FUZZ_FRAMES, connections=2, seed=2, pid=sim.pid)
    if result.failures:
        raise RuntimeError(f"the fuzz campaign failed: {result.failures[:3]}")
    return Measurement(
        value=result.frames_per_s,
        extra={
            "frames": float(result.frames_sent),
            "rejects": float(result.rejects),
            "sessions_checked": float(result.sessions_checked),
            "late_rss_growth_KiB": float(result.late_growth_kib or 0),
        },
    )
