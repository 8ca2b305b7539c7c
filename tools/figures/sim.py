"""Figures of the whole virtual hand: ``sim_rtf_3f`` and ``host_rtt_ms``.

``sim_rtf_3f`` — simulated seconds per wall second (median of three runs) of the complete
3-finger hand in virtual time (main board, pico, three finger boards with their plants, the CAN
medium, the SPI link), with a host connected over TCP so that the 60 Hz state stream is built,
encoded and sent. Baseline: the aim of 10 (issue 5). Extras: the same hand with no host (no
stream) and the hand with its fingers unplugged (main board + pico only), to show where the time
goes, and ``pure_python_rtf``: the whole hand with its stream on the pure-Python simulator, in a
process of its own (the value is the build that runs: compiled by mypyc where ``make setup`` built
it; :mod:`dorahand_native`).

``host_rtt_ms`` — latency of command → first state that reflects it, on a real-time hand, over
TCP and over the pty, with the emulator in its own process (``dorahand-sim``, as a user runs it)
and a raw protocol client in this one. The client does what a 60 Hz control loop does: it waits
for a state, then sends a JointControl that switches slot 1's joint 1 between position (hold 0°) and
velocity (0 °/s), and times the arrival of the first state showing the new mode. The figure is
the part of that time beyond the wait for the next report: ``rtt − (t_prev + P − t_send)``, with
``t_prev`` the arrival of the state the command followed and ``P`` the report period (a command
that makes the next report costs only that report's delivery; one that misses it costs a whole
period). Value: the p99 of that excess over TCP; baseline: the aim of 5 ms. Extras: p50/p99 of the
excess and of the raw round trip on both transports.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import termios
import time
import tty

import numpy as np

from tools.benchkit import Measurement, figure, pure_python_value

RTF_SIM_S = 3.0
RTF_ROUNDS = 3
"""The figure is the median of this many runs (a run on this shared machine can lose a third)."""
RTT_SAMPLES = 300
"""Round trips per transport: enough that the p99 is not simply the single worst sample."""


def _rtf(config: dict[str, object], *, with_host: bool, sim_s: float) -> float:
    from firmware_sim.assembly.hand import VirtualHand
    from protocol.host import FrameDecoder, encode_message, messages

    with VirtualHand.start(config, seed=1, pty=False) as hand:
        sock = None
        decoder = FrameDecoder()
        if with_host:
            assert hand.tcp_server is not None
            sock = socket.create_connection(hand.tcp_server.address)
            sock.setblocking(False)
            sock.sendall(encode_message(messages.Hello(protocol_version=1, client_name="rtf"), 1))
        hand.advance(0.6)  # fingers detected, powered, booted
        t0 = time.perf_counter()
        step = 0.05
        steps = round(sim_s / step)
        for _ in range(steps):
            hand.advance(step)
            if sock is not None:
                try:
                    while True:
                        data = sock.recv(1 << 16)
                        if not data:
                            break
                        decoder.feed(data)
                except BlockingIOError:
                    pass
        wall = time.perf_counter() - t0
        if sock is not None:
            sock.close()
        return steps * step / wall


@figure("sim_rtf_3f", unit="sim s / wall s", higher_is_better=True, aim=">= 10")
def sim_rtf_3f() -> Measurement:
    """The 3F hand in virtual time with the state stream running."""
    ours = statistics.median(
        _rtf({"variant": "3f"}, with_host=True, sim_s=RTF_SIM_S) for _ in range(RTF_ROUNDS)
    )
    no_host = _rtf({"variant": "3f"}, with_host=False, sim_s=RTF_SIM_S / 2)
    empty = _rtf({"variant": "3f", "plugged": []}, with_host=True, sim_s=RTF_SIM_S / 2)
    return Measurement(
        value=ours,
        baseline=10.0,
        baseline_label="aim (issue 5)",
        extra={
            "rtf_no_host": no_host,
            "rtf_no_fingers": empty,
            "pure_python_rtf": pure_python_value(
                __name__, f'_rtf({{"variant": "3f"}}, with_host=True, sim_s={RTF_SIM_S / 2})'
            ),
        },
    )


class _RawLink:
    """A raw protocol client on a byte stream (socket or pty fd), timing with perf_counter."""

    def __init__(self, fd: int, sock: socket.socket | None) -> None:
        from protocol.host import FrameDecoder

        self.fd = fd
        self.sock = sock
        self.decoder = FrameDecoder()
        self.seq = 0

    def send(self, msg: object) -> float:
        from protocol.host import encode_message

        self.seq = (self.seq + 1) & 0xFFFF
        data = encode_message(msg, self.seq)  # type: ignore[arg-type]
        t = time.perf_counter()
        if self.sock is not None:
            self.sock.sendall(data)
        else:
            os.write(self.fd, data)
        return t

    def recv(self, timeout: float) -> list[tuple[float, object]]:
        from protocol.host import decode_message

        ready, _, _ = select.select([self.fd], [], [], timeout)
        if not ready:
            return []
        data = self.sock.recv(1 << 16) if self.sock is not None else os.read(self.fd, 1 << 16)
        t = time.perf_counter()
        return [(t, decode_message(f)) for f in self.decoder.feed(data)]


def _measure_rtt(link: _RawLink, period_s: float) -> tuple[list[float], list[float]]:
    from protocol.host import JointMode, messages

    link.send(messages.Hello(protocol_version=1, client_name="rtt"))
    rtts: list[float] = []
    excess: list[float] = []
    mode = JointMode.POSITION
    deadline = time.perf_counter() + 30.0
    last_state_t = None
    # Let the stream settle.
    t_end = time.perf_counter() + 0.5
    while time.perf_counter() < t_end:
        link.recv(0.05)
    while len(rtts) < RTT_SAMPLES and time.perf_counter() < deadline:
        # Wait for a state, then command at once (what a 60 Hz loop does).
        for t, msg in link.recv(0.1):
            if isinstance(msg, messages.HandState):
                last_state_t = t
        if last_state_t is None:
            continue
        mode = JointMode.VELOCITY if mode is JointMode.POSITION else JointMode.POSITION
        value = 0.0
        cmd = messages.JointControl(targets=(messages.JointTarget(1, 1, mode, value),))
        t_prev = last_state_t
        t_send = link.send(cmd)
        got = None
        while got is None and time.perf_counter() < t_send + 1.0:
            for t, msg in link.recv(0.05):
                if isinstance(msg, messages.HandState):
                    f = msg.finger(1)
                    if f is not None and f.joints[1].mode is mode:
                        got = t
                        break
        last_state_t = None
        if got is None:
            continue
        rtts.append(got - t_send)
        k = max(1, int(np.ceil((t_send - t_prev) / period_s)))
        excess.append(got - (t_prev + k * period_s))
    return rtts, excess


def _start_sim(link: str) -> tuple[subprocess.Popen[str], str, int]:
    """Start ``dorahand-sim`` in its own process; return it, its TCP host and port."""
    cmd = [
        sys.executable,
        "-m",
        "firmware_sim.sim_cli",
        "--tcp",
        "127.0.0.1:0",
        "--pty-link",
        link,
        "--seed",
        "1",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if "ready" not in line:
        proc.kill()
        raise RuntimeError(f"dorahand-sim did not start: {line!r}")
    url = next(w for w in line.split() if w.startswith("tcp://"))
    host, port = url.removeprefix("tcp://").rsplit(":", 1)
    return proc, host, int(port)


@figure("host_rtt_ms", unit="ms", higher_is_better=False, aim="p99 < 5 ms beyond the report wait")
def host_rtt_ms() -> Measurement:
    """Command → first reflecting state, real time, TCP and pty, the sim in its own process."""
    period = 1 / 60
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        link = os.path.join(tmp, "DoraHand_ttyUSB")
        proc, host, port = _start_sim(link)
        try:
            time.sleep(0.8)  # fingers detected, powered, booted
            sock = socket.create_connection((host, port))
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            tcp_rtt, tcp_ex = _measure_rtt(_RawLink(sock.fileno(), sock), period)
            sock.close()
            fd = os.open(link, os.O_RDWR | os.O_NOCTTY)
            tty.setraw(fd)
            termios.tcflush(fd, termios.TCIFLUSH)
            pty_rtt, pty_ex = _measure_rtt(_RawLink(fd, None), period)
            os.close(fd)
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
    for name, rtt, ex in (("tcp", tcp_rtt, tcp_ex), ("pty", pty_rtt, pty_ex)):
        if not rtt:
            raise RuntimeError(f"no round trip over {name} completed")
        out[f"{name}_excess_p50_ms"] = float(np.percentile(ex, 50)) * 1e3
        out[f"{name}_excess_p99_ms"] = float(np.percentile(ex, 99)) * 1e3
        out[f"{name}_rtt_p50_ms"] = float(np.percentile(rtt, 50)) * 1e3
        out[f"{name}_rtt_p99_ms"] = float(np.percentile(rtt, 99)) * 1e3
        out[f"{name}_samples"] = float(len(rtt))
        out[f"{name}_missed_reports"] = float(sum(1 for e in ex if e > period / 2))
    return Measurement(
        value=out["tcp_excess_p99_ms"], baseline=5.0, baseline_label="aim (issue 5)", extra=out
    )
