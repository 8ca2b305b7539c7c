"""A flooding client never starves another (issue 13), against ``dorahand-sim`` in its own process.

One TCP connection sends mutated frames at full speed for the whole test (and reads, so it stays
connected); meanwhile a fresh SDK session, round after round, must get its hello answered, a query
and a fresh state read, and a command acknowledged, each within its timeout, every time; and the
emulator's resident memory must stay flat over the flood. The emulator runs in a process of its
own (as a lab shares a virtual hand) so that its memory is its own and the flood does not share
this process's interpreter.
"""

from __future__ import annotations

import contextlib
import socket
import statistics
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_sim.hostlink.tcp_server import MAX_CLIENTS
from hil_tests.flood import Flooder, SimProcess
from hil_tests.helpers import next_states
from host_sdk.errors import CommandRejected
from host_sdk.hand import Hand

pytestmark = pytest.mark.emulator

HELLO_TIMEOUT_S = 1.0
"""A new client is answered within 1 s whatever other connections send (issue 13)."""

COMMAND_TIMEOUT_S = 1.0
"""A query or command answered within this (the SDK's own default is 2 s)."""

STATE_TIMEOUT_S = 1.0
"""A fresh state (60 Hz stream) within this."""

ROUNDS = 12
WARMUP_S = 3.0
"""Flooding before the first round, s: every buffer on the way full, caches warm."""

RSS_GROWTH_LIMIT_KIB = 4096
"""Resident memory the emulator may gain between the middle and the end of the rounds (a bounded
input path gains nothing; the unbounded one grew about 0.6 MiB/s here)."""


@pytest.fixture(scope="module")
def sim_process(tmp_path_factory: pytest.TempPathFactory) -> Iterator[SimProcess]:
    log_path = Path(tmp_path_factory.mktemp("flood")) / "dorahand-sim.log"
    with SimProcess(["--seed", "3"], log_path=str(log_path)) as sim:
        time.sleep(1.0)  # fingers detected, powered, booted
        yield sim


def test_a_session_is_served_while_another_connection_floods(
    sim_process: SimProcess, hil_metric
) -> None:
    sim = sim_process
    with Flooder(sim.host, sim.port, seed=11) as flood:
        time.sleep(WARMUP_S)
        sent_before = flood.bytes_sent
        hellos, rss = [], []
        for i in range(ROUNDS):
            t0 = time.perf_counter()
            with Hand.connect(
                sim.url,
                timeout=HELLO_TIMEOUT_S,
                command_timeout=COMMAND_TIMEOUT_S,
                control="watch",  # the flood's valid frames take the lease now and then
                client_name=f"flood-round-{i}",
                watchdog_timeout_s=None,
            ) as hand:
                hellos.append(time.perf_counter() - t0)
                assert hand.report_rate() > 0  # a query round trip
                (fresh,) = next_states(hand, 1, timeout=STATE_TIMEOUT_S)
                assert fresh.fingers_present
                hand.stop()  # a command (Stop is taken from anyone), acknowledged in time
            rss.append(sim.rss_kib())
        sent = flood.bytes_sent - sent_before
        assert flood.connections == 1, "the flooder was disconnected"
    assert sim.alive()
    assert sent > 64 * 1024, f"the flood got only {sent} bytes through: was it flooding?"
    growth = rss[-1] - rss[len(rss) // 2]
    hil_metric("hello under flood, max", max(hellos) * 1e3, "ms", limit=f"< {HELLO_TIMEOUT_S} s")
    hil_metric("hello under flood, median", statistics.median(hellos) * 1e3, "ms")
    hil_metric("flood bytes through", sent, "B")
    hil_metric("emulator RSS growth, 2nd half", growth, "KiB", limit=f"<= {RSS_GROWTH_LIMIT_KIB}")
    assert growth <= RSS_GROWTH_LIMIT_KIB, f"RSS grew {growth} KiB: {rss}"


def _connect_or_refusal(url: str) -> Hand | CommandRejected:
    """A watching session, or the hand's refusal (which must come within the hello timeout)."""
    try:
        return Hand.connect(url, timeout=HELLO_TIMEOUT_S, control="watch", watchdog_timeout_s=None)
    except CommandRejected as exc:
        assert f"at most {MAX_CLIENTS} clients" in exc.reason, exc.reason
        return exc


def test_closed_bursts_free_their_slots_and_a_full_hand_says_why(sim_process: SimProcess) -> None:
    """Clients that connect, dump a burst and close (the issue's fuzzer) do not keep the hand
    from serving others; with MAX_CLIENTS live clients, a new one is refused with the reason."""
    sim = sim_process
    burst = Flooder(sim.host, sim.port, seed=12, frames=3000).blob
    for _ in range(40):
        with socket.create_connection((sim.host, sim.port)) as s:
            s.settimeout(2.0)
            with contextlib.suppress(OSError):  # refused (with a reason) while slots are full
                s.sendall(burst)
    # answered (served or refused with the reason) at once, and served within a few seconds
    deadline = time.monotonic() + 5.0
    while True:
        got = _connect_or_refusal(sim.url)
        if isinstance(got, Hand):
            with got:
                assert got.report_rate() > 0
            break
        assert time.monotonic() < deadline, "closed bursts still hold every slot after 5 s"
        time.sleep(0.2)
    # MAX_CLIENTS live clients: the next is told why it is refused, not reset
    held = [
        Hand.connect(sim.url, timeout=5.0, control="watch", watchdog_timeout_s=None)
        for _ in range(MAX_CLIENTS)
    ]
    try:
        t0 = time.perf_counter()
        with pytest.raises(CommandRejected, match=f"at most {MAX_CLIENTS} clients"):
            Hand.connect(sim.url, timeout=HELLO_TIMEOUT_S, control="watch")
        assert time.perf_counter() - t0 < HELLO_TIMEOUT_S + 0.5
    finally:
        for h in held:
            h.close()
    time.sleep(0.3)
    with Hand.connect(sim.url, timeout=HELLO_TIMEOUT_S, control="watch") as hand:
        assert hand.report_rate() > 0
