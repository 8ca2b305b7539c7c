"""Record a session from a live hand into the Eagle Shoal dataset layout (:mod:`host_sdk.dataset`).

::

    with SessionRecorder(hand) as rec:          # samples every state the hand reports
        hand.open(wait=True)                    # a position command: not yet the grasp
        hand.move(pregrasp, wait=True)          # the last position command: the position step
        hand.set_current(close)                 # the first current command: the current step
        time.sleep(1.0)
        rec.mark("lift")                        # the arm's lift is not a hand command: mark it
        time.sleep(2.0)
    rec.save("data", AttemptKey("Cheez", 100, 432, "right", 5), success=True)

**Time step.** By default the states (≤ 60 Hz) are **resampled to the public dataset's step,
0.06 s (16.7 Hz)**, by zero-order hold, so a recording lines up with the Eagle Shoal data;
``SessionRecorder(hand, step_s=1 / 60)`` keeps a 60 Hz stream's every state. The step, the rate
and the rest of what the text files cannot hold (column names, marks and where they came from,
the hand, its versions) go to the sidecar ``recording.json`` (``dataset.SIDECAR_FILE``), which
:func:`~host_sdk.dataset.load_record` reads. ``tactile.txt`` gets the hand's film-sensor
channels in mN (16 on the 3F hand), ``pos.txt`` its joint positions in degrees, canonical order
(NaN for a finger that was absent).

**Marks** (the label's three steps). What the script says wins: ``rec.mark("position")``,
``rec.mark("current")``, ``rec.mark("lift")`` at the moment of the call (or ``t_s=``, a
``time.monotonic()`` time). Where the script says nothing, ``auto_marks=True`` (the default)
guesses from the commands sent through this hand (:data:`host_sdk.dataset.MARK_SOURCES`): the
position step is the *last* position-mode command before the first current-mode one (so an
opening move before the pre-grasp does not count), the current step the first current-mode
command or current grasp. ``lift`` is never guessed. The sidecar says which marks were guessed.
"""

from __future__ import annotations

import datetime
import logging
import os
import threading
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path
from types import TracebackType
from typing import Any

from host_sdk.dataset import DATASET_STEP_S, AttemptKey, GraspRecord, RecordBuilder, write_record
from host_sdk.errors import DoraHandError
from host_sdk.hand import Hand
from host_sdk.state import HandState
from protocol.host import JointMode
from protocol.host import messages as m

__all__ = ["SessionRecorder"]

log = logging.getLogger(__name__)


class SessionRecorder:
    """Collects a hand's states and command times; builds and writes a dataset attempt.

    ``step_s``: the recording's time step, s (default the dataset's 0.06 s: a 60 Hz stream is
    resampled to 16.7 Hz; pass ``1 / 60`` to keep every state). ``auto_marks``: guess the
    ``position`` and ``current`` steps from the commands where the script does not mark them
    (see the module's docstring); ``lift`` is always the script's.
    """

    def __init__(self, hand: Hand, *, step_s: float = DATASET_STEP_S, auto_marks: bool = True):
        self.hand = hand
        self.auto_marks = auto_marks
        self._builder = RecordBuilder(step_s=step_s)
        self._info: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._removers: list[Callable[[], None]] = []
        self._running = False

    def start(self) -> SessionRecorder:
        """Start sampling states (and watching commands)."""
        if self._running:
            return self
        self._running = True
        self._info = self._describe_hand()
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
        """Mark when the ``position``, ``current`` or ``lift`` command was sent: now, or at
        ``t_s`` (``time.monotonic()``, s). The script's mark wins over a guessed one; a later
        call moves it."""
        with self._lock:
            self._builder.mark(kind, time.monotonic() if t_s is None else t_s)

    @property
    def samples(self) -> int:
        """States recorded so far."""
        return self._builder.samples

    def record(self, success: bool | None = None, key: AttemptKey | None = None) -> GraspRecord:
        """The resampled recording (labelled if all three marks exist and ``success`` is set)."""
        with self._lock:
            return self._builder.build(success=success, key=key, info=self._info)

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
                    self._builder.auto_mark("position", now)
                elif JointMode.CURRENT in modes:
                    self._builder.auto_mark("current", now)
        elif isinstance(msg, m.GraspCurrent):
            with self._lock:
                self._builder.auto_mark("current", now)

    def _describe_hand(self) -> dict[str, Any]:
        """What the sidecar says about the hand and the software (asked once, at start)."""
        hand = self.hand
        layout = hand.layout
        info: dict[str, Any] = {
            "started_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "tactile_columns": [
                f"{mod.name}.{i}"
                for col in range(layout.tactile_channels)
                for mod in layout.tactile_modules
                for i, c in enumerate(mod.columns)
                if c == col
            ],
            "pos_columns": [j.name for j in layout.joints],
            "units": {"tactile": "mN", "pos": "deg"},
            "hand": {
                "product": hand.product_type,
                "url": str(hand.url),
                "fingers_present": list(hand.fingers_present),
                "report_rate_hz": hand.report_rate_hz,
                "client_name": hand.client_name,
            },
            "software": {"host_sdk": _sdk_version(), "protocol": hand.protocol_version},
        }
        try:
            info["versions"] = hand.versions().as_json()
        except DoraHandError as exc:
            log.warning("recording without the hand's versions: %s", exc)
        return info


def _sdk_version() -> str:
    try:
        return metadata.version("dorahand-virtual")
    except metadata.PackageNotFoundError:
        return "unknown"
