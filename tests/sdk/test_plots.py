"""Plots produce real PNGs (figures 7.6–7.8 style) without a display."""

from pathlib import Path

import numpy as np
import pytest

from host_sdk.dataset import GraspLabel, GraspRecord
from host_sdk.plots import (
    COMMAND_LINE_COLOURS,
    plot_positions,
    plot_record,
    plot_tactile,
    tactile_channel_names,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
FIXTURE = Path(__file__).parent / "data" / "eagle_shoal"


def _record() -> GraspRecord:
    t = np.arange(400)
    tactile = np.outer(np.clip(t - 100, 0, None), np.linspace(1, 2, 16))
    pos = np.outer(np.minimum(t, 80), np.linspace(-0.5, 1, 8))
    return GraspRecord(tactile, pos, GraspLabel(69, 103, 153, True))


def test_tactile_and_position_plots_are_pngs(tmp_path: Path) -> None:
    r = _record()
    a = plot_tactile(r, tmp_path / "t.png")
    b = plot_positions(r, tmp_path / "sub" / "p.png")
    for p in (a, b):
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 10_000


def test_plot_record_writes_both_for_a_dataset_folder(tmp_path: Path) -> None:
    out = plot_record(FIXTURE / "Cheez" / "100_432" / "right" / "5", tmp_path)
    assert sorted(p.name for p in out) == ["pos.png", "tactile.png"]
    only_tactile = plot_record(FIXTURE / "Cola" / "150_26" / "right" / "8", tmp_path / "cola")
    assert [p.name for p in only_tactile] == ["tactile.png"]


def test_positions_plot_needs_positions(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no joint positions"):
        plot_positions(GraspRecord(np.zeros((3, 16))), tmp_path / "x.png")


def _drawn_axes(monkeypatch: pytest.MonkeyPatch, record: GraspRecord, tmp_path: Path):
    import host_sdk.plots as plots

    seen = []
    real_finish = plots._finish

    def finish(fig, ax, path, ncol):
        seen.append(ax)
        return real_finish(fig, ax, path, ncol)

    monkeypatch.setattr(plots, "_finish", finish)
    plot_tactile(record, tmp_path / "t.png")
    return seen[0]


def test_tactile_channels_are_named_by_finger_and_module_in_distinct_colours(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    ax = _drawn_axes(monkeypatch, _record(), tmp_path)
    lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    labels = [ln.get_label() for ln in lines if ln.get_label() not in COMMAND_LINE_COLOURS]
    assert labels[:2] == ["left proximal 1", "left proximal 2"]
    assert labels[-1] == "palm 4" and len(labels) == 16
    colours = {tuple(ln.get_color()) for ln in lines if ln.get_label() in labels}
    assert len(colours) == 16  # no colour repeats


def test_the_force_axis_spans_the_data(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    r = _record()
    r.tactile_mn[:, 5] *= 40  # a module pressed far above one film's 10 N
    ax = _drawn_axes(monkeypatch, r, tmp_path)
    low, high = ax.get_ylim()
    assert high >= float(np.nanmax(r.tactile_mn)) > 10_000 and low <= 0
    assert any("saturate" in t.get_text() for t in ax.texts)


def test_names_come_from_the_recording_s_sidecar() -> None:
    r = _record()
    r.info = {"tactile_columns": [f"mod{c // 2}.{c % 2}" for c in range(16)]}
    assert tactile_channel_names(r)[:3] == ["mod0 1", "mod0 2", "mod1 1"]
