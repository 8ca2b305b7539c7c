"""Record a session from a live hand into the Eagle Shoal dataset layout (:mod:`host_sdk.dataset`).

::

    with SessionRecorder(hand) as rec:          # samples every state the hand reports
        hand.move(pregrasp, wait=True)          # marks the position-loop step automatically
        hand.set_current(close)                 # marks the current-loop step automatically
        time.sleep(1.0)
        rec.mark("lift")                        # the arm's lift is not a hand command: mark it
        time.sleep(2.0)
    rec.save("data", AttemptKey("Cheez", 100, 432, "right", 5), success=True)

States (≤ 60 Hz) are resampled to the dataset's step (0.06 s) by zero-order hold; ``tactile.txt``
gets the hand's film-sensor channels in mN (16 on the 3F hand), ``pos.txt`` its joint positions
in degrees, canonical order (NaN for a finger that was absent).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType

from host_sdk.dataset import DATASET_STEP_S, AttemptKey, GraspRecord, RecordBuilder, write_record
from host_sdk.hand import Hand
from host_sdk.state import HandState
from protocol.host import JointMode
from protocol.host import messages as m

__all__ = ["SessionRecorder"]


class SessionRecorder:
    """Collects a hand's states and command times; builds and writes a dataset attempt.

    ``auto_marks``: the first position-mode JointControl marks the ``position`` step, the first
    current-mode one (or a current grasp) the ``current`` step. ``lift`` is always marked by hand.
    """

    def __init__(self, hand: Hand, *, step_s: float = DATASET_STEP_S, auto_marks: bool = True):
        self.hand = hand
        self.auto_marks = auto_marks
        self._builder = RecordBuilder(step_s=step_s)
        self._lock = threading.Lock()
        self._removers: list[Callable[[], None]] = []
        self._running = False

    def start(self) -> SessionRecorder:
        """Start sampling states (and watching commands)."""
        if self._running:
            return self
        self._running = True
        self._removers = [self.hand.on_state(self._on_state)]
        if self.auto_marks:
            self._removers.append(self.hand.add_command_listener(self._on_command))
        return self

    def stop(self) -> None:
        """Stop sampling."""
        for remove in self._removers:
            remove()
        self._removers = []
        self._running = False

    def __enter__(self) -> SessionRecorder:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def mark(self, kind: str, t_s: float | None = None) -> None:
        """Mark when the ``position``, ``current`` or ``lift`` command was sent (now by default)."""
        with self._lock:
            self._builder.mark(kind, time.monotonic() if t_s is None else t_s)

    @property
    def samples(self) -> int:
        """States recorded so far."""
        return self._builder.samples

    def record(self, success: bool | None = None, key: AttemptKey | None = None) -> GraspRecord:
        """The resampled recording (labelled if all three marks exist and ``success`` is set)."""
        with self._lock:
            return self._builder.build(success=success, key=key)

    def save(
        self,
        root: str | os.PathLike[str],
        key: AttemptKey | None = None,
        *,
        success: bool | None = None,
    ) -> Path:
        """Write the recording under ``root`` (in ``key``'s folder if given); returns the folder."""
        return write_record(self.record(success, key), root, key)

    def _on_state(self, state: HandState) -> None:
        with self._lock:
            self._builder.add(state.received_s, state.tactile_mn(), state.positions_deg())

    def _on_command(self, msg: m.Message) -> None:
        now = time.monotonic()
        if isinstance(msg, m.JointControl) and msg.targets:
            modes = {t.mode for t in msg.targets}
            with self._lock:
                if modes == {JointMode.POSITION}:
                    self._builder.mark("position", now)
                elif JointMode.CURRENT in modes:
                    self._builder.mark("current", now)
        elif isinstance(msg, m.GraspCurrent):
            with self._lock:
                self._builder.mark("current", now)
