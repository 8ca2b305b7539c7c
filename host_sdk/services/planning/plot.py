"""A figure-5.7-style drawing of plans: outline, contacts, friction cones and the region R.

matplotlib is imported here only, and only when a drawing is asked for.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from host_sdk.services.planning.planner import GraspPlan, PlanningResult


def draw_plans(result: PlanningResult, plans: Sequence[GraspPlan], path: str | Path) -> None:
    """Write a PNG with one panel per plan (at most 5), like seed figure 5.7."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon as PolygonPatch

    plans = list(plans)[:5] or []
    cols = max(len(plans), 1)
    fig, axes = plt.subplots(1, cols, figsize=(2.6 * cols, 2.8), squeeze=False)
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
        ax.set_title(
            f"r_n={plan.r_n_mm:.3g} mm\nA_n={plan.A_n_mm2:.3g} A_c={plan.A_c_mm2:.3g} mm²",
            fontsize=7,
        )
        pad = 0.1 * span
        ax.set_xlim(v[:, 0].min() - pad, v[:, 0].max() + pad)
        ax.set_ylim(v[:, 1].min() - pad, v[:, 1].max() + pad)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=6)
    fig.suptitle(f"{result.mode} mode, μ = {result.mu:g}", fontsize=8)
    fig.tight_layout()
    fig.savefig(str(path), dpi=90)
    plt.close(fig)
