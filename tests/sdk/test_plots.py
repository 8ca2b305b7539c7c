"""Plots produce real PNGs (figures 7.6–7.8 style) without a display."""

from pathlib import Path

import numpy as np
import pytest

from host_sdk.dataset import GraspLabel, GraspRecord
from host_sdk.plots import plot_positions, plot_record, plot_tactile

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
