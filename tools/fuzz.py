"""A host-link fuzz campaign against any hand: ``python -m tools.fuzz --frames 1000000``.

Without ``--url`` it starts ``dorahand-sim`` in its own process (loopback, a free port, no pty) and
fuzzes that. The campaign is a series of *bursts*, each on a connection of its own, like a fuzzer
a user points at a shared hand: the connection says ``Hello`` (a valid session), sends a seeded
number of inputs (:data:`BURST_FRAMES`) from :class:`hil_tests.fuzz.FrameMutator` — the golden
vectors of ``protocol/vectors/host.json`` mutated (bit flips, cut, spliced and repeated frames,
length lies with fitting CRCs, foreign versions and types, random payloads with valid CRCs) mixed
with valid frames of a session — ends with a probe (``QueryReportRate``) whose answer says the hand
has worked through the burst, and closes. ``--connections N`` runs N such streams at once.

After every burst, a fresh SDK session must work: ``Hand.connect`` (hello answered within
:data:`CHECK_TIMEOUT_S`), a query, and a fresh state. A burst that breaks, a probe never answered,
or a check that fails is a *failure* (its message is kept). The progress bar shows frames sent, the
rate, rejects, sessions checked, failures and the target's resident memory (``/proc/PID``: the
emulator started here, or ``--pid`` of a local target). The exit status is 0 only with no failure
and, for the emulator started here, memory flat: it may grow at most :data:`LATE_GROWTH_LIMIT_KIB`
over the campaign's second half (the first half warms caches and fills bounded buffers).

A fuzz client's valid ``ConfigWrite`` with ``commit`` can change a finger's stored limits; the
campaign reports every finger whose stored configuration it changed (read at the start and at
the end; ``dorahand config diff`` shows the same against the factory defaults, and
``--reset-config`` restores the changed ones to their factory image).
"""

from __future__ import annotations

import argparse
import json
import logging
import random
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from hil_tests.flood import SimProcess, rss_kib
from hil_tests.fuzz import FrameMutator
from host_sdk.conformance.link import RawLink
from host_sdk.errors import DoraHandError
from host_sdk.hand import FingerConfig, Hand
from protocol.host import PROTOCOL_VERSION, encode_message, messages

log = logging.getLogger("tools.fuzz")

BURST_FRAMES = (200, 3000)
"""Inputs per burst, drawn uniformly (the range of the fuzzer issue 13 reports)."""

WRITE_FRAMES = 64
"""Inputs per write within a burst (each write blocks while the hand pushes back)."""

PROBE_TIMEOUT_S = 30.0
"""How long the probe at the end of a burst may wait behind the burst's own input, s: a burst of
3,000 frames is about 100 kB, 0.2 s of the main board's input budget on a quiet machine."""

CHECK_TIMEOUT_S = 5.0
"""Hello, query and fresh-state timeouts of the session checked after every burst, s."""

LATE_GROWTH_LIMIT_KIB = 8 * 1024
"""Resident memory the emulator may gain over the campaign's second half, KiB (flat memory: the
unbounded input path grew 15–45 MiB over a campaign)."""


@dataclass
class CampaignResult:
    """What a campaign did and saw."""

    url: str
    seed: int
    connections: int
    frames_sent: int = 0
    bytes_sent: int = 0
    bursts: int = 0
    rejects: int = 0
    sessions_checked: int = 0
    failures: list[str] = field(default_factory=list)
    duration_s: float = 0.0
    rss_kib: list[tuple[int, int]] = field(default_factory=list)
    """(frames sent, target RSS in KiB) after every check, when the target's pid is known."""
    changed_configs: dict[str, list[str]] = field(default_factory=dict)
    """Fingers whose stored configuration the campaign changed (vs. its start)."""
    target_alive: bool = True

    @property
    def frames_per_s(self) -> float:
        """Frames sent per wall second."""
        return self.frames_sent / self.duration_s if self.duration_s > 0 else 0.0

    @property
    def late_growth_kib(self) -> int | None:
        """RSS growth over the second half of the campaign (None without RSS samples)."""
        if len(self.rss_kib) < 2:
            return None
        half = self.frames_sent / 2
        mid = next((r for f, r in self.rss_kib if f >= half), self.rss_kib[-1][1])
        return self.rss_kib[-1][1] - mid

    @property
    def passed(self) -> bool:
        """No failure, the target still alive, and memory flat (where measured)."""
        growth = self.late_growth_kib
        return (
            not self.failures
            and self.target_alive
            and (growth is None or growth <= LATE_GROWTH_LIMIT_KIB)
        )

    def as_json(self) -> dict[str, Any]:
        """Every figure, for ``--json``."""
        out = asdict(self)
        out["failures"] = self.failures[:50]
        out["failure_count"] = len(self.failures)
        out["frames_per_s"] = self.frames_per_s
        out["late_growth_kib"] = self.late_growth_kib
        out["passed"] = self.passed
        return out


class Progress:
    """A progress line on stderr: tqdm's bar where tqdm is installed, else a plain one."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total = total
        self.enabled = enabled
        self._bar: Any = None
        self._last = 0.0
        self._t0 = time.monotonic()
        if enabled:
            try:
                from tqdm import tqdm
            except ImportError:
                pass
            else:
                self._bar = tqdm(total=total, unit="frame", unit_scale=True, file=sys.stderr)

    def update(self, done: int, status: str) -> None:
        """Show ``done`` of the total and a status text (at most 5 updates a second)."""
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < 0.2 and done < self.total:
            return
        self._last = now
        if self._bar is not None:
            self._bar.n = done
            self._bar.set_postfix_str(status, refresh=True)
            return
        frac = done / self.total if self.total else 1.0
        width = 30
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        rate = done / max(now - self._t0, 1e-9)
        sys.stderr.write(f"\r[{bar}] {frac:6.1%} {done}/{self.total} {rate:,.0f}/s {status}  ")
        sys.stderr.flush()

    def close(self) -> None:
        """End the line."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        else:
            sys.stderr.write("\n")


def _burst(url: str, mutator: FrameMutator, n: int, name: str) -> tuple[int, int, int]:
    """One burst of ``n`` inputs on a fresh connection; returns (frames, bytes, rejects).

    :raises RuntimeError: the link broke or the closing probe was never answered.
    """
    frames = sent = 0
    with RawLink.open(url, name=name, timeout=CHECK_TIMEOUT_S) as link:
        link.send_raw(encode_message(messages.Hello(PROTOCOL_VERSION, name), link.next_seq()))
        while frames < n:
            k = min(WRITE_FRAMES, n - frames)
            chunk = b"".join(mutator.next()[1] for _ in range(k))
            link.send_raw(chunk)
            frames += k
            sent += len(chunk)
            if link.lost is not None:
                raise RuntimeError(f"{name}: the hand dropped the connection: {link.lost}")
        # A cut frame or a length lie may swallow what follows it: probes until one gets through.
        deadline = time.monotonic() + PROBE_TIMEOUT_S
        while True:
            seq = link.send(messages.QueryReportRate())
            got = link.wait_reply(seq, 1.0, ref_type=messages.QueryReportRate.TYPE)
            if got is not None:
                break
            if link.lost is not None or time.monotonic() > deadline:
                raise RuntimeError(
                    f"{name}: no answer to the probe after {n} inputs within "
                    f"{PROBE_TIMEOUT_S:g} s ({link.lost or 'connection open'})"
                )
        return frames, sent, link.received["Reject"]


def check_session(url: str) -> None:
    """A fresh SDK session works: hello, a query, a fresh state (each within CHECK_TIMEOUT_S).

    :raises DoraHandError, TimeoutError: it does not.
    """
    with Hand.connect(
        url,
        timeout=CHECK_TIMEOUT_S,
        command_timeout=CHECK_TIMEOUT_S,
        control="watch",
        client_name="fuzz-check",
        watchdog_timeout_s=None,
    ) as hand:
        hand.report_rate()
        last = hand.last_state
        hand.wait_for(
            lambda s: last is None or s.seq != last.seq,
            timeout=CHECK_TIMEOUT_S,
            what="a fresh state",
        )


def stored_configs(url: str) -> dict[str, FingerConfig]:
    """Every finger's stored configuration (read through a watching session)."""
    with Hand.connect(url, timeout=CHECK_TIMEOUT_S, control="watch") as hand:
        hand.wait_until_ready(CHECK_TIMEOUT_S)
        return {f: hand.config_read(f) for f in hand.fingers_present if f != "palm"}


def config_changes(
    url: str, before: dict[str, FingerConfig], *, reset: bool = False
) -> dict[str, list[str]]:
    """Fingers whose stored configuration differs from ``before`` (the campaign's start); with
    ``reset``, those are restored to the board's factory image (``Hand.config_reset``)."""
    after = stored_configs(url)
    out = {
        finger: [
            f"{d.name}: {d.value:g} (was {d.factory:g})" for d in cfg.diff(before[finger].values)
        ]
        for finger, cfg in after.items()
        if finger in before and cfg.diff(against=before[finger].values)
    }
    if reset and out:
        with Hand.connect(url, timeout=CHECK_TIMEOUT_S, control="take_over") as hand:
            for finger in out:
                hand.config_reset(finger)
    return out


def run_campaign(
    url: str,
    frames: int,
    *,
    connections: int = 1,
    seed: int = 0,
    pid: int | None = None,
    progress: bool = False,
    reset_config: bool = False,
    on_burst: Callable[[CampaignResult], None] | None = None,
) -> CampaignResult:
    """Fuzz ``url`` with ``frames`` inputs over ``connections`` streams of bursts."""
    result = CampaignResult(url=url, seed=seed, connections=connections)
    lock = threading.Lock()
    bar = Progress(frames, progress)
    t0 = time.monotonic()
    if pid is not None:
        result.rss_kib.append((0, rss_kib(pid)))
    configs_before = stored_configs(url)
    claimed = [0]

    def status() -> str:
        rss = f" rss {result.rss_kib[-1][1] / 1024:.1f} MiB" if result.rss_kib else ""
        return (
            f"rejects {result.rejects} checked {result.sessions_checked} "
            f"failures {len(result.failures)}{rss}"
        )

    def worker(index: int) -> None:
        rng = random.Random(seed * 1000 + index)
        mutator = FrameMutator(seed * 1000 + index)
        while True:
            with lock:
                left = frames - claimed[0]
                if left <= 0:
                    return
                n = min(left, rng.randint(*BURST_FRAMES))
                claimed[0] += n  # so that the streams share the total
                name = f"fuzz-{index}-{claimed[0]}"
            try:
                _, sent, rejects = _burst(url, mutator, n, name)
            except (DoraHandError, OSError, RuntimeError) as exc:
                with lock:
                    result.failures.append(f"burst {name}: {exc}")
                sent = rejects = 0
            try:
                check_session(url)
                fail = None
            except (DoraHandError, OSError, TimeoutError) as exc:
                fail = f"session check after {name}: {type(exc).__name__}: {exc}"
            with lock:
                result.bursts += 1
                result.frames_sent += n
                result.bytes_sent += sent
                result.rejects += rejects
                result.sessions_checked += 1
                if fail is not None:
                    result.failures.append(fail)
                    log.warning("%s", fail)
                if pid is not None:
                    try:
                        result.rss_kib.append((result.frames_sent, rss_kib(pid)))
                    except OSError:
                        result.target_alive = False
                        result.failures.append("the target process is gone")
                        return
                bar.update(result.frames_sent, status())
                if on_burst is not None:
                    on_burst(result)

    threads = [
        threading.Thread(target=worker, args=(i,), name=f"fuzz-{i}", daemon=True)
        for i in range(connections)
    ]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    bar.update(result.frames_sent, status())
    bar.close()
    result.duration_s = time.monotonic() - t0
    try:
        result.changed_configs = config_changes(url, configs_before, reset=reset_config)
    except (DoraHandError, OSError) as exc:
        result.failures.append(f"final config check: {exc}")
    return result


def report(result: CampaignResult) -> str:
    """The campaign's summary, for a person."""
    lines = [
        f"target: {result.url} (seed {result.seed}, {result.connections} connection(s))",
        f"frames sent: {result.frames_sent} ({result.bytes_sent / 1e6:.1f} MB) in "
        f"{result.bursts} bursts, {result.duration_s:.1f} s ({result.frames_per_s:,.0f} frames/s)",
        f"rejects received: {result.rejects}",
        f"sessions checked: {result.sessions_checked}",
        f"failures: {len(result.failures)}",
    ]
    lines += [f"  {f}" for f in result.failures[:20]]
    if result.rss_kib:
        rss = [r for _, r in result.rss_kib]
        lines.append(
            f"target memory (RSS): start {rss[0] / 1024:.1f} MiB, peak {max(rss) / 1024:.1f} MiB, "
            f"end {rss[-1] / 1024:.1f} MiB; second half +{result.late_growth_kib} KiB "
            f"(limit {LATE_GROWTH_LIMIT_KIB} KiB)"
        )
    else:
        lines.append("target memory: not measured (give --pid of a local target)")
    if result.changed_configs:
        lines.append(
            "stored configs changed by the fuzz (its valid ConfigWrites with commit; "
            "`dorahand config diff FINGER` shows them, `dorahand config reset FINGER` or "
            "--reset-config restores the factory image):"
        )
        for finger, diff in result.changed_configs.items():
            lines.append(f"  {finger}: {len(diff)} value(s), e.g. {diff[0]}")
    else:
        lines.append("stored configs: unchanged by the fuzz")
    lines.append("PASSED" if result.passed else "FAILED")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="python -m tools.fuzz", description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=100_000, help="inputs in all (default 100000)")
    p.add_argument("--connections", type=int, default=1, help="bursts at once (default 1)")
    p.add_argument("--url", help="the hand (default: start dorahand-sim for the campaign)")
    p.add_argument("--seed", type=int, default=0, help="the campaign's seed (default 0)")
    p.add_argument("--pid", type=int, help="pid of a local target, for its memory")
    p.add_argument("--reset-config", action="store_true", help="reset changed stored configs")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--sim-log", help="with no --url: write dorahand-sim's log here")
    p.add_argument("-v", "--verbose", action="store_true")
    args = p.parse_args(argv)
    if args.frames <= 0 or args.connections <= 0:
        p.error("--frames and --connections must be positive")
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    sim: SimProcess | None = None
    if args.url is None:
        log_path = args.sim_log or str(Path(tempfile.gettempdir()) / "dorahand-fuzz-sim.log")
        sim = SimProcess(["--seed", str(args.seed)], log_path=log_path).start()
        time.sleep(1.0)  # fingers detected, powered, booted
        url, pid = sim.url, sim.pid
    else:
        url, pid = args.url, args.pid
    try:
        result = run_campaign(
            url,
            args.frames,
            connections=args.connections,
            seed=args.seed,
            pid=pid,
            progress=not args.no_progress and not args.json,
            reset_config=args.reset_config,
        )
        if sim is not None:
            result.target_alive = sim.alive()
    finally:
        if sim is not None:
            sim.stop()
    print(json.dumps(result.as_json(), indent=2) if args.json else report(result))
    return 0 if result.passed else 1


if __name__ == "__main__":
    sys.exit(main())
