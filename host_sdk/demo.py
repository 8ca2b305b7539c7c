"""The scripted grasp of ``make demo``: open, pre-grasp in position mode, close in current mode,
hold, release (motors off), let go (open) — printing live state all along (seed §7.2's grasp
procedure, without the arm).

``python -m host_sdk.demo --url tcp://127.0.0.1:2020`` (or ``dorahand --url URL demo``) runs it
against any hand; ``make demo`` starts the emulator and points it there.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from host_sdk.hand import Hand
from host_sdk.state import HandState
from host_sdk.vendor import gesture

__all__ = ["DemoResult", "main", "scripted_grasp"]

PREGRASP_DEG = {"L0": 10.0, "R0": 10.0, "M0": 10.0, "L1": 30.0, "R1": 30.0, "M1": 30.0}
"""Pre-grasp pose, °: fingers open around the object's place (an assumption): the emulator's
62 mm cylinder (firmware_sim/plant/grasp_object.py) is first touched by the proximal knuckles at
joint 0 ≈ 26°, and then by the distal ones at joint 1 ≈ 64°, so this pose is clear of it (16°,
about 9 mm, at the proximal plate) and the current-mode close lands on it."""

GRASP_CURRENTS_MA = (150.0, 100.0)
"""Closing currents of joint 0 and joint 1, mA: the seed's largest dataset current, 150 mA, on
the knuckle base and two thirds of it on the outer joint (seed §7.2: 50, 100 or 150 mA)."""

HOLD_S = 1.0
"""How long the grasp is held before release, s (seed §7.2: wait 1 s before lifting)."""

PRINT_HZ = 5.0
"""Live state lines per second."""


@dataclass(frozen=True)
class DemoResult:
    """What the demo saw: states received and the peak total tactile force while holding."""

    states: int
    peak_force_mn: float
    final_state: HandState


def _line(phase: str, s: HandState) -> str:
    pos = " ".join(f"{j.alias}={j.position_deg:6.1f}" for j in s.joints.values())
    force = sum(m.force_mn for m in s.tactile.values())
    currents = " ".join(
        f"{j.alias}={j.current_ma:4.0f}mA" for j in s.joints.values() if j.alias[1] in "01"
    )
    return f"[{phase:<9}] seq {s.seq:>6}  {pos}  |F| {force:7.0f} mN  {currents}"


def print_line(line: str) -> None:
    """Print one line with its newline in a single write: the state lines come from the SDK's
    dispatch thread while other threads print too, and ``print`` writes the text and the newline
    separately (two lines could end up on one)."""
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def scripted_grasp(
    hand: Hand,
    *,
    currents_ma: tuple[float, float] = GRASP_CURRENTS_MA,
    hold_s: float = HOLD_S,
    out: Callable[[str], None] = print_line,
) -> DemoResult:
    """Run the grasp on a connected hand (holding the lease), printing live state lines."""
    phase = ["start"]
    count = [0]
    peak = [0.0]
    last_print = [0.0]
    lock = threading.Lock()

    def show(s: HandState) -> None:
        with lock:
            count[0] += 1
            if phase[0] == "hold":
                peak[0] = max(peak[0], sum(m.force_mn for m in s.tactile.values()))
            now = time.monotonic()
            if now - last_print[0] >= 1.0 / PRINT_HZ:
                last_print[0] = now
                out(_line(phase[0], s))

    def enter(name: str) -> None:
        with lock:
            phase[0] = name
        latest = hand.last_state
        if latest is not None:
            out(_line(name, latest))

    remove = hand.on_state(show)
    try:
        out(f"{hand!r}: {', '.join(hand.fingers_present)} present")
        enter("open")
        hand.move(dict(gesture("OPEN").positions_deg), speed_dps=90, wait=True)
        enter("pre-grasp")
        hand.move(PREGRASP_DEG, speed_dps=60, wait=True)
        enter("close")
        i0, i1 = currents_ma
        hand.set_current({"L0": i0, "R0": i0, "M0": i0, "L1": i1, "R1": i1, "M1": i1})
        time.sleep(0.5)
        enter("hold")
        time.sleep(hold_s)
        enter("release")
        hand.release()  # motors off: the fingers stay on the object
        time.sleep(0.5)
        enter("let go")
        hand.open(speed_dps=90)  # opening is what lets go of it
        time.sleep(0.5)
        final = hand.state()
        out(_line("done", final))
    finally:
        remove()
    return DemoResult(count[0], peak[0], final)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m host_sdk.demo --url URL``."""
    parser = argparse.ArgumentParser(prog="python -m host_sdk.demo", description=__doc__)
    parser.add_argument("--url", required=True, help="the hand, e.g. tcp://127.0.0.1:2020")
    parser.add_argument("--hold", type=float, default=HOLD_S, help="hold time, s (1)")
    parser.add_argument(
        "--object",
        default=None,
        help="the object the hand was given (e.g. cylinder:62), for the report; none: no object",
    )
    args = parser.parse_args(argv)
    from host_sdk.errors import DoraHandError

    try:
        with Hand.connect(args.url, client_name="dorahand-demo") as hand:
            result = scripted_grasp(hand, hold_s=args.hold)
    except DoraHandError as exc:
        print(f"demo: {exc}", file=sys.stderr)
        return 1
    print(f"demo done: {result.states} states, peak grasp force {result.peak_force_mn:.0f} mN")
    if args.object is None:
        if result.peak_force_mn < 1.0:
            print("demo: no object between the fingers: closed on air")
    elif result.peak_force_mn < 1.0:
        print(f"demo: the fingers closed on a {args.object} but no tactile module felt it")
        return 1
    else:
        print(f"demo: grasped the {args.object} (sum of the tactile modules while holding)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
