"""Grasp recordings in the Eagle Shoal dataset's layout (seed §7.3, hand-spec §7): write and read.

Layout: ``object/current_weight/direction/attempt/`` — e.g. ``Cheez/100_432/right/5/`` is the
object Cheez, grasped at 100 mA, weighing 432 g, from the right, attempt 5 — holding

- ``tactile.txt``: one row per time step, 16 columns of force in mN;
- ``pos.txt``: one row per time step, 8 joint positions (°);
- ``label.txt``: one value per line: the steps at which the position-loop, current-loop and lift
  commands were sent, then 1 (success) or 0 (failure).

The files are numpy ``savetxt`` output: ``%.18e`` floats separated by single spaces, ``\\n`` line
ends (``2.110000000000000000e+02``). The public dataset has 400 steps over 24 s (about 16.7 Hz);
its "Empty" part has no ``pos.txt``, and not every folder has a ``label.txt``: the loader reads
what is there and says what is missing (``positions_deg``/``label`` are None).

Column order of ``pos.txt`` written here: :attr:`host_sdk.joints.HandLayout.joints` (the vendor
robot model's order); of ``tactile.txt``: :class:`host_sdk.joints.HandLayout`'s tactile columns.
The Eagle Shoal hand's own column orders are not documented (an **assumption** that they match
is never made: the loader returns the columns as stored).

**The sidecar** ``recording.json``: the three text files cannot say their time step, so a
folder written here also holds a JSON file beside them (the public dataset's files stay
byte-for-byte as they are; a reader of the public layout ignores it)::

    {"format": "dorahand-recording/1", "step_s": 0.06, "rate_hz": 16.67, "steps": 100,
     "resampling": "...", "tactile_columns": ["left_proximal.0", ...],
     "pos_columns": ["finger_left_back_joint", ...], "marks": {"position": {...}, ...},
     "hand": {"product": "3F", "url": ..., "fingers_present": [...], "report_rate_hz": 60},
     "versions": {...}, "software": {"host_sdk": "0.1.0", "protocol": 1}, "started_utc": ...}

:func:`load_record` reads it when present and takes the step from it; a ``step_s`` given by the
caller that disagrees with it is an error (:class:`DatasetError`), never a silently wrong time
axis. Without a sidecar (the public dataset) the step is ``step_s`` or the dataset's 0.06 s.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "DATASET_DIRECTIONS",
    "DATASET_STEPS",
    "DATASET_STEP_S",
    "LABEL_FILE",
    "POS_FILE",
    "SIDECAR_FILE",
    "SIDECAR_FORMAT",
    "TACTILE_FILE",
    "AttemptKey",
    "DatasetError",
    "GraspLabel",
    "GraspRecord",
    "RecordBuilder",
    "find_attempts",
    "iter_records",
    "load_record",
    "write_record",
]

log = logging.getLogger(__name__)

TACTILE_FILE = "tactile.txt"
POS_FILE = "pos.txt"
LABEL_FILE = "label.txt"
SIDECAR_FILE = "recording.json"
"""What the text files cannot hold (step, rate, columns, marks, hand, versions): JSON."""

SIDECAR_FORMAT = "dorahand-recording/1"
"""The ``format`` field of :data:`SIDECAR_FILE`."""

STEP_MATCH_REL = 1e-6
"""How close a caller's ``step_s`` must be to the sidecar's (relative) to agree."""

DATASET_STEPS = 400
"""Time steps per attempt in the public dataset (seed §7.3.1)."""

DATASET_STEP_S = 24.0 / DATASET_STEPS
"""One step of the public dataset: 400 steps span 24 s, 0.06 s (about 16.7 Hz; seed §7.3.2)."""

DATASET_DIRECTIONS = ("back", "right", "top")
"""Grasp directions used in the public dataset."""

SAVETXT_FORMAT = "%.18e"
"""numpy's default ``savetxt`` format, the one the public dataset's files are written in."""

_KEY_PART = re.compile(r"^(\d+)_(\d+)$")


class DatasetError(ValueError):
    """A dataset folder or file that does not have the expected layout; names the file."""


@dataclass(frozen=True, order=True)
class AttemptKey:
    """Where an attempt lives: ``object/current_weight/direction/attempt``."""

    object: str
    current_ma: int
    weight_g: int
    direction: str
    attempt: int

    @property
    def relpath(self) -> Path:
        """The attempt's folder relative to the dataset root."""
        return (
            Path(self.object)
            / f"{self.current_ma}_{self.weight_g}"
            / self.direction
            / str(self.attempt)
        )

    @classmethod
    def from_path(cls, folder: str | os.PathLike[str]) -> AttemptKey:
        """The key encoded in the last four components of ``folder``.

        :raises DatasetError: the path does not end in ``object/current_weight/direction/N``.
        """
        parts = Path(folder).parts
        if len(parts) < 4:
            raise DatasetError(f"{folder}: not an object/current_weight/direction/attempt path")
        obj, cw, direction, attempt = parts[-4:]
        m = _KEY_PART.match(cw)
        if m is None or not attempt.isdigit():
            raise DatasetError(
                f"{folder}: expected object/<current mA>_<weight g>/direction/<attempt>, "
                "e.g. Cheez/100_432/right/5"
            )
        return cls(obj, int(m.group(1)), int(m.group(2)), direction, int(attempt))

    def __str__(self) -> str:
        return self.relpath.as_posix()


@dataclass(frozen=True)
class GraspLabel:
    """``label.txt``: the steps of the three commands, and whether the grasp held."""

    position_step: int
    current_step: int
    lift_step: int
    success: bool

    def as_array(self) -> NDArray[np.float64]:
        """The four values as written to ``label.txt``."""
        return np.array(
            [self.position_step, self.current_step, self.lift_step, 1.0 if self.success else 0.0]
        )


@dataclass
class GraspRecord:
    """One attempt: tactile and joint series on a fixed step, plus its label.

    ``tactile_mn``: (T, channels) mN. ``positions_deg``: (T, joints) ° or None (the dataset's
    Empty part has none). ``label``: or None where the folder has no ``label.txt``.
    ``step_s``: the time step (0.06 s in the public dataset). ``key``/``path``: where it came
    from or goes, when known. ``info``: the sidecar's contents (:data:`SIDECAR_FILE`: rate,
    column names, marks, hand, versions), or None for a folder without one.
    """

    tactile_mn: NDArray[np.float64]
    positions_deg: NDArray[np.float64] | None = None
    label: GraspLabel | None = None
    step_s: float = DATASET_STEP_S
    key: AttemptKey | None = None
    path: Path | None = None
    info: dict[str, Any] | None = None

    @property
    def steps(self) -> int:
        """Number of time steps."""
        return int(self.tactile_mn.shape[0])

    @property
    def times_s(self) -> NDArray[np.float64]:
        """Time of each step from the start, s."""
        return np.arange(self.steps, dtype=np.float64) * self.step_s

    @property
    def tactile_columns(self) -> list[str] | None:
        """The tactile columns' names (``left_proximal.0`` …) from the sidecar, else None."""
        return _names(self.info, "tactile_columns", self.tactile_mn.shape[1])

    @property
    def pos_columns(self) -> list[str] | None:
        """The joint columns' names (vendor names) from the sidecar, else None."""
        if self.positions_deg is None:
            return None
        return _names(self.info, "pos_columns", self.positions_deg.shape[1])


def _names(info: Mapping[str, Any] | None, key: str, width: int) -> list[str] | None:
    names = None if info is None else info.get(key)
    if isinstance(names, list) and len(names) == width and all(isinstance(n, str) for n in names):
        return list(names)
    return None


# --------------------------------------------------------------------------- reading


def _load_matrix(path: Path, columns: int | None) -> NDArray[np.float64]:
    try:
        data = np.loadtxt(path, dtype=np.float64, ndmin=2)
    except ValueError as exc:
        raise DatasetError(f"{path}: not a table of numbers ({exc})") from None
    if data.size == 0:
        raise DatasetError(f"{path}: empty")
    if columns is not None and data.shape[1] != columns:
        raise DatasetError(f"{path}: {data.shape[1]} columns, expected {columns}")
    return data


def _load_label(path: Path) -> GraspLabel:
    try:
        values = np.loadtxt(path, dtype=np.float64, ndmin=1).ravel()
    except ValueError as exc:
        raise DatasetError(f"{path}: not a list of numbers ({exc})") from None
    if values.shape[0] != 4:
        raise DatasetError(
            f"{path}: {values.shape[0]} values, expected 4 "
            "(position step, current step, lift step, 1/0)"
        )
    if not all(math.isfinite(v) and float(v).is_integer() for v in values):
        raise DatasetError(f"{path}: label values must be whole numbers, got {values.tolist()}")
    if values[3] not in (0.0, 1.0):
        raise DatasetError(f"{path}: the last value must be 1 (success) or 0, got {values[3]:g}")
    return GraspLabel(int(values[0]), int(values[1]), int(values[2]), values[3] == 1.0)


def _load_sidecar(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: not a readable JSON file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != SIDECAR_FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise DatasetError(f"{path}: format {got!r}, expected {SIDECAR_FORMAT!r}")
    step = doc.get("step_s")
    if isinstance(step, bool) or not isinstance(step, int | float) or not step > 0:
        raise DatasetError(f"{path}: step_s must be a positive number of seconds, got {step!r}")
    return doc


def load_record(
    folder: str | os.PathLike[str],
    *,
    tactile_columns: int | None = 16,
    pos_columns: int | None = 8,
    step_s: float | None = None,
) -> GraspRecord:
    """Read one attempt folder as it is (``pos.txt``, ``label.txt``, ``recording.json`` are
    optional).

    ``tactile_columns``/``pos_columns``: the expected widths (None accepts any: e.g. for a
    2-finger recording). ``step_s``: the time step, s. With a sidecar (:data:`SIDECAR_FILE`)
    the step is the sidecar's, and a ``step_s`` that disagrees is an error; without one it is
    ``step_s``, or the public dataset's 0.06 s when None.

    :raises DatasetError: no ``tactile.txt``, a file of the wrong shape, an unreadable
        sidecar, or a ``step_s`` that disagrees with the sidecar (names the file).
    """
    root = Path(folder)
    tactile_path = root / TACTILE_FILE
    if not tactile_path.is_file():
        raise DatasetError(f"{root}: no {TACTILE_FILE} (not an attempt folder)")
    tactile = _load_matrix(tactile_path, tactile_columns)
    pos_path = root / POS_FILE
    positions = _load_matrix(pos_path, pos_columns) if pos_path.is_file() else None
    if positions is not None and positions.shape[0] != tactile.shape[0]:
        log.warning(
            "%s: %d tactile steps but %d position steps",
            root,
            tactile.shape[0],
            positions.shape[0],
        )
    label_path = root / LABEL_FILE
    label = _load_label(label_path) if label_path.is_file() else None
    sidecar_path = root / SIDECAR_FILE
    info = _load_sidecar(sidecar_path) if sidecar_path.is_file() else None
    step = DATASET_STEP_S if step_s is None else float(step_s)
    if info is not None:
        recorded = float(info["step_s"])
        if step_s is not None and not math.isclose(step, recorded, rel_tol=STEP_MATCH_REL):
            raise DatasetError(
                f"{sidecar_path}: recorded with a step of {recorded:g} s "
                f"({1 / recorded:.4g} Hz), not the {step:g} s asked for: leave step_s out to "
                "use the recorded one"
            )
        step = recorded
        if info.get("steps") not in (None, tactile.shape[0]):
            log.warning(
                "%s: says %s steps, %s has %d",
                sidecar_path,
                info["steps"],
                TACTILE_FILE,
                tactile.shape[0],
            )
    try:
        key: AttemptKey | None = AttemptKey.from_path(root.resolve())
    except DatasetError:
        key = None
    return GraspRecord(tactile, positions, label, step, key, root, info)


def find_attempts(root: str | os.PathLike[str]) -> list[Path]:
    """Every folder under ``root`` (itself included) that holds a ``tactile.txt``, sorted."""
    base = Path(root)
    if not base.is_dir():
        raise DatasetError(f"{base}: not a folder")
    return sorted(p.parent for p in base.rglob(TACTILE_FILE))


def iter_records(
    root: str | os.PathLike[str],
    *,
    tactile_columns: int | None = 16,
    pos_columns: int | None = 8,
    step_s: float | None = None,
) -> Iterator[GraspRecord]:
    """Load every attempt under ``root`` (see :func:`load_record` for the options)."""
    for folder in find_attempts(root):
        yield load_record(
            folder, tactile_columns=tactile_columns, pos_columns=pos_columns, step_s=step_s
        )


# --------------------------------------------------------------------------- writing


def _save(path: Path, data: NDArray[np.float64]) -> None:
    np.savetxt(path, data, fmt=SAVETXT_FORMAT, delimiter=" ", newline="\n")


def write_record(
    record: GraspRecord,
    root: str | os.PathLike[str],
    key: AttemptKey | None = None,
) -> Path:
    """Write ``record`` in the dataset layout, and its sidecar; returns the attempt folder.

    With a ``key`` (or ``record.key``) the folder is ``root/object/current_weight/direction/N``;
    without one, ``root`` itself is the attempt folder. The text files are the public
    dataset's format exactly; :data:`SIDECAR_FILE` beside them holds ``record.info`` with the
    step, rate and number of steps as written.

    :raises DatasetError: inconsistent shapes (a 1-D tactile array, rows that differ between
        tactile and positions).
    """
    tactile = np.asarray(record.tactile_mn, dtype=np.float64)
    if tactile.ndim != 2:
        raise DatasetError(f"tactile_mn must be (steps, channels), got shape {tactile.shape}")
    positions = record.positions_deg
    if positions is not None:
        positions = np.asarray(positions, dtype=np.float64)
        if positions.ndim != 2 or positions.shape[0] != tactile.shape[0]:
            raise DatasetError(
                f"positions_deg must be ({tactile.shape[0]}, joints), got shape {positions.shape}"
            )
    k = key or record.key
    folder = Path(root) / k.relpath if k is not None else Path(root)
    folder.mkdir(parents=True, exist_ok=True)
    _save(folder / TACTILE_FILE, tactile)
    if positions is not None:
        _save(folder / POS_FILE, positions)
    if record.label is not None:
        _save(folder / LABEL_FILE, record.label.as_array())
    info: dict[str, Any] = {"format": SIDECAR_FORMAT}
    info.update(record.info or {})
    info.update(
        format=SIDECAR_FORMAT,
        step_s=float(record.step_s),
        rate_hz=1.0 / float(record.step_s),
        steps=int(tactile.shape[0]),
    )
    (folder / SIDECAR_FILE).write_text(
        json.dumps(_plain(info), indent=2, allow_nan=False) + "\n", encoding="utf-8"
    )
    return folder


def _plain(obj: Any) -> Any:
    """``obj`` with NaN and infinities as None (JSON has neither)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    return obj


# --------------------------------------------------------------------------- recording


MARK_SOURCES = {
    "position": "the last position-mode command before the first current-mode one",
    "current": "the first current-mode command (or current grasp)",
    "lift": "only marked by the script",
}
"""The automatic marks' rule per step (:class:`host_sdk.recorder.SessionRecorder`)."""


@dataclass
class RecordBuilder:
    """Collects timestamped samples and command marks; builds a fixed-step :class:`GraspRecord`.

    Samples may come at any rate (the hand reports at up to 60 Hz); :meth:`build` resamples them
    to ``step_s`` by zero-order hold (each step takes the latest sample at or before its time),
    as a logger polling the hand at the dataset's rate would have seen them.

    Marks: :meth:`mark` sets one (the script's word; a later call moves it);
    :meth:`auto_mark` is the recorder's guess from the commands it saw (:data:`MARK_SOURCES`),
    used only where the script marked nothing.
    """

    step_s: float = DATASET_STEP_S
    _times: list[float] = field(default_factory=list, repr=False)
    _tactile: list[Sequence[float]] = field(default_factory=list, repr=False)
    _positions: list[Sequence[float]] = field(default_factory=list, repr=False)
    _marks: dict[str, float] = field(default_factory=dict)
    _auto: dict[str, float] = field(default_factory=dict)

    MARKS = ("position", "current", "lift")

    def __post_init__(self) -> None:
        if not (math.isfinite(self.step_s) and self.step_s > 0):
            raise ValueError(f"step_s must be a positive number of seconds, got {self.step_s!r}")

    def add(self, t_s: float, tactile_mn: Sequence[float], positions_deg: Sequence[float]) -> None:
        """Add one sample taken at ``t_s`` (any monotonic clock, s)."""
        if self._times and t_s < self._times[-1]:
            raise ValueError(f"sample time {t_s} is before the previous one {self._times[-1]}")
        self._times.append(float(t_s))
        self._tactile.append(tuple(tactile_mn))
        self._positions.append(tuple(positions_deg))

    def mark(self, kind: str, t_s: float) -> None:
        """The script says: the ``position``-loop, ``current``-loop or ``lift`` command was sent
        at ``t_s`` (a later call for the same kind moves the mark)."""
        self._marks[self._check_kind(kind)] = float(t_s)

    def auto_mark(self, kind: str, t_s: float) -> None:
        """The recorder's guess from a command it saw (:data:`MARK_SOURCES`): ``position`` moves
        to each position command until a ``current`` one is marked; ``current`` keeps the
        first. Where the script marked the same kind, its mark wins."""
        kind = self._check_kind(kind)
        if kind == "position":
            if "current" not in self.marks():
                self._auto["position"] = float(t_s)
        else:
            self._auto.setdefault(kind, float(t_s))

    def marks(self) -> dict[str, float]:
        """The marks in effect: the script's, else the automatic ones, by kind (times, s)."""
        return {**self._auto, **self._marks}

    def _check_kind(self, kind: str) -> str:
        if kind not in self.MARKS:
            raise ValueError(f"unknown mark {kind!r}; known: {', '.join(self.MARKS)}")
        return kind

    @property
    def samples(self) -> int:
        """Samples added so far."""
        return len(self._times)

    def build(
        self,
        success: bool | None = None,
        key: AttemptKey | None = None,
        info: Mapping[str, Any] | None = None,
    ) -> GraspRecord:
        """The resampled record; it has a label if all three marks were made and ``success``
        is given. ``info`` goes to the sidecar, with the marks (step, time, source) added.

        :raises ValueError: no samples yet.
        """
        if not self._times:
            raise ValueError("nothing recorded: no samples were added")
        times = np.asarray(self._times)
        t0 = times[0]
        n = math.floor((times[-1] - t0) / self.step_s + 1e-9) + 1
        step_times = t0 + np.arange(n) * self.step_s
        idx = np.searchsorted(times, step_times + 1e-12, side="right") - 1
        tactile = np.asarray(self._tactile, dtype=np.float64)[idx]
        positions = np.asarray(self._positions, dtype=np.float64)[idx]
        marks = self.marks()
        steps = {k: min(n - 1, max(0, round((t - t0) / self.step_s))) for k, t in marks.items()}
        label = None
        if success is not None and all(k in marks for k in self.MARKS):
            label = GraspLabel(steps["position"], steps["current"], steps["lift"], success)
        meta: dict[str, Any] = dict(info or {})
        meta["resampling"] = (
            f"zero-order hold of {len(times)} samples to a {self.step_s:g} s step "
            "(each step takes the latest sample at or before its time)"
        )
        meta["marks"] = {
            k: {
                "step": steps[k],
                "time_s": marks[k] - t0,
                "source": "script" if k in self._marks else f"auto: {MARK_SOURCES[k]}",
            }
            for k in self.MARKS
            if k in marks
        }
        return GraspRecord(tactile, positions, label, self.step_s, key, info=meta)
