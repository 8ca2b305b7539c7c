"""Figures of the simulator's cost and of its real time: ``sim_cpu_us_per_ms_3f``,
``realtime_missed_ticks_hil`` and ``sim_idle_cpu_pct`` (issue 12).

``sim_cpu_us_per_ms_3f`` — process CPU time per simulated millisecond of the 3F hand in virtual
time with a host connected (the state stream built and sent), after boot. Baseline: the aim of
40 µs. Extras: the per-part breakdown, from a second run whose periodic clock tasks are timed one
by one with the thread's CPU clock (``part_<task>_us``: the task's own callbacks, µs per simulated
ms, ``N`` standing for a slot or finger number, summed over them: ``trigger:trigger`` is every
board's 1 kHz sampling and control, which the hardware trigger's edge runs; ``main-spi-pico`` the
main board's SPI exchange with the palm board and the palm firmware it drives; ``main-report`` the
state stream; ``main-tick`` the main board's 1 kHz work; ``part_other_us``: everything else —
one-shot work such as the CAN medium's frame events (arbitration, the controllers' receive path,
interrupts and the drivers they wake), timers, the clock's own scheduling and the reading of
the thread clock itself), and ``pure_python_us``: the same figure on the pure-Python simulator,
in a process of its own.

``realtime_missed_ticks_hil`` — task ticks that started more than a whole period late during a
scripted 20 s HIL-like session against the emulator in its own process (``dorahand-sim``, as the
HIL plugin runs it): a client connected over TCP at 60 Hz, moves of every finger every 0.5 s,
state reads, a query each second, a hot swap (unplug, re-plug) over the control channel every
5 s. Baseline: the same session against the in-process real-time ``VirtualHand`` (what the HIL
plugin used before: the emulator shares the test process's interpreter). Extras: late ticks,
slipped time and the largest lateness of both.

``sim_idle_cpu_pct`` — CPU of a ``dorahand-sim`` process in real time with one idle client
(connected, said Hello, receiving the 60 Hz stream) over 6 s, in % of one core (from
``/proc/PID/stat``). Baseline: the same process with the former 0.2 ms busy-wait before each tick
(``--spin-us 200``). Extras: the p99 and max tick lateness of both (the aim: p99 < 0.5 ms).

All three are measured on whatever else runs on the machine; the bench prints the load average
beside them (``load_avg_1min`` in each extra).
"""

from __future__ import annotations

import os
import re
import socket
import statistics
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

from tools.benchkit import Measurement, figure, pure_python_value

CPU_SIM_S = 2.0
"""Simulated seconds timed for the CPU figure (after a 0.6 s boot)."""

HIL_SESSION_S = 20.0
IDLE_S = 6.0


def _load() -> float:
    return os.getloadavg()[0]


def _hand_with_host() -> tuple[Any, socket.socket]:
    from firmware_sim.assembly.hand import VirtualHand
    from protocol.host import encode_message, messages

    hand = VirtualHand.start({"variant": "3f"}, seed=1, pty=False)
    assert hand.tcp_server is not None
    sock = socket.create_connection(hand.tcp_server.address)
    sock.setblocking(False)
    sock.sendall(encode_message(messages.Hello(protocol_version=1, client_name="cpu"), 1))
    hand.advance(0.6)
    return hand, sock


def _drain(sock: socket.socket) -> None:
    try:
        while sock.recv(1 << 16):
            pass
    except BlockingIOError:
        pass


def _cpu_us_per_ms(sim_s: float = CPU_SIM_S) -> float:
    """CPU µs per simulated ms of the 3F hand with its stream (this process's build)."""
    hand, sock = _hand_with_host()
    try:
        steps = round(sim_s / 0.05)
        t0 = time.process_time()
        for _ in range(steps):
            hand.advance(0.05)
            _drain(sock)
        return (time.process_time() - t0) * 1e6 / (steps * 50)
    finally:
        sock.close()
        hand.stop()


def _part(name: str) -> str:
    return re.sub(r"\d+", "N", name)


def _breakdown(sim_s: float = CPU_SIM_S / 2) -> dict[str, float]:
    """µs per simulated ms of each kind of periodic task, and of everything else."""
    hand, sock = _hand_with_host()
    spent: dict[str, int] = defaultdict(int)

    def timed(fn: Callable[[], None], part: str) -> Callable[[], None]:
        clock = time.thread_time_ns  # CPU time: what other processes take is not counted

        def run() -> None:
            t = clock()
            fn()
            spent[part] += clock() - t

        return run

    try:
        for entry in list(hand.clock._heap):
            task = entry[3]
            if task.period_ns is not None:
                task.callback = timed(task.callback, _part(task.name))
        steps = round(sim_s / 0.05)
        c0 = time.thread_time_ns()
        for _ in range(steps):
            hand.advance(0.05)
            _drain(sock)
        total = time.thread_time_ns() - c0
    finally:
        sock.close()
        hand.stop()
    ms = steps * 50
    out = {f"part_{k}_us": v / 1e3 / ms for k, v in sorted(spent.items())}
    out["part_other_us"] = max(0, total - sum(spent.values())) / 1e3 / ms
    return out


@figure("sim_cpu_us_per_ms_3f", unit="CPU µs / sim ms", higher_is_better=False, aim="<= 40")
def sim_cpu_us_per_ms_3f() -> Measurement:
    """Process CPU time per simulated ms of the 3F hand with its state stream."""
    ours = statistics.median(_cpu_us_per_ms() for _ in range(3))
    extra = _breakdown()
    extra["pure_python_us"] = pure_python_value(__name__, f"_cpu_us_per_ms({CPU_SIM_S / 2})")
    extra["load_avg_1min"] = _load()
    return Measurement(value=ours, baseline=40.0, baseline_label="aim (issue 12)", extra=extra)


# --------------------------------------------------------------------------- real time


class _Client:
    """A raw host over TCP that keeps reading (the SDK is not needed to load the hand)."""

    def __init__(self, url: str) -> None:
        from protocol.host import FrameDecoder, encode_message, messages

        host, port = url.removeprefix("tcp://").rsplit(":", 1)
        self.sock = socket.create_connection((host, int(port)))
        self.sock.setblocking(False)
        self.decoder = FrameDecoder()
        self.seq = 0
        self.states = 0
        self.encode = encode_message
        self.send(messages.Hello(protocol_version=1, client_name="bench"))

    def send(self, msg: Any) -> None:
        self.seq = (self.seq + 1) & 0xFFFF
        self.sock.setblocking(True)
        self.sock.sendall(self.encode(msg, self.seq))
        self.sock.setblocking(False)

    def pump(self) -> None:
        try:
            while data := self.sock.recv(1 << 16):
                self.states += len(self.decoder.feed(data))
        except BlockingIOError:
            pass

    def close(self) -> None:
        self.sock.close()


def _session(url: str, faults: Any, operational: Callable[[], list[int]], seconds: float) -> None:
    """The scripted HIL-like session (see the module doc)."""
    from protocol.host import JointMode, messages

    client = _Client(url)
    try:
        start = time.monotonic()
        k = 0
        next_move = next_query = start
        next_swap = start + 2.0
        while (now := time.monotonic()) - start < seconds:
            client.pump()
            if now >= next_move:
                angle = 20.0 if k % 2 else -10.0
                targets = tuple(
                    messages.JointTarget(s, j, JointMode.POSITION, angle)
                    for s in (1, 2, 3)
                    for j in (0, 1)
                    if s in operational_cache
                )
                if targets:
                    client.send(messages.JointControl(targets=targets))
                k += 1
                next_move = now + 0.5
            if now >= next_query:
                client.send(messages.QueryMainVersion())
                operational_cache[:] = operational()
                next_query = now + 1.0
            if now >= next_swap:
                finger = faults.unplug(2)
                time.sleep(0.2)
                faults.plug(2, finger)
                next_swap = now + 5.0
            time.sleep(1 / 120)
    finally:
        client.close()


operational_cache: list[int] = [1, 2, 3]


def _remote_session(seconds: float = HIL_SESSION_S) -> dict[str, float]:
    from firmware_sim.sim_remote import RemoteHand

    with RemoteHand.spawn("3f", seed=1, pty=False) as hand:
        time.sleep(0.5)
        before = hand.timing(window=True)
        _session(hand.url, hand.faults, hand.operational_slots, seconds)
        after = hand.timing(window=True)
    return {
        "missed": after["missed_ticks"] - before["missed_ticks"],
        "late": after["late_ticks"] - before["late_ticks"],
        "slipped_ms": after["slipped_ms"] - before["slipped_ms"],
        "max_ms": after["window_max_ms"],
    }


def _inprocess_session(seconds: float = HIL_SESSION_S) -> dict[str, float]:
    from firmware_sim.assembly.hand import VirtualHand

    with VirtualHand.start("3f", realtime=True, seed=1, pty=False) as hand:
        time.sleep(0.5)
        stats: Any = getattr(hand.clock, "lateness")  # noqa: B009 - a real-time clock
        m0, l0, s0 = stats.missed_ticks, stats.late_ticks, stats.slipped_ns
        stats.take_window_max()
        _session(hand.url, hand.faults, hand.operational_slots, seconds)
        return {
            "missed": stats.missed_ticks - m0,
            "late": stats.late_ticks - l0,
            "slipped_ms": (stats.slipped_ns - s0) / 1e6,
            "max_ms": stats.take_window_max() * 1e3,
        }


@figure(
    "realtime_missed_ticks_hil", unit="task ticks", higher_is_better=False, aim="0 (20 s session)"
)
def realtime_missed_ticks_hil() -> Measurement:
    """Missed ticks of the process emulator during a 20 s HIL-like session."""
    ours = _remote_session()
    theirs = _inprocess_session()
    extra = {f"process_{k}": v for k, v in ours.items()}
    extra.update({f"inprocess_{k}": v for k, v in theirs.items()})
    extra["load_avg_1min"] = _load()
    return Measurement(
        value=ours["missed"],
        baseline=theirs["missed"],
        baseline_label="in-process VirtualHand (the plugin's former emulator)",
        extra=extra,
    )


def _proc_cpu_s(pid: int) -> float:
    with open(f"/proc/{pid}/stat", encoding="ascii") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _idle_cpu(spin_us: int | None, seconds: float = IDLE_S) -> dict[str, float]:
    from firmware_sim.sim_remote import RemoteHand

    extra = [] if spin_us is None else ["--spin-us", str(spin_us)]
    with RemoteHand.spawn("3f", seed=1, pty=False, extra_args=extra) as hand:
        client = _Client(hand.url)
        try:
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                client.pump()
                time.sleep(0.01)
            hand.timing(window=True)
            c0, t0 = _proc_cpu_s(hand.proc.pid), time.monotonic()
            end = t0 + seconds
            while time.monotonic() < end:
                client.pump()
                time.sleep(0.02)
            cpu = (_proc_cpu_s(hand.proc.pid) - c0) / (time.monotonic() - t0) * 100
            timing = hand.timing(window=True, percentiles=True)
        finally:
            client.close()
    return {"cpu_pct": cpu, "p99_ms": timing["p99_ms"], "max_ms": timing["window_max_ms"]}


@figure("sim_idle_cpu_pct", unit="% of a core", higher_is_better=False, aim="<= 15, p99 < 0.5 ms")
def sim_idle_cpu_pct() -> Measurement:
    """CPU of dorahand-sim in real time with one idle client."""
    ours = _idle_cpu(None)
    theirs = _idle_cpu(200)
    extra = {f"now_{k}": v for k, v in ours.items()}
    extra.update({f"spin200_{k}": v for k, v in theirs.items()})
    extra["load_avg_1min"] = _load()
    return Measurement(
        value=ours["cpu_pct"],
        baseline=theirs["cpu_pct"],
        baseline_label="0.2 ms busy-wait before each tick (before issue 12)",
        extra=extra,
    )
