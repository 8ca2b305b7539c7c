"""``dorahand plan``: the analytic grasp planner of seed chapter 5 on a polygon outline."""

from __future__ import annotations

import argparse
import json
from typing import Any

from host_sdk.cli import CliError


def add_subparser(subparsers: Any) -> None:
    """Register ``plan``."""
    p = subparsers.add_parser(
        "plan",
        help="plan three-finger grasps on a top-view polygon (seed ch. 5)",
        description="Rank force-closed three-finger grasps on a polygon outline (mm) and give the "
        "hand's joint values. Needs no hand.",
    )
    p.add_argument("--polygon", required=True, help='vertices in mm, e.g. "6,17 33,6 56,8 62,31"')
    p.add_argument("--mu", type=float, default=0.55, help="friction coefficient (default 0.55)")
    p.add_argument("--points-per-edge", type=int, default=10, help="contacts per edge (default 10)")
    p.add_argument(
        "--mode",
        choices=("reproduction", "exact"),
        default="exact",
        help="exact (default): wrench-space test and inscribed circle; reproduction: "
        "the chapter's test, reproducing its table",
    )
    p.add_argument(
        "--top",
        type=int,
        default=5,
        help="how many reachable plans to list (5); a grasp mirrored or rotated on a symmetric "
        "outline is listed once",
    )
    p.add_argument(
        "--keep-symmetric",
        action="store_true",
        help="list mirrored and rotated copies of a grasp too",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--png",
        metavar="FILE",
        help="draw the top plans like seed figure 5.7, each contact labelled with its finger",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plan, then print a table or JSON and optionally draw."""
    from host_sdk.services.planning import parse_polygon, plan_grasps

    if args.top < 0:
        raise CliError("--top must be ≥ 0")
    result = plan_grasps(parse_polygon(args.polygon), args.mu, args.points_per_edge, args.mode)
    plans = result.plans(args.top, reachable_only=True, distinct=not args.keep_symmetric)
    if args.png:
        from host_sdk.services.planning.plot import draw_plans

        draw_plans(result, plans, args.png)
    if args.json:
        out = result.summary()
        out["plans"] = [
            {
                "contacts_mm": [list(c) for c in p.contacts_mm],
                "fingers": list(p.fingers),
                "edges": list(p.edges),
                "normals": [list(n) for n in p.normals],
                "r_n_mm": p.r_n_mm,
                "A_n_mm2": p.A_n_mm2,
                "A_c_mm2": p.A_c_mm2,
                "joints": p.joints.as_dict() if p.joints else None,
                "tip_error_mm": list(p.tip_error_mm) if p.tip_error_mm else None,
            }
            for p in plans
        ]
        print(json.dumps(out))
        return 0
    above = result.r_n_above_mm
    print(
        f"mode {result.mode}: {result.candidates:,} candidates, {result.force_closure:,} "
        f"force-closed; r_n > 1/2/5 mm: {above[1]:,} / {above[2]:,} / {above[5]:,}; "
        f"largest r_n {result.max_r_n_mm:.2f} mm"
    )
    for p in plans:
        j = p.joints
        assert j is not None
        contacts = " ".join(
            f"{f}=({x:.1f},{y:.1f})" for f, (x, y) in zip(p.fingers, p.contacts_mm, strict=True)
        )
        print(
            f"#{p.rank:<5} r_n {p.r_n_mm:6.2f} mm  A_n {p.A_n_mm2:7.1f}  A_c {p.A_c_mm2:7.1f}  "
            f"{contacts}  palm ({j.x0_mm:.1f},{j.y0_mm:.1f}) θ0 {j.theta0_deg:.1f}°  "
            f"θ00 {j.theta00_deg:.1f} θ01 {j.theta01_deg:.1f} θ10 {j.theta10_deg:.1f} "
            f"θ20 {j.theta20_deg:.1f} θ30 {j.theta30_deg:.1f}"
        )
    if not plans:
        print("no reachable plan")
    return 0
