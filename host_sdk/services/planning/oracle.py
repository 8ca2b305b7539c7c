"""A straightforward per-candidate pure-Python planner: the test oracle and the bench baseline.

Independent of the vectorised code: its own candidate loop, Sutherland–Hodgman clipping of the
contact triangle by the six friction-cone half-planes (no disposition H, no vertex enumeration),
shoelace area and centroid, point-to-segment clearance, a scalar wrench test and a Chebyshev
centre over the clipped polygon's own sides. Same tolerances as :mod:`geometry` (planner-notes.md).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

Point = tuple[float, float]

DEAD_BAND = 1e-9
PARALLEL_SIN = 1e-12
AREA_EPS_MM2 = 1e-9


@dataclass(frozen=True)
class OracleCandidate:
    """One candidate's outcome: edges, contacts (mm), force closure, r_n (mm), A_n, A_c (mm²)."""

    edges: tuple[int, int, int]
    contacts: tuple[Point, Point, Point]
    force_closure: bool
    r_n: float
    A_n: float
    A_c: float


def _ccw(vertices: Sequence[Sequence[float]]) -> list[Point]:
    v = [(float(x), float(y)) for x, y in vertices]
    area2 = sum(
        v[i][0] * v[(i + 1) % len(v)][1] - v[(i + 1) % len(v)][0] * v[i][1] for i in range(len(v))
    )
    return v if area2 > 0 else v[::-1]


def _clip(poly: list[Point], nx: float, ny: float, c: float) -> list[Point]:
    """Keep the part of ``poly`` with nx·x + ny·y ≤ c (+ dead band)."""
    out: list[Point] = []
    k = len(poly)
    for i in range(k):
        p, q = poly[i], poly[(i + 1) % k]
        sp = nx * p[0] + ny * p[1] - c
        sq = nx * q[0] + ny * q[1] - c
        if sp <= DEAD_BAND:
            out.append(p)
        if (sp <= DEAD_BAND) != (sq <= DEAD_BAND):
            t = sp / (sp - sq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def _area_centroid(poly: list[Point]) -> tuple[float, Point]:
    a = cx = cy = 0.0
    for i in range(len(poly)):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % len(poly)]
        cr = x0 * y1 - x1 * y0
        a += cr
        cx += (x0 + x1) * cr
        cy += (y0 + y1) * cr
    a *= 0.5
    if a <= 0:
        return 0.0, poly[0] if poly else (0.0, 0.0)
    return a, (cx / (6 * a), cy / (6 * a))


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / ll))
    return math.hypot(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)


def _sides(poly: list[Point]) -> list[tuple[float, float, float]]:
    """Outward unit normals and offsets (nx, ny, c) of a counter-clockwise polygon's sides."""
    out = []
    for i in range(len(poly)):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % len(poly)]
        dx, dy = x1 - x0, y1 - y0
        ll = math.hypot(dx, dy)
        if ll > 1e-7:
            nx, ny = dy / ll, -dx / ll
            out.append((nx, ny, nx * x0 + ny * y0))
    return out


def _chebyshev(poly: list[Point]) -> float:
    sides = _sides(poly)
    best = 0.0
    for (a1, b1, c1), (a2, b2, c2), (a3, b3, c3) in itertools.combinations(sides, 3):
        det = a1 * (b2 - b3) + a2 * (b3 - b1) + a3 * (b1 - b2)
        if abs(det) <= PARALLEL_SIN:
            continue
        x = (c1 * (b2 - b3) + c2 * (b3 - b1) + c3 * (b1 - b2)) / det
        y = (a1 * (c2 - c3) + a2 * (c3 - c1) + a3 * (c1 - c2)) / det
        r = (a1 * (b2 * c3 - b3 * c2) + a2 * (b3 * c1 - b1 * c3) + a3 * (b1 * c2 - b2 * c1)) / det
        if r > best and all(nx * x + ny * y + r - c <= DEAD_BAND for nx, ny, c in sides):
            best = r
    return best


def _wrench_closure(contacts: Sequence[Point], cones: Sequence[tuple[Point, Point]]) -> bool:
    mx = sum(p[0] for p in contacts) / 3
    my = sum(p[1] for p in contacts) / 3
    size = max(math.hypot(p[0] - mx, p[1] - my) for p in contacts) or 1.0
    w = []
    for (px, py), edges in zip(contacts, cones, strict=True):
        rx, ry = (px - mx) / size, (py - my) / size
        for fx, fy in edges:
            w.append((fx, fy, rx * fy - ry * fx))
    any_valid = False
    for u, v in itertools.combinations(w, 2):
        d = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
        n = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        if n <= PARALLEL_SIN:
            continue
        any_valid = True
        s = [(d[0] * q[0] + d[1] * q[1] + d[2] * q[2]) / n for q in w]
        if max(s) <= DEAD_BAND or min(s) >= -DEAD_BAND:
            return False
    return any_valid


def evaluate(
    vertices: Sequence[Sequence[float]], mu: float, points_per_edge: int, mode: str = "exact"
) -> list[OracleCandidate]:
    """Every candidate in the planner's order (edge triples, then i, j, k), tested and scored."""
    v = _ccw(vertices)
    n = len(v)
    alpha = math.atan(mu)
    ca, sa = math.cos(alpha), math.sin(alpha)
    out: list[OracleCandidate] = []
    for tri in itertools.combinations(range(n), 3):
        geo = []
        for m in tri:
            (x0, y0), (x1, y1) = v[m], v[(m + 1) % n]
            ll = math.hypot(x1 - x0, y1 - y0)
            nx, ny = -(y1 - y0) / ll, (x1 - x0) / ll
            e1 = (ca * nx - sa * ny, sa * nx + ca * ny)
            e2 = (ca * nx + sa * ny, -sa * nx + ca * ny)
            geo.append(((x0, y0), (x1 - x0, y1 - y0), (e1, e2)))
        for ijk in itertools.product(range(points_per_edge), repeat=3):
            contacts: tuple[Point, Point, Point] = tuple(  # type: ignore[assignment]
                (g[0][0] + i / points_per_edge * g[1][0], g[0][1] + i / points_per_edge * g[1][1])
                for g, i in zip(geo, ijk, strict=True)
            )
            cones = [g[2] for g in geo]
            (ax, ay), (bx, by), (cx, cy) = contacts
            area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
            a_c = abs(area2) / 2
            poly: list[Point] = list(contacts) if area2 > 0 else list(contacts[::-1])
            if a_c > AREA_EPS_MM2:
                for (px, py), (e1, e2) in zip(contacts, cones, strict=True):
                    if not poly:
                        break
                    # cross(e2, p − C) ≥ 0 and cross(p − C, e1) ≥ 0
                    poly = _clip(poly, e2[1], -e2[0], e2[1] * px - e2[0] * py)
                    if poly:
                        poly = _clip(poly, -e1[1], e1[0], -e1[1] * px + e1[0] * py)
                a_n, centroid = _area_centroid(poly) if len(poly) >= 3 else (0.0, (0.0, 0.0))
            else:
                a_n, centroid = 0.0, (0.0, 0.0)
            has_region = a_n > AREA_EPS_MM2
            if mode == "exact":
                fc = _wrench_closure(contacts, cones)
                r_n = _chebyshev(poly) if fc and has_region else 0.0
            else:
                fc = has_region
                r_n = (
                    min(
                        _segment_distance(centroid, poly[i], poly[(i + 1) % len(poly)])
                        for i in range(len(poly))
                    )
                    if fc
                    else 0.0
                )
            out.append(
                OracleCandidate(tri, contacts, fc, r_n, a_n if has_region and fc else 0.0, a_c)
            )
    return out


def summary(results: list[OracleCandidate]) -> dict[str, object]:
    """The seed's statistics of an oracle run (same shape as PlanningResult.summary())."""
    r = [c.r_n for c in results if c.force_closure]
    return {
        "candidates": len(results),
        "force_closure": len(r),
        "r_n_above_mm": {str(t): sum(1 for x in r if x > t) for t in (1, 2, 5)},
        "max_r_n_mm": max(r, default=0.0),
    }


def ranked(results: list[OracleCandidate]) -> list[OracleCandidate]:
    """Force-closed candidates by (r_n, A_n, A_c), descending (seed 5.1.2)."""
    return sorted((c for c in results if c.force_closure), key=lambda c: (-c.r_n, -c.A_n, -c.A_c))
