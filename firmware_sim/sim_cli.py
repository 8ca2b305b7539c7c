"""``dorahand-sim``: start a virtual DoraHand in real time and serve it over emulated USB and TCP.

::

    dorahand-sim                                  # 3F, TCP 127.0.0.1:2020, a pty
    dorahand-sim --variant 2f --tcp 127.0.0.1:0 --pty-link /tmp/DoraHand_ttyUSB
    dorahand-sim --no-pty --tcp 0.0.0.0:2020      # other machines may connect (asked for)
    dorahand-sim --can-log run.blf --seed 7 --unplug 3
    dorahand-sim --object cylinder:62                # the seed's 62 mm cylinder between the fingers

It prints one line when ready — once the palm board answers and every plugged finger is
operational, so a host that connects on that line finds a working hand — with the URLs a host
uses::

    dorahand-sim ready: 3F hand, tcp://127.0.0.1:2020 serial:///dev/pts/7 (pid 1234)

and shuts down cleanly on SIGINT or SIGTERM (servers closed, pty link removed, CAN log closed).
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from firmware_sim.assembly.variants import VARIANTS, ConfigError, HandConfig
from firmware_sim.hostlink import DEFAULT_PORT, is_loopback, parse_host_port

if TYPE_CHECKING:
    from firmware_sim.assembly.hand import VirtualHand
    from firmware_sim.runtime.lateness import LatenessSummary

log = logging.getLogger("dorahand-sim")

READY_TIMEOUT_S = 5.0
"""How long (wall clock) the ready line waits for the palm board and the plugged fingers to come
up, s. A finger needs about 0.1 s (50 ms debounce, 10 ms soft start, its boot-up frame; the
hot-swap machine gives it 500 ms before FAULT, docs/emulator.md); 5 s covers a loaded machine. On
expiry the line is printed anyway, after a warning naming each slot that is not up and its state
(the hand keeps serving: a user may be testing exactly that)."""

READY_POLL_S = 0.01
"""Polling period of the readiness check, s."""

DEFAULT_RT_PRIORITY = 10
"""The clock thread's ``SCHED_FIFO`` priority by default: above every normal process, so a busy
machine cannot delay the boards' 1 kHz ticks (a real board has its own CPU), far below the
kernel's own real-time threads. An assumption; without ``CAP_SYS_NICE`` it runs normally."""

GIL_SWITCH_INTERVAL_S = 0.0002
"""The interpreter's thread switch interval in ``dorahand-sim``, s (default 5 ms): how long the
clock thread may wait for the GIL held by a busy server thread. An assumption: well under the
0.5 ms late-tick bound, and long enough that switching costs little."""

TIMING_LOG_PERIOD_S = 5.0
"""How often ``-v`` logs the real-time counters, s (a missed tick is warned about at once)."""


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(
        prog="dorahand-sim",
        description="Start a virtual DoraHand in real time and serve its host link over an "
        "emulated USB serial device (a pty) and emulated Ethernet (TCP).",
    )
    p.add_argument(
        "--variant",
        choices=sorted(VARIANTS),
        default=None,
        help="hand variant: 3f (three fingers, default) or 2f (two fingers, seed 4.3.1)",
    )
    p.add_argument(
        "--config",
        type=Path,
        help="a JSON hand configuration (keys of firmware_sim.assembly.variants.HandConfig); "
        "--variant and the other options override it",
    )
    p.add_argument(
        "--tcp",
        default=f"127.0.0.1:{DEFAULT_PORT}",
        metavar="HOST:PORT",
        help="TCP address of the emulated Ethernet link (default 127.0.0.1:2020; port 0 picks "
        "a free one; another host than loopback exposes the hand to the network)",
    )
    p.add_argument("--no-tcp", action="store_true", help="serve no TCP link")
    pty = p.add_mutually_exclusive_group()
    pty.add_argument(
        "--pty", dest="pty", action="store_true", default=True, help="serve a pty (default)"
    )
    pty.add_argument("--no-pty", dest="pty", action="store_false", help="serve no pty")
    p.add_argument(
        "--pty-link",
        type=Path,
        metavar="PATH",
        help="make PATH a symlink to the pty (a stable name, like /dev/DoraHand_ttyUSB)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the hand (default 0)")
    p.add_argument(
        "--interface",
        default=None,
        help="python-can interface of the internal CAN bus (default: the in-process modelled "
        "bus; e.g. socketcan)",
    )
    p.add_argument("--channel", default=None, help="python-can channel of the bus (e.g. vcan0)")
    p.add_argument(
        "--can-log",
        type=Path,
        metavar="FILE",
        help="record every CAN frame with python-can's logger (.asc, .blf, .log, .csv, …)",
    )
    p.add_argument(
        "--report-rate", type=int, default=None, metavar="HZ", help="state stream rate (≤ 60 Hz)"
    )
    p.add_argument(
        "--watchdog-ms",
        type=int,
        default=None,
        metavar="MS",
        help="host watchdog timeout at power-up (0: off until a host arms it; default 1000)",
    )
    p.add_argument(
        "--watchdog",
        choices=("hold", "stop"),
        default=None,
        help="what the hand does when the host falls silent (default hold)",
    )
    p.add_argument(
        "--unplug",
        type=int,
        action="append",
        default=[],
        metavar="SLOT",
        help="start with no finger in SLOT (repeatable)",
    )
    p.add_argument(
        "--object",
        type=parse_object,
        default=None,
        metavar="KIND:DIAMETER_MM",
        help="hold an object between the fingers, e.g. cylinder:62 (hand.faults.place_object)",
    )
    p.add_argument(
        "--rt-priority",
        type=int,
        default=DEFAULT_RT_PRIORITY,
        metavar="N",
        help="SCHED_FIFO priority of the simulation's clock thread, 1-99, where the process may "
        f"have it (default {DEFAULT_RT_PRIORITY}; 0: normal scheduling)",
    )
    p.add_argument(
        "--spin-us",
        type=float,
        default=None,
        metavar="US",
        help="busy-wait before each 1 ms tick, µs (default 50; more: lower lateness on an idle "
        "machine for more CPU)",
    )
    p.add_argument(
        "--control",
        default=None,
        metavar="HOST:PORT",
        help="serve the fault-injection API as JSON lines on this loopback address (port 0: a "
        "free one; the ready line names it; firmware_sim.sim_control)",
    )
    p.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=0,
        help="more log output (-v: also the real-time counters every "
        f"{TIMING_LOG_PERIOD_S:g} s: ticks, late, missed, slipped time, lateness p99)",
    )
    return p


def parse_object(text: str) -> tuple[str, float]:
    """``KIND:DIAMETER_MM`` (e.g. ``cylinder:62``) as ``(kind, diameter_mm)``."""
    kind, sep, size = text.partition(":")
    try:
        diameter_mm = float(size)
    except ValueError:
        diameter_mm = math.nan
    if not sep or not kind or not math.isfinite(diameter_mm):
        raise argparse.ArgumentTypeError(
            f"expected KIND:DIAMETER_MM (e.g. cylinder:62), got {text!r}"
        )
    return kind, diameter_mm


def config_from_args(args: argparse.Namespace) -> HandConfig:
    """The hand configuration the options describe.

    :raises ConfigError: for an inconsistent configuration.
    """
    base = HandConfig.from_json(args.config.read_text()) if args.config else HandConfig()
    changes: dict[str, object] = {}
    if args.variant is not None:
        changes["variant"] = args.variant
    if args.report_rate is not None:
        changes["report_rate_hz"] = args.report_rate
    if args.watchdog_ms is not None:
        if args.watchdog_ms < 0:
            raise ConfigError("--watchdog-ms must be >= 0")
        changes["watchdog_timeout_s"] = args.watchdog_ms / 1e3 if args.watchdog_ms else None
    if args.watchdog is not None:
        changes["watchdog_behaviour"] = args.watchdog
    cfg = base.with_(**changes) if changes else base
    if args.unplug:
        plugged = tuple(s for s in cfg.plugged_slots if s not in args.unplug)
        bad = [s for s in args.unplug if s not in cfg.finger_slots]
        if bad:
            raise ConfigError(f"--unplug: the {cfg.variant} hand has no slot(s) {bad}")
        cfg = cfg.with_(plugged=plugged)
    return cfg


def wait_until_operational(
    hand: VirtualHand, config: HandConfig, timeout_s: float = READY_TIMEOUT_S
) -> list[str]:
    """Wait until the palm board answers and every plugged finger is operational.

    :returns: what is still not up when ``timeout_s`` (wall clock) ran out, one phrase per board
        (``"slot 2: BOOTING"``, ``"the palm board: silent"``); empty when all came up.
    """
    wanted = set(config.plugged_slots)
    deadline = time.monotonic() + timeout_s
    while True:
        operational = set(hand.operational_slots())
        palm_up = bool(hand.call(hand.firmware.present_mask) & 1)
        if hand.clock_error is not None or (palm_up and wanted <= operational):
            return []
        if time.monotonic() >= deadline:
            missing = [f"slot {s}: {hand.slot_state(s).name}" for s in sorted(wanted - operational)]
            if not palm_up:
                missing.insert(0, "the palm board: silent")
            return missing
        time.sleep(READY_POLL_S)


def main(argv: list[str] | None = None) -> int:
    """Run the emulator until SIGINT or SIGTERM. Returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.WARNING - 10 * min(args.verbose, 2)
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from dorahand_native import native_status

    log.info("simulator build: %s", native_status().describe())
    try:
        config = config_from_args(args)
    except (ConfigError, OSError, json.JSONDecodeError) as exc:
        parser.error(str(exc))
    tcp = None if args.no_tcp else args.tcp
    if tcp is not None:
        try:
            host, _port = parse_host_port(tcp)
        except ValueError as exc:
            parser.error(f"--tcp: {exc}")
        if not is_loopback(host):
            log.warning("serving TCP on %s: the hand can be commanded from the network", host)
    if not args.pty and tcp is None:
        parser.error("with --no-pty and --no-tcp a host could not connect; serve at least one")
    if (args.interface is None) != (args.channel is None):
        parser.error("--interface and --channel go together")
    if args.spin_us is not None and not 0 <= args.spin_us <= 1000:
        parser.error("--spin-us is 0…1000")
    if not 0 <= args.rt_priority <= 99:
        parser.error("--rt-priority is 0 (normal scheduling) or 1-99")

    from firmware_sim.assembly.hand import VirtualHand
    from firmware_sim.runtime.realtime import tune_thread

    # every thread of this process (clock, servers, control channel) real-time: a thread that
    # holds the GIL must not be preempted by another process while the clock waits for it
    log.info("threads: %s", tune_thread(args.rt_priority or None, inherit=True))
    try:
        hand = VirtualHand.start(
            config,
            realtime=True,
            seed=args.seed,
            tcp=tcp,
            pty=args.pty,
            pty_link=args.pty_link,
            can_log=args.can_log,
            can_interface=args.interface,
            can_channel=args.channel,
            rt_priority=args.rt_priority or None,
            spin_s=None if args.spin_us is None else args.spin_us * 1e-6,
        )
    except OSError as exc:
        print(f"dorahand-sim: cannot start: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"dorahand-sim: {exc}", file=sys.stderr)
        return 2

    if args.object is not None:
        from firmware_sim.faults import FaultError

        kind, diameter_mm = args.object
        try:
            hand.faults.place_object(kind, diameter_mm=diameter_mm)
        except FaultError as exc:
            hand.stop()
            print(f"dorahand-sim: --object: {exc}", file=sys.stderr)
            return 2
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    not_up = wait_until_operational(hand, config)
    if not_up:
        print(
            f"dorahand-sim: not operational after {READY_TIMEOUT_S:g} s: {'; '.join(not_up)} "
            "(serving anyway)",
            file=sys.stderr,
            flush=True,
        )
    control = None
    if args.control is not None:
        from firmware_sim.sim_control import ControlServer

        try:
            control = ControlServer(hand, args.control)
        except (ValueError, OSError) as exc:
            hand.stop()
            print(f"dorahand-sim: --control: {exc}", file=sys.stderr)
            return 2
        control.start()
    log.info("clock thread: %s", getattr(hand.clock, "scheduling", "virtual time"))
    # Everything built so far lives as long as the hand: out of the collector's way, so a full
    # collection (tens of ms with the whole hand's objects) never stalls a tick.
    gc.collect()
    gc.freeze()
    # The clock thread waits at most this long for the GIL when another thread (a server's I/O,
    # the control channel) holds it: Python's default 5 ms is five missed ticks.
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    urls = " ".join(hand.urls.values())
    extra = ""
    if hand.pty_server is not None and args.pty_link:
        extra = f" (pty {hand.pty_server.slave_path})"
    if control is not None:
        extra += f" control {control.address}"
    print(
        f"dorahand-sim ready: {config.variant.upper()} hand, {urls}{extra} (pid {os.getpid()})",
        flush=True,
    )
    watch = TimingWatch(hand)
    try:
        while not stop.wait(0.2):
            if hand.clock_error is not None:
                print(f"dorahand-sim: the simulation stopped: {hand.clock_error}", file=sys.stderr)
                return 1
            watch.poll()
    finally:
        if control is not None:
            control.close()
        hand.stop()
    late = hand.lateness()
    if late is not None:
        log.info("shut down; %s", describe_timing(late))
    return 0


def describe_timing(s: LatenessSummary) -> str:
    """The real-time counters in one phrase."""
    return (
        f"{s.count} ticks, {s.late_ticks} late, {s.missed_ticks} missed, "
        f"{s.slipped_s * 1e3:.1f} ms slipped; lateness p99 {s.p99 * 1e3:.3f} ms, "
        f"max {s.max * 1e3:.3f} ms"
    )


class TimingWatch:
    """Logs the real-time counters every :data:`TIMING_LOG_PERIOD_S` (INFO, shown with ``-v``),
    missed ticks as soon as they happen (INFO: every one still ran, in order, within the clock's
    catch-up bound; on a 2-core VM they come every few hundred ms, which as warnings buried the
    demo's output), and warns when the simulation slipped behind the wall clock (time lost)."""

    def __init__(self, hand: VirtualHand) -> None:
        self.hand = hand
        self._missed = 0
        self._slipped = 0.0
        self._next = time.monotonic() + TIMING_LOG_PERIOD_S

    def poll(self) -> None:
        stats = getattr(self.hand.clock, "lateness", None)
        if stats is None:
            return
        missed, slipped = stats.missed_ticks, stats.slipped_ns / 1e9  # cheap: no percentiles
        if missed > self._missed or slipped > self._slipped:
            log.log(
                logging.WARNING if slipped > self._slipped else logging.INFO,
                "real time not kept: %d more task ticks missed, %.1f ms more slipped "
                "(%d ticks, %d late, %d missed, %.1f ms slipped in all)",
                missed - self._missed,
                (slipped - self._slipped) * 1e3,
                stats.count,
                stats.late_ticks,
                missed,
                slipped * 1e3,
            )
            self._missed, self._slipped = missed, slipped
        now = time.monotonic()
        if now >= self._next and log.isEnabledFor(logging.INFO):
            self._next = now + TIMING_LOG_PERIOD_S
            log.info("real time: %s", describe_timing(stats.summary()))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
