"""A live terminal view of the hand: joints, tactile modules and faults, refreshed in place.

Plain text with two ANSI sequences (cursor home, clear to end) when the output is a terminal;
one block per refresh otherwise (so it can be logged or piped). No curses needed.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

from host_sdk.hand import Hand
from host_sdk.state import HandState

__all__ = ["LiveView", "render_state"]

_HOME_CLEAR = "\x1b[H\x1b[J"


def _f(x: float, width: int, digits: int = 1) -> str:
    return f"{'-':>{width}}" if math.isnan(x) else f"{x:>{width}.{digits}f}"


def render_state(state: HandState, rate_hz: float | None = None) -> str:
    """The state as a text table (one line per joint and per tactile module)."""
    rate = f"  {rate_hz:.1f} Hz" if rate_hz else ""
    lines = [
        f"{state.layout.product} hand  seq {state.seq}  t {state.timestamp_s:.3f} s  "
        f"age {state.age_s * 1000:.0f} ms{rate}  present: {', '.join(state.fingers_present)}",
        "",
        f"{'joint':<28}{'alias':<6}{'mode':<9}{'pos °':>8}{'vel °/s':>9}{'I mA':>7}{'T °C':>7}",
    ]
    for spec in state.layout.joints:
        js = state.joints._by_name.get(spec.name)
        if js is None:
            lines.append(f"{spec.name:<28}{spec.alias:<6}{'absent':<9}")
            continue
        lines.append(
            f"{spec.name:<28}{spec.alias:<6}{js.mode.name.lower():<9}"
            f"{_f(js.position_deg, 8, 2)}{_f(js.velocity_dps, 9)}"
            f"{_f(js.current_ma, 7, 0)}{_f(js.temperature_c, 7)}"
        )
    lines += ["", f"{'tactile':<16}{'channels mN':<30}{'F mN':>8}  contact mm"]
    for mod in state.tactile.values():
        chans = " ".join(f"{c:6.0f}" for c in mod.channels_mn)
        contact = ", ".join(f"{c:.1f}" for c in mod.contact_mm)
        lines.append(f"{mod.name:<16}{chans:<30}{mod.force_mn:>8.0f}  ({contact})")
    if state.faults:
        lines.append("")
        for where, bits in state.faults.items():
            names = ", ".join(b.name or "" for b in type(bits) if b and b in bits)
            lines.append(f"FAULT {where}: {names}")
    else:
        lines += ["", "faults: none"]
    return "\n".join(lines)


class LiveView:
    """Print :func:`render_state` for each new state, at most ``refresh_hz`` times a second."""

    def __init__(self, hand: Hand, stream: TextIO | None = None, refresh_hz: float = 60.0):
        if not refresh_hz > 0:
            raise ValueError(f"refresh_hz must be positive, got {refresh_hz!r}")
        self.hand = hand
        self.stream = stream or sys.stdout
        self.refresh_s = 1.0 / refresh_hz
        self.frames = 0

    def run(self, duration_s: float | None = None) -> int:
        """Show states until ``duration_s`` passes (or forever); returns the frames drawn."""
        tty = self.stream.isatty()
        start = time.monotonic()
        last_draw = 0.0
        received = 0
        for state in self.hand.states(timeout=2.0):
            now = time.monotonic()
            received += 1
            if duration_s is not None and now - start >= duration_s:
                break
            if now - last_draw < self.refresh_s:
                continue
            last_draw = now
            rate = received / (now - start) if now > start else None
            text = render_state(state, rate)
            self.stream.write((_HOME_CLEAR + text + "\n") if tty else (text + "\n\n"))
            self.stream.flush()
            self.frames += 1
        return self.frames
