"""PNG plots of grasp recordings, like the seed's figures 7.6–7.8.

- :func:`plot_tactile`: every tactile channel (mN) over time (s), with vertical lines at the
  label's command steps: green position loop, yellow current loop, red lift (fig. 7.6/7.7).
- :func:`plot_positions`: every joint position (°) over time, the same command lines (fig. 7.8).
- :func:`plot_record`: both, for one attempt folder.

matplotlib is imported lazily and drawn through its Agg canvas directly (no pyplot, no global
backend switch), so plotting works headless, from threads, and costs nothing until used.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from host_sdk.dataset import GraspRecord, load_record
from host_sdk.joints import THREE_FINGER

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["COMMAND_LINE_COLOURS", "plot_positions", "plot_record", "plot_tactile"]

COMMAND_LINE_COLOURS = {"position loop": "green", "current loop": "gold", "lift": "red"}
"""The seed's colours for the three command lines (fig. 7.6: green, yellow, red)."""

FIGURE_SIZE_IN = (10.0, 5.0)
PNG_DPI = 100


def _figure() -> tuple[Figure, Axes]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGURE_SIZE_IN, dpi=PNG_DPI)
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot(1, 1, 1)


def _command_lines(ax: Axes, record: GraspRecord) -> None:
    if record.label is None:
        return
    steps = (record.label.position_step, record.label.current_step, record.label.lift_step)
    for (name, colour), step in zip(COMMAND_LINE_COLOURS.items(), steps, strict=True):
        ax.axvline(step * record.step_s, color=colour, linestyle="--", linewidth=1.5, label=name)


def _finish(fig: Figure, ax: Axes, path: str | os.PathLike[str], ncol: int) -> Path:
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize="x-small", ncol=ncol, framealpha=0.8)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png")
    return out


def _title(record: GraspRecord, what: str) -> str:
    where = str(record.key) if record.key is not None else (str(record.path or "") or "recording")
    outcome = ""
    if record.label is not None:
        outcome = " (success)" if record.label.success else " (failure)"
    return f"{what}: {where}{outcome}"


def plot_tactile(
    record: GraspRecord,
    path: str | os.PathLike[str],
    *,
    channels: Sequence[int] | None = None,
    title: str | None = None,
) -> Path:
    """Tactile channels (mN) over time with the command times marked; writes a PNG.

    ``channels``: column indices to draw (all by default); legend entries are "sensor N" as in
    the seed's figures.
    """
    fig, ax = _figure()
    t = record.times_s
    cols = range(record.tactile_mn.shape[1]) if channels is None else channels
    for c in cols:
        ax.plot(t, record.tactile_mn[:, c], linewidth=1.0, label=f"sensor {c}")
    _command_lines(ax, record)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tactile force (mN)")
    ax.set_title(title or _title(record, "tactile"))
    return _finish(fig, ax, path, ncol=4)


def plot_positions(
    record: GraspRecord,
    path: str | os.PathLike[str],
    *,
    joint_names: Sequence[str] | None = None,
    title: str | None = None,
) -> Path:
    """Joint positions (°) over time with the command times marked; writes a PNG.

    ``joint_names``: legend names per column (the 3F hand's aliases by default when there are
    8 columns, else "joint N").

    :raises ValueError: the record has no positions (the dataset's Empty part).
    """
    if record.positions_deg is None:
        raise ValueError(f"{record.path or 'this record'} has no joint positions (no pos.txt)")
    fig, ax = _figure()
    t = record.times_s[: record.positions_deg.shape[0]]
    n = record.positions_deg.shape[1]
    if joint_names is None:
        joint_names = (
            [j.alias for j in THREE_FINGER.joints] if n == 8 else [f"joint {i}" for i in range(n)]
        )
    for c in range(n):
        ax.plot(t, record.positions_deg[: len(t), c], linewidth=1.2, label=joint_names[c])
    _command_lines(ax, record)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("joint position (°)")
    ax.set_title(title or _title(record, "joint positions"))
    return _finish(fig, ax, path, ncol=4)


def plot_record(
    folder: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None
) -> list[Path]:
    """``tactile.png`` (and ``pos.png`` where there are positions) for one attempt folder.

    The PNGs go to ``out_dir`` (the attempt folder by default). Returns the files written.
    """
    record = load_record(folder, tactile_columns=None, pos_columns=None)
    dest = Path(out_dir) if out_dir is not None else Path(folder)
    written = [plot_tactile(record, dest / "tactile.png")]
    if record.positions_deg is not None:
        written.append(plot_positions(record, dest / "pos.png"))
    return written
