"""PNG plots of grasp recordings, like the seed's figures 7.6–7.8.

- :func:`plot_tactile`: every tactile channel (mN) over time (s), with vertical lines at the
  label's command steps: green position loop, yellow current loop, red lift (fig. 7.6/7.7).
  Channels are named by finger, module and film (``left distal 2``: from the recording's
  sidecar, else the 3F hand's column order for 16 columns), each in its own colour (the two
  films of a module in a light and a dark shade of one hue), and the force axis is scaled to
  the data; a dotted line marks a single film's 10 N range where the data reaches it (the
  IMS-C10 saturates there, hand-spec §3).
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
from host_sdk.joints import THREE_FINGER, HandLayout

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "COMMAND_LINE_COLOURS",
    "channel_colours",
    "plot_positions",
    "plot_record",
    "plot_tactile",
    "tactile_channel_names",
]

COMMAND_LINE_COLOURS = {"position loop": "green", "current loop": "gold", "lift": "red"}
"""The seed's colours for the three command lines (fig. 7.6: green, yellow, red)."""

FILM_RANGE_MN = 10_000.0
"""One film sensor's range, mN (I-MOTION IMS-C10: 10 N, hand-spec §3): its reading saturates."""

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


def tactile_channel_names(record: GraspRecord, layout: HandLayout = THREE_FINGER) -> list[str]:
    """A readable name per tactile column: ``left proximal 1`` … ``palm 4`` (films from 1).

    From the recording's sidecar where it names the columns, else ``layout``'s column order
    when the width matches (16 on the 3F hand), else ``channel N``.
    """
    width = record.tactile_mn.shape[1]
    stored = record.tactile_columns
    if stored is not None:
        out = []
        for name in stored:
            module, _, film = name.rpartition(".")
            if module and film.isdigit():
                out.append(f"{module.replace('_', ' ')} {int(film) + 1}")
            else:
                out.append(name)
        return out
    if width == layout.tactile_channels:
        names = [""] * width
        for mod in layout.tactile_modules:
            for i, col in enumerate(mod.columns):
                names[col] = f"{mod.name.replace('_', ' ')} {i + 1}"
        return names
    return [f"channel {c}" for c in range(width)]


def channel_colours(names: Sequence[str]) -> list[tuple[float, float, float, float]]:
    """One colour per channel, none repeated: the films of one module share a hue (tab20's
    dark and light shades), modules get different hues; beyond 20 channels, evenly spaced hues."""
    from matplotlib import colormaps

    if len(names) > 20:
        hsv = colormaps["hsv"]
        return [hsv(i / len(names)) for i in range(len(names))]
    tab20 = colormaps["tab20"]
    modules: dict[str, int] = {}
    used: set[int] = set()
    out = []
    for name in names:
        module = name.rsplit(" ", 1)[0]
        pair = modules.setdefault(module, len(modules))
        index = 2 * pair
        while index in used:  # a third film of a module: the next free colour
            index = next(i for i in range(20) if i not in used)
        used.add(index)
        out.append(tab20(index % 20))
    return out


def plot_tactile(
    record: GraspRecord,
    path: str | os.PathLike[str],
    *,
    channels: Sequence[int] | None = None,
    title: str | None = None,
) -> Path:
    """Tactile channels (mN) over time with the command times marked; writes a PNG.

    ``channels``: column indices to draw (all by default); legend entries name each channel's
    finger, module and film (:func:`tactile_channel_names`), each in its own colour. The force
    axis spans the data.
    """
    import numpy as np

    fig, ax = _figure()
    t = record.times_s
    names = tactile_channel_names(record)
    colours = channel_colours(names)
    cols = list(range(record.tactile_mn.shape[1]) if channels is None else channels)
    for c in cols:
        ax.plot(t, record.tactile_mn[:, c], linewidth=1.0, label=names[c], color=colours[c])
    data = record.tactile_mn[:, cols] if cols else record.tactile_mn[:, :0]
    finite = data[np.isfinite(data)]
    if finite.size:
        low, high = float(min(0.0, finite.min())), float(finite.max())
        if high >= 0.98 * FILM_RANGE_MN:
            ax.axhline(FILM_RANGE_MN, color="0.4", linestyle=":", linewidth=1.0)
            ax.annotate(  # at the right: the legend sits at the upper left
                "one film's range, 10 N: readings saturate here",
                (float(t[-1]) if len(t) else 0.0, FILM_RANGE_MN),
                fontsize="x-small",
                color="0.3",
                va="bottom",
                ha="right",
            )
        span = max(high - low, 1.0)
        ax.set_ylim(low - 0.02 * span, high + 0.08 * span)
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
