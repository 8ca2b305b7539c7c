"""GPIO lines: the hardware trigger, power-enable and detection inputs (spec §4).

A :class:`GpioLine` is a wire with a level that one side drives and any number of listeners watch
for edges (the firmware's EXTI interrupt handlers). :class:`TriggerGenerator` drives a line with a
pulse train on a clock: the hardware trigger that "synchronises when every board samples and acts"
(seed 3.3.3). The main board owns it in a full hand; a finger alone on a bench gets one of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from firmware_sim.runtime import Clock, Task

EdgeHandler = Callable[[], None]


class GpioLine:
    """A digital line. ``drive(level)`` changes it; rising/falling handlers run on edges."""

    def __init__(self, name: str, level: bool = False) -> None:
        self.name = name
        self.level = level
        self._rising: list[EdgeHandler] = []
        self._falling: list[EdgeHandler] = []
        self.edges = 0

    def on_rising(self, handler: EdgeHandler) -> None:
        """Call ``handler`` on every low→high edge."""
        self._rising.append(handler)

    def on_falling(self, handler: EdgeHandler) -> None:
        """Call ``handler`` on every high→low edge."""
        self._falling.append(handler)

    def remove_handler(self, handler: EdgeHandler) -> None:
        """Stop calling ``handler`` (no error if it was not registered)."""
        for lst in (self._rising, self._falling):
            while handler in lst:
                lst.remove(handler)

    def drive(self, level: bool) -> None:
        """Drive the line to ``level``; handlers run on a change."""
        if level == self.level:
            return
        self.level = level
        self.edges += 1
        for h in self._rising if level else self._falling:
            h()

    def pulse(self) -> None:
        """A short high pulse (rising then falling edge at the same instant)."""
        # drive(True); drive(False) inlined: the trigger pulses every line each millisecond.
        if not self.level:
            self.level = True
            self.edges += 1
            for h in self._rising:
                h()
        if self.level:
            self.level = False
            self.edges += 1
            for h in self._falling:
                h()


class TriggerGenerator:
    """Pulses ``line`` every ``period_s`` on ``clock`` (1 kHz by default)."""

    def __init__(
        self,
        clock: Clock,
        line: GpioLine,
        *,
        period_s: float = 1e-3,
        phase_s: float = 0.0,
        priority: int = 0,
    ) -> None:
        self.line = line
        self._task: Task | None = clock.call_every(
            period_s, line.pulse, name=f"trigger:{line.name}", priority=priority, phase_s=phase_s
        )

    def stop(self) -> None:
        """Stop pulsing."""
        if self._task is not None:
            self._task.cancel()
            self._task = None
