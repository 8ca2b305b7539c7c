"""Strategy files in the studio: load (the vendor JSON layout), run, pause, resume, stop, repeat.

The file is parsed and checked by :func:`host_sdk.vendor.parse_strategy` (every node, every value,
against this hand's layout) before anything runs. A run is a thread that sends each node's command
and waits its ``duration_time``; deadlines are absolute (as :func:`host_sdk.runner.run_strategy`),
and a pause freezes the time left of the current node. Progress goes to every page.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from host_sdk.errors import DoraHandError
from host_sdk.vendor import Strategy, parse_strategy

if TYPE_CHECKING:
    from host_sdk.studio.studio import Studio

__all__ = ["MAX_REPEAT", "StrategyRunner"]

log = logging.getLogger(__name__)

MAX_REPEAT = 10_000
"""Most passes one run may make (0 asks for "until stopped")."""


class StrategyRunner:
    """One loaded strategy and at most one run of it at a time."""

    def __init__(self, studio: Studio) -> None:
        self._studio = studio
        self.strategy: Strategy | None = None
        self.document: dict[str, Any] | None = None
        self.name = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._resume = threading.Event()
        self._resume.set()
        self.state = "empty"
        """empty, loaded, running, paused, stopped, done or error."""
        self.step = -1
        self.rep = 0
        self.repeat = 1
        self.error = ""
        self._sent = 0

    def status(self) -> dict[str, Any]:
        """What the page shows: the steps, the state, where the run is."""
        steps = []
        if self.strategy is not None:
            for s in self.strategy.steps:
                steps.append(
                    {
                        "name": s.name,
                        "mode": s.command.mode.name.lower(),
                        "targets": dict(s.command.targets),
                        "duration_s": s.duration_s,
                    }
                )
        return {
            "type": "strategy",
            "name": self.name,
            "state": self.state,
            "step": self.step,
            "rep": self.rep,
            "repeat": self.repeat,
            "error": self.error,
            "steps": steps,
            "duration_s": self.strategy.duration_s if self.strategy else 0.0,
        }

    def _publish(self) -> None:
        self._studio.publish(self.status())

    def load(self, document: Mapping[str, Any], name: str = "") -> dict[str, Any]:
        """Parse and check a strategy document (the decoded JSON object).

        :raises StrategyError: (ValueError) the parser's message, saying which node is wrong.
        """
        if self.running:
            raise ValueError("a strategy is running: stop it before loading another")
        strategy = parse_strategy(document, layout=self._studio.hand.layout, source=name)
        self.strategy = strategy
        self.document = dict(document)
        self.name = name
        self.state, self.step, self.rep, self.error = "loaded", -1, 0, ""
        self._publish()
        return self.status()

    @property
    def running(self) -> bool:
        """True while a run's thread is alive (running or paused)."""
        return self._thread is not None and self._thread.is_alive()

    def run(self, page: str | None, repeat: int = 1) -> None:
        """Start a run of ``repeat`` passes (0: until stopped); the page must control the hand."""
        if (
            isinstance(repeat, bool)
            or not isinstance(repeat, int)
            or not (0 <= repeat <= MAX_REPEAT)
        ):
            raise ValueError(f"repeat must be a whole number 0…{MAX_REPEAT} (0: until stopped)")
        if self.strategy is None:
            raise ValueError("no strategy loaded")
        if self.running:
            raise ValueError("the strategy is already running")
        self._studio.require_control(page)
        self._stop.clear()
        self._resume.set()
        self.repeat, self.rep, self.step, self.error = repeat, 0, -1, ""
        self.state = "running"
        self._thread = threading.Thread(
            target=self._run, args=(self.strategy,), name="studio-strategy", daemon=True
        )
        self._thread.start()
        self._publish()

    def pause(self, page: str | None) -> None:
        """Hold the run where it is (the hand keeps its current targets)."""
        self._studio.require_control(page)
        if not self.running:
            raise ValueError("no strategy is running")
        self._resume.clear()
        self.state = "paused"
        self._publish()

    def resume(self, page: str | None) -> None:
        """Go on from where the run was paused."""
        self._studio.require_control(page)
        if not self.running:
            raise ValueError("no strategy is running")
        self.state = "running"
        self._resume.set()
        self._publish()

    def signal_stop(self) -> None:
        """Tell a run to end before its next command (returns at once; STOP calls this before
        it sends the hand's Stop, then :meth:`stop`)."""
        self._stop.set()
        self._resume.set()

    @property
    def sent(self) -> int:
        """Commands this runner has sent (all runs)."""
        return self._sent

    def stop(self, *, send_stop: bool = True) -> None:
        """End a run (``send_stop``: also stop the hand's joints)."""
        was_running = self.running or self.state in ("running", "paused")
        self.signal_stop()
        th = self._thread
        if th is not None and th is not threading.current_thread():
            th.join(2.0)
        if was_running and self.state in ("running", "paused"):
            self.state = "stopped"
            self._publish()
            if send_stop:
                try:
                    self._studio.hand.stop()
                except DoraHandError as exc:
                    log.warning("stopping after the strategy: %s", exc)

    def _wait(self, seconds: float) -> bool:
        """Wait ``seconds`` of running time (a pause does not count); False when stopped."""
        remaining = seconds
        while remaining > 0:
            if not self._resume.is_set():
                self._resume.wait()
            if self._stop.is_set():
                return False
            t0 = time.monotonic()
            if self._stop.wait(min(remaining, 0.05)):
                return False
            if self._resume.is_set():
                remaining -= time.monotonic() - t0
        return not self._stop.is_set()

    def _run(self, strategy: Strategy) -> None:
        hand = self._studio.hand
        try:
            rep = 0
            while self.repeat == 0 or rep < self.repeat:
                self.rep = rep
                for i, step in enumerate(strategy.steps):
                    self._resume.wait()
                    if self._stop.is_set():
                        return
                    self.step = i
                    hand.send(step.command)
                    self._sent += 1
                    self._publish()
                    if not self._wait(step.duration_s):
                        return
                rep += 1
            self.state = "done"
            self._publish()
        except (DoraHandError, ValueError) as exc:
            self.state, self.error = "error", str(exc)
            log.warning("strategy %s: %s", self.name, exc)
            self._publish()
