"""Recording a medium's traffic in python-can's log formats, and replaying a log into a medium.

Formats are python-can's own — :class:`can.Logger` picks the writer from the file suffix (``.asc``
Vector ASCII, ``.blf`` Vector binary, ``.log`` candump, ``.csv``, ``.trc``, …) and
:class:`can.LogReader` the reader — so a run can be opened in CANalyzer, SavvyCAN, Wireshark or
``cantools decode``, and a log from a real bus can be played into the simulated one.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import can

from firmware_sim.bus.frame import CanFrame, FrameError
from firmware_sim.bus.nodes import GatewayNode
from firmware_sim.bus.timing import IFS_BITS, frame_bits
from firmware_sim.runtime import Task, seconds_to_ns

if TYPE_CHECKING:
    from collections.abc import Callable

    from firmware_sim.bus.medium import CanMedium

log = logging.getLogger(__name__)


class BusRecorder:
    """Write every frame (and, if asked, error frame) of a medium to a python-can log file.

    :param medium: the bus to record.
    :param path: the log file; its suffix chooses the format.
    :param error_frames: record error frames too (SocketCAN encoding).

    Timestamps are the medium's clock time plus its ``epoch_s``. Use as a context manager, or call
    :meth:`stop` to flush and close the file.
    """

    def __init__(self, medium: CanMedium, path: str | Path, *, error_frames: bool = False) -> None:
        self.path = Path(path)
        self._writer = can.Logger(self.path)
        self.frames = 0
        self._remove: Callable[[], None] | None = medium.add_listener(
            self._on_message, error_frames=error_frames
        )

    def _on_message(self, msg: can.Message) -> None:
        self._writer.on_message_received(msg)
        self.frames += 1

    def stop(self) -> None:
        """Stop recording and close the file (idempotent)."""
        if self._remove is not None:
            self._remove()
            self._remove = None
            self._writer.stop()

    def __enter__(self) -> BusRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


class Replay:
    """A log file being played into a medium: each frame is handed to a gateway node so that it
    ends at its recorded time offset (relative to the first frame), arbitrating for the wire.

    Created by :func:`replay`. ``sent`` counts frames handed over; ``skipped`` counts error
    frames and frames classical CAN cannot carry (CAN FD); :attr:`done` turns True at the end.
    """

    def __init__(
        self, medium: CanMedium, path: str | Path, *, start_s: float | None, name: str
    ) -> None:
        self.medium = medium
        self.path = Path(path)
        self.name = name
        self.sent = 0
        self.skipped = 0
        self.done = False
        self.gateway = GatewayNode(name)
        medium.attach(self.gateway, name=name, internal=True)
        self._reader = can.LogReader(self.path)
        self._messages: Iterator[can.Message] = iter(self._reader)
        clock = medium.clock
        self._t0_ns = clock.now_ns if start_s is None else seconds_to_ns(start_s)
        self._first_ts: float | None = None
        self._first_duration = 0
        self._task: Task | None = None
        self._schedule_next()

    def _schedule_next(self) -> None:
        for msg in self._messages:
            if msg.is_error_frame:
                self.skipped += 1
                continue
            try:
                frame = CanFrame.from_message(msg)
            except FrameError as exc:
                log.warning("%s: %s skipped: %s", self.name, msg, exc)
                self.skipped += 1
                continue
            # a log stamps the end of each frame: start it one frame duration earlier, so the
            # replayed frames end with the recorded spacing (when the wire is free)
            duration = (frame_bits(frame, self.medium.stuffing) - IFS_BITS) * self.medium.bit_ns
            if self._first_ts is None:
                self._first_ts = msg.timestamp
                self._first_duration = duration
            due = (
                self._t0_ns
                + seconds_to_ns(msg.timestamp - self._first_ts)
                - (duration - self._first_duration)
            )
            self._task = self.medium.clock.call_at_ns(
                due, functools.partial(self._send, frame), name=f"{self.name}.frame"
            )
            return
        self.done = True
        self._task = None
        self._reader.stop()

    def _send(self, frame: CanFrame) -> None:
        self.gateway.send(frame)
        self.sent += 1
        self._schedule_next()

    def cancel(self) -> None:
        """Stop the replay (frames already handed to the gateway still go out)."""
        if self._task is not None:
            self._task.cancel()
            self._task = None
        if not self.done:
            self.done = True
            self._reader.stop()


def replay(
    medium: CanMedium, path: str | Path, *, start_s: float | None = None, name: str = "replay"
) -> Replay:
    """Play the python-can log ``path`` into ``medium``, starting now (or at clock time
    ``start_s``), keeping the recorded spacing between frames."""
    return Replay(medium, path, start_s=start_s, name=name)
