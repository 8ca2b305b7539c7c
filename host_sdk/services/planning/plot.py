"""A figure-5.7-style drawing of plans: outline, contacts, friction cones and the region R.

matplotlib is imported here only, and only when a drawing is asked for; it draws on its Agg
canvas directly (no pyplot, no global backend switch).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from host_sdk.services.planning.planner import GraspPlan, PlanningResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FINGER_COLOURS = {"left": "tab:blue", "right": "tab:purple", "middle": "tab:red"}
"""Each finger's colour for its contact point and label."""


def _away(points: Sequence[tuple[float, float]], i: int, distance: float) -> tuple[float, float]:
    """A point ``distance`` beyond ``points[i]``, away from the points' centroid (for a label)."""
    gx = sum(p[0] for p in points) / len(points)
    gy = sum(p[1] for p in points) / len(points)
    x, y = points[i]
    dx, dy = x - gx, y - gy
    norm = math.hypot(dx, dy) or 1.0
    return (x + distance * dx / norm, y + distance * dy / norm)


def draw_plans(result: PlanningResult, plans: Sequence[GraspPlan], path: str | Path) -> None:
    """Write a PNG with one panel per plan (at most 5), like seed figure 5.7; each contact is
    labelled with the finger that takes it (left, right, middle)."""
    fig = plans_figure(result, plans)
    fig.savefig(str(path), dpi=90)


def plans_figure(result: PlanningResult, plans: Sequence[GraspPlan]) -> Figure:
    """The figure :func:`draw_plans` writes (matplotlib's Agg canvas, no pyplot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon as PolygonPatch

    plans = list(plans)[:5] or []
    cols = max(len(plans), 1)
    fig = Figure(figsize=(2.6 * cols, 2.8))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, cols, squeeze=False)
    v = result.vertices
    span = float(max(v[:, 0].max() - v[:, 0].min(), v[:, 1].max() - v[:, 1].min()))
    cone_len = 0.35 * span
    alpha = math.atan(result.mu)
    for ax, plan in zip(axes[0], plans, strict=False):
        ax.add_patch(PolygonPatch(v, closed=True, fill=False, lw=1.2, color="0.2"))
        region = plan.region_mm()
        if len(region) >= 3:
            ax.add_patch(PolygonPatch(region, closed=True, color="tab:green", alpha=0.45, lw=0))
        tri = list(plan.contacts_mm)
        ax.add_patch(PolygonPatch(tri, closed=True, fill=False, ls="--", lw=0.8, color="tab:blue"))
        for (cx, cy), (nx, ny) in zip(plan.contacts_mm, plan.normals, strict=True):
            for sign in (1, -1):
                c, s = math.cos(sign * alpha), math.sin(sign * alpha)
                ex, ey = c * nx - s * ny, s * nx + c * ny
                ax.plot(
                    [cx, cx + cone_len * ex], [cy, cy + cone_len * ey], color="tab:orange", lw=0.8
                )
            ax.plot([cx], [cy], "o", color="tab:red", ms=4)
        for i, (cx, cy) in enumerate(plan.contacts_mm):
            name = plan.fingers[i] if i < len(plan.fingers) else f"contact {i + 1}"
            colour = FINGER_COLOURS.get(name, "tab:red")
            ax.plot([cx], [cy], "o", color=colour, ms=5, zorder=5)
            ax.annotate(  # the finger's name beside its contact, away from the centroid
                name,
                (cx, cy),
                xytext=_away(plan.contacts_mm, i, 0.08 * span),
                textcoords="data",
                fontsize=6,
                color=colour,
                ha="center",
                va="center",
                fontweight="bold",
            )
        ax.set_title(
            f"r_n={plan.r_n_mm:.3g} mm\nA_n={plan.A_n_mm2:.3g} A_c={plan.A_c_mm2:.3g} mm²",
            fontsize=7,
        )
        pad = 0.2 * span  # room for the finger labels
        ax.set_xlim(v[:, 0].min() - pad, v[:, 0].max() + pad)
        ax.set_ylim(v[:, 1].min() - pad, v[:, 1].max() + pad)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    fig.suptitle(f"{result.mode} mode, μ = {result.mu:g}", fontsize=8)
    fig.tight_layout()
    return fig
