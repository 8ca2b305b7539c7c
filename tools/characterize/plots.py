"""The characterization's plots (matplotlib, Agg backend; PNGs without a timestamp)."""

from __future__ import annotations

from pathlib import Path

from tools.characterize.report import (
    FILM_RANGE_N,
    MODULE_FORCES_N,
    MODULE_POSITIONS_MM,
    STRUT_SPAN_MM,
    Results,
)

_META = {"Software": None}


def write_plots(res: Results, out: Path) -> list[Path]:
    """Write docs/img/char_{steps,stall,modules}.png; the paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for s in res.steps:
        ax.plot(s.times_s, s.angles_deg, label=f"joint {s.joint}")
    ax.axhline(60.0, color="grey", lw=0.5)
    ax.set(xlabel="time after the command (s)", ylabel="reported angle (°)", title="60° steps")
    ax.legend()
    fig.tight_layout()
    paths.append(out / "char_steps.png")
    fig.savefig(paths[-1], dpi=100, metadata=_META)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for j, pts in sorted(res.stall_points.items()):
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label=f"joint {j}")
    ax.axvline(1.0, color="grey", lw=0.5)
    ax.set(
        xlabel="outside torque / documented stall torque",
        ylabel="advance in 1 s (°)",
        title="stall at the current limits (700 / 400 mA)",
    )
    ax.legend()
    fig.tight_layout()
    paths.append(out / "char_stall.png")
    fig.savefig(paths[-1], dpi=100, metadata=_META)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5), sharey=True)
    xs, fs = MODULE_POSITIONS_MM, MODULE_FORCES_N
    for module, ax in enumerate(axes):
        grid = np.full((len(fs), len(xs)), np.nan)
        for r in res.modules:
            if r.module == module:
                grid[fs.index(r.force_n), xs.index(r.position_mm)] = 100.0 * r.force_error
        im = ax.imshow(
            grid,
            origin="lower",
            aspect="auto",
            cmap="RdBu_r",
            vmin=-10,
            vmax=10,
            extent=(xs[0] - 1.5, xs[-1] + 1.5, fs[0] - 1.5, fs[-1] + 1.5),
        )
        x = np.linspace(0.0, STRUT_SPAN_MM, 100)
        edge = FILM_RANGE_N / np.maximum(1.0 - x / STRUT_SPAN_MM, x / STRUT_SPAN_MM)
        ax.plot(x, edge, "k--", lw=1)
        ax.set(
            xlabel="contact point (mm)",
            title=("proximal", "distal")[module],
            ylim=(fs[0] - 1.5, fs[-1] + 1.5),
        )
    axes[0].set_ylabel("force (N)")
    fig.colorbar(im, ax=axes, label="force error (%)")
    paths.append(out / "char_modules.png")
    fig.savefig(paths[-1], dpi=100, metadata=_META, bbox_inches="tight")
    plt.close(fig)
    return paths
