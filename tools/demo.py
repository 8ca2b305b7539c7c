"""``make demo``: start the emulated hand, run the scripted grasp through the SDK, stop the hand.

The emulator runs as its own process (``dorahand-sim``, here as ``python -m firmware_sim.sim_cli``)
exactly as a user would start it, with the seed's 62 mm cylinder between the fingers
(``--object cylinder:62``); the demo connects to it over TCP by the URL printed in its ready
line, like any host program would connect to a real hand, and runs
:func:`host_sdk.demo.scripted_grasp` (open, pre-grasp in position mode, close in current mode,
hold, release) while printing live state.
"""

from __future__ import annotations

import argparse
import logging
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence

from host_sdk.demo import print_line

log = logging.getLogger("tools.demo")

READY_TIMEOUT_S = 60.0
"""How long to wait for the emulator's ready line (a cold start imports numpy, python-can)."""

DEMO_OBJECT = "cylinder:62"
"""The object the demo grasps: the seed's 62 mm payload-test cylinder (hand-spec §1)."""

_TCP_URL = re.compile(r"tcp://[0-9.]+:\d+")


class DemoError(RuntimeError):
    """The emulator did not start, or stopped before it was ready."""


def start_emulator(
    extra_args: Sequence[str] = (), *, echo: bool = True
) -> tuple[subprocess.Popen[str], str]:
    """Start ``dorahand-sim`` on a free loopback port; return the process and its TCP URL.

    ``echo``: print the emulator's ready line and later output (the demo does; a benchmark, whose
    stdout is a table or one JSON object, does not).
    """
    cmd = [sys.executable, "-m", "firmware_sim.sim_cli", "--tcp", "127.0.0.1:0", *extra_args]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    lines: list[str] = []
    found: list[str] = []
    ready = threading.Event()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            line = line.rstrip("\n")
            if not found:
                lines.append(line)
                match = _TCP_URL.search(line) if "ready" in line else None
                if match:
                    found.append(match.group(0))
                    if echo:
                        print_line(line)
                    ready.set()
            elif echo:
                print_line(f"[sim] {line}")
        ready.set()

    threading.Thread(target=pump, name="sim-output", daemon=True).start()
    ready.wait(READY_TIMEOUT_S)
    if not found:
        stop_emulator(proc)
        tail = "\n".join(lines[-20:])
        raise DemoError(
            f"dorahand-sim did not become ready within {READY_TIMEOUT_S:.0f} s:\n{tail}"
        )
    return proc, found[0]


def stop_emulator(proc: subprocess.Popen[str], timeout_s: float = 10.0) -> int:
    """Ask the emulator to stop (SIGINT, as a user's Ctrl-C) and wait for it."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            log.warning("dorahand-sim did not stop within %.0f s; killing it", timeout_s)
            proc.kill()
            proc.wait()
    return proc.returncode


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m tools.demo``."""
    parser = argparse.ArgumentParser(prog="python -m tools.demo", description=__doc__)
    parser.add_argument("--hold", type=float, default=1.0, help="hold time of the grasp, s")
    parser.add_argument("--variant", choices=("3f", "2f"), default="3f", help="hand variant")
    parser.add_argument(
        "--object",
        default=DEMO_OBJECT,
        help=f"object between the fingers, KIND:DIAMETER_MM (default {DEMO_OBJECT}); "
        "'none' closes on air",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")

    from host_sdk import demo

    t0 = time.monotonic()
    try:
        sim_args = ["--no-pty", "--variant", args.variant]
        if args.object != "none":
            sim_args += ["--object", args.object]
        proc, url = start_emulator(sim_args)
    except DemoError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 1
    try:
        demo_args = ["--url", url, "--hold", str(args.hold)]
        if args.object != "none":
            demo_args += ["--object", args.object]
        status = demo.main(demo_args)
    finally:
        sim_status = stop_emulator(proc)
    print(f"demo: emulator stopped (exit {sim_status}); {time.monotonic() - t0:.1f} s in all")
    return status


if __name__ == "__main__":
    sys.exit(main())
