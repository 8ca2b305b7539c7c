"""Vectorised geometry of the planner: candidates, the region R, its quality and the wrench test.

Every function works on all candidates at once (leading axis ``M``). Conventions (seed 5.1, see
planner-notes.md): the outline is counter-clockwise; edge m runs from V_m to V_{m+1}; its inward
unit normal n_m is the edge direction turned by +90°; α = atan μ; the friction-cone edges at a
contact are e_1 = R(+α)·n and e_2 = R(−α)·n (seed eq. 5.2).

The region R of a candidate is the contact triangle intersected with the three forward friction
cones placed at their contacts (nine half-planes). Each cone is first clipped to the triangle's
interior angle at its contact (the chapter's disposition H), which leaves six half-planes
``a·p ≤ b`` with unit outward normals ``a``, two through each contact, and makes every vertex of R
either a contact or the crossing of sides of two different cones.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

DEAD_BAND = 1e-9
"""Signed distances (mm) within this of a line count as on it (planner-notes.md item 4)."""

PARALLEL_SIN = 1e-12
"""Two lines whose unit normals have |sin| at or below this are treated as parallel."""

ARC_EPS = 1e-12
"""Direction tolerance (|sin|) of disposition H's "is this edge inside that angle" tests."""

AREA_EPS_MM2 = 1e-9
"""R has a non-empty interior when its area exceeds this (mm²); also bounds degenerate triangles."""

_WRENCH_PAIRS = np.array(list(itertools.combinations(range(6), 2)), dtype=np.intp)  # 15


@dataclass(frozen=True)
class Candidates:
    """All contact triples of a search (seed algorithm 4, lines 2–20).

    ``edges``: (M, 3) edge indices a < b < c. ``contacts``: (M, 3, 2) points in mm. ``normals``:
    (M, 3, 2) inward unit normals. ``params``: (M, 3) the fractions i/num along each edge.
    """

    edges: NDArray[np.intp]
    contacts: F64
    normals: F64
    params: F64

    def __len__(self) -> int:
        return len(self.edges)


def edge_normals(vertices: F64) -> F64:
    """Inward unit normals (n, 2) of a counter-clockwise outline: each edge turned by +90°."""
    d = np.roll(vertices, -1, axis=0) - vertices
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def build_candidates(vertices: F64, points_per_edge: int) -> Candidates:
    """Every unordered edge triple and every i, j, k in 0…num−1: C = V + (i/num)·D (notes item 3).

    Order: edge triples lexicographically, then i, j, k nested (k fastest).
    """
    n = len(vertices)
    d = np.roll(vertices, -1, axis=0) - vertices
    normals = edge_normals(vertices)
    triples = np.array(list(itertools.combinations(range(n), 3)), dtype=np.intp).reshape(-1, 3)
    t = np.arange(points_per_edge, dtype=np.float64) / points_per_edge
    grid = np.stack(np.meshgrid(t, t, t, indexing="ij"), axis=-1).reshape(-1, 3)
    edges = np.repeat(triples, len(grid), axis=0)
    params = np.tile(grid, (len(triples), 1))
    contacts = vertices[edges] + params[..., None] * d[edges]
    return Candidates(edges, contacts, normals[edges], params)


def _rotate(v: F64, angle: float) -> F64:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def cone_edges(normals: F64, mu: float) -> tuple[F64, F64]:
    """The friction-cone edge directions e_1 = R(+α)·n, e_2 = R(−α)·n, α = atan μ (seed eq. 5.2)."""
    alpha = float(np.arctan(mu))
    return _rotate(normals, alpha), _rotate(normals, -alpha)


def triangle_area(contacts: F64) -> F64:
    """Signed area (M,) of each contact triangle in mm² (A_c is its absolute value)."""
    p0, p1, p2 = contacts[:, 0], contacts[:, 1], contacts[:, 2]
    u, w = p1 - p0, p2 - p0
    return 0.5 * (u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0])


def _cross2(u: F64, v: F64) -> F64:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _in_arc(x: F64, start: F64, end: F64) -> NDArray[np.bool_]:
    """Whether direction x lies in the arc from ``start`` counter-clockwise to ``end`` (< 180°)."""
    return (_cross2(start, x) >= -ARC_EPS) & (_cross2(x, end) >= -ARC_EPS)


def halfplanes(contacts: F64, normals: F64, mu: float) -> tuple[F64, F64, NDArray[np.bool_]]:
    """R as six half-planes ``a·p ≤ b``: the friction cones after disposition H.

    Disposition H (seed eq. 5.9, read from its prose) clips the friction cone at each contact to
    the triangle's interior angle there; the three clipped cones intersect in R. Rows 2k and 2k+1
    are the two sides of the clipped cone at contact k (unit outward normals ``a``, offsets ``b``
    in mm). ``nonempty`` (M,) is False where some cone misses its interior angle (R is empty).
    """
    e1, e2 = cone_edges(normals, mu)
    nxt, prv = np.roll(contacts, -1, axis=1), np.roll(contacts, 1, axis=1)
    ccw = (triangle_area(contacts) > 0)[:, None, None]
    u, w = nxt - contacts, prv - contacts
    t_start, t_end = np.where(ccw, u, w), np.where(ccw, w, u)  # interior angle, counter-clockwise
    e2_in = _in_arc(e2, t_start, t_end)
    ts_in = _in_arc(t_start, e2, e1)
    lo = np.where(e2_in[..., None], e2, t_start)
    hi = np.where(_in_arc(e1, t_start, t_end)[..., None], e1, t_end)
    nonempty = (e2_in | ts_in).all(axis=1) & (np.abs(triangle_area(contacts)) > AREA_EPS_MM2)
    lo = lo / np.linalg.norm(lo, axis=-1, keepdims=True)
    hi = hi / np.linalg.norm(hi, axis=-1, keepdims=True)
    a_lo = np.stack([lo[..., 1], -lo[..., 0]], axis=-1)  # cross(lo, p − C) ≥ 0
    a_hi = np.stack([-hi[..., 1], hi[..., 0]], axis=-1)  # cross(p − C, hi) ≥ 0
    a = np.stack([a_lo, a_hi], axis=2).reshape(len(contacts), 6, 2)
    anchor = np.repeat(contacts, 2, axis=1)
    b = (a * anchor).sum(axis=-1)
    return a, b, nonempty


# Vertices of R lie among the 3 apexes and the 12 crossings of sides of different cones.
_CROSS = np.array(
    [
        (r1, r2)
        for j, k in ((0, 1), (0, 2), (1, 2))
        for r1 in (2 * j, 2 * j + 1)
        for r2 in (2 * k, 2 * k + 1)
    ],
    dtype=np.intp,
)
# The five candidate vertices on each of the six lines (indices into the 15 points).
_ON_LINE = np.array(
    [[h // 2] + [3 + i for i, (r1, r2) in enumerate(_CROSS) if h in (r1, r2)] for h in range(6)],
    dtype=np.intp,
)
_TRIPLES = np.array(list(itertools.combinations(range(6), 3)), dtype=np.intp)  # 20 line triples


def region_vertices(contacts: F64, a: F64, b: F64) -> tuple[F64, NDArray[np.bool_]]:
    """Candidate vertices (M, 15, 2) of R and which lie in all six half-planes (dead band)."""
    a1, a2 = a[:, _CROSS[:, 0]], a[:, _CROSS[:, 1]]
    b1, b2 = b[:, _CROSS[:, 0]], b[:, _CROSS[:, 1]]
    det = a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]
    ok = np.abs(det) > PARALLEL_SIN
    inv = 1.0 / np.where(ok, det, 1.0)
    x = (b1 * a2[..., 1] - b2 * a1[..., 1]) * inv
    y = (a1[..., 0] * b2 - a2[..., 0] * b1) * inv
    px = np.concatenate([contacts[..., 0], x], axis=1)
    py = np.concatenate([contacts[..., 1], y], axis=1)
    ok = np.concatenate([np.ones((len(a), 3), dtype=bool), ok], axis=1)
    for h in range(6):
        ok &= px * a[:, h, None, 0] + py * a[:, h, None, 1] - b[:, h, None] <= DEAD_BAND
    return np.stack([px, py], axis=-1), ok


_CROSS_TO_ROW = np.zeros((len(_CROSS), 6))
_CROSS_TO_ROW[np.arange(len(_CROSS)), _CROSS[:, 1]] = 1.0


def _duplicate_lines(a: F64, b: F64) -> NDArray[np.bool_]:
    """(M, 6): rows that repeat an earlier row's line (two cones clipped by one triangle side)."""
    a1, a2 = a[:, _CROSS[:, 0]], a[:, _CROSS[:, 1]]
    same = (
        (np.abs(a1[..., 0] * a2[..., 1] - a1[..., 1] * a2[..., 0]) <= PARALLEL_SIN)
        & ((a1 * a2).sum(axis=-1) > 0)
        & (np.abs(b[:, _CROSS[:, 0]] - b[:, _CROSS[:, 1]]) <= DEAD_BAND)
    )
    return same.astype(np.float64) @ _CROSS_TO_ROW > 0


def area_centroid(a: F64, b: F64, pts: F64, ok: NDArray[np.bool_]) -> tuple[F64, F64]:
    """Area (M,) in mm² and area centroid (M, 2) of R from its flagged vertices.

    R is split into one triangle per side, from a point inside (the vertices' mean) to that side's
    extreme vertices along it; this needs no angular sort. A point of line h at coordinate t along
    it is b_h·a_h + t·τ_h, with τ_h = a_h turned by +90°.
    """
    w = ok.astype(np.float64)
    count = np.maximum(w.sum(axis=1), 1.0)
    inner = (pts * w[..., None]).sum(axis=1) / count[:, None]
    ax, ay = a[..., 0], a[..., 1]
    t = pts[:, _ON_LINE, 1] * ax[..., None] - pts[:, _ON_LINE, 0] * ay[..., None]  # (M, 6, 5)
    on_ok = ok[:, _ON_LINE]
    has = on_ok.any(axis=2)
    t_hi = np.where(has, np.where(on_ok, t, -np.inf).max(axis=2), 0.0)
    t_lo = np.where(has, np.where(on_ok, t, np.inf).min(axis=2), 0.0)
    length = t_hi - t_lo
    height = b - inner[:, None, 0] * ax - inner[:, None, 1] * ay
    part = 0.5 * np.maximum(height, 0.0) * np.maximum(length, 0.0)  # (M, 6)
    part = np.where(_duplicate_lines(a, b), 0.0, part)
    t_sum = t_hi + t_lo
    mid_x = 2.0 * b * ax - t_sum * ay  # p_lo + p_hi, x
    mid_y = 2.0 * b * ay + t_sum * ax
    area = part.sum(axis=1)
    mx = ((part * mid_x).sum(axis=1) + area * inner[:, 0]) / 3.0
    my = ((part * mid_y).sum(axis=1) + area * inner[:, 1]) / 3.0
    safe = np.where(area > 0, area, 1.0)
    centroid = np.where((area > 0)[:, None], np.stack([mx, my], axis=-1) / safe[:, None], inner)
    return area, centroid


def clearance(a: F64, b: F64, points: F64) -> F64:
    """Distance (M,) from each point to the nearest of its six lines (its boundary if inside)."""
    return (b - (points[:, None, :] * a).sum(axis=-1)).min(axis=1)


def chebyshev_radius(a: F64, b: F64) -> tuple[F64, F64]:
    """Largest inscribed circle of each R: radius (M,) and centre (M, 2), exactly.

    The LP max r s.t. a_h·p + r ≤ b_h has an optimal vertex where three constraints are tight;
    all 20 triples of the six sides are solved by Cramer's rule and the best feasible one is kept.
    An empty R gives 0.
    """
    ax, ay = a[:, _TRIPLES, 0], a[:, _TRIPLES, 1]  # (M, 20, 3)
    rhs = b[:, _TRIPLES]
    # Cofactors of the rows [ax, ay, 1]: det = Σ_i ax_i (ay_j − ay_k) over cyclic (i, j, k).
    j, k = [1, 2, 0], [2, 0, 1]
    cof_x = ay[..., j] - ay[..., k]
    cof_y = ax[..., k] - ax[..., j]
    cof_r = ax[..., j] * ay[..., k] - ax[..., k] * ay[..., j]
    det = (ax * cof_x).sum(axis=-1)
    ok = np.abs(det) > PARALLEL_SIN
    inv = 1.0 / np.where(ok, det, 1.0)
    x = (rhs * cof_x).sum(axis=-1) * inv
    y = (rhs * cof_y).sum(axis=-1) * inv
    r = (rhs * cof_r).sum(axis=-1) * inv
    for h in range(6):
        ok &= x * a[:, h, None, 0] + y * a[:, h, None, 1] + r - b[:, h, None] <= DEAD_BAND
    r = np.where(ok, r, -np.inf)
    best = np.argmax(r, axis=1)[:, None]
    radius = np.take_along_axis(r, best, axis=1)[:, 0]
    centre = np.stack(
        [np.take_along_axis(x, best, axis=1)[:, 0], np.take_along_axis(y, best, axis=1)[:, 0]],
        axis=-1,
    )
    return np.where(np.isfinite(radius), np.maximum(radius, 0.0), 0.0), centre


def wrench_force_closure(contacts: F64, normals: F64, mu: float) -> NDArray[np.bool_]:
    """Exact 2-D force closure (M,): the six primitive wrenches positively span R³.

    Wrenches (f_x, f_y, τ/L) of both cone edges at each contact, with the torque taken about the
    contact centroid and scaled by the triangle's size L for conditioning. They positively span R³
    iff no direction d ≠ 0 has d·w ≤ 0 for all six; such a d, if one exists, can be chosen normal
    to two of them, so the 15 pairwise cross products are the only candidates to try.
    """
    e1, e2 = cone_edges(normals, mu)
    f = np.concatenate([e1, e2], axis=1)  # (M, 6, 2)
    rel = contacts - contacts.mean(axis=1, keepdims=True)
    size = np.sqrt((rel**2).sum(axis=-1)).max(axis=1)
    rel = rel / np.where(size > 0, size, 1.0)[:, None, None]
    rel = np.concatenate([rel, rel], axis=1)
    w = np.stack([f[..., 0], f[..., 1], rel[..., 0] * f[..., 1] - rel[..., 1] * f[..., 0]])
    w1, w2 = w[:, :, _WRENCH_PAIRS[:, 0]], w[:, :, _WRENCH_PAIRS[:, 1]]  # (3, M, 15)
    dx = w1[1] * w2[2] - w1[2] * w2[1]
    dy = w1[2] * w2[0] - w1[0] * w2[2]
    dz = w1[0] * w2[1] - w1[1] * w2[0]
    norm = np.sqrt(dx * dx + dy * dy + dz * dz)
    valid = norm > PARALLEL_SIN
    inv = 1.0 / np.where(valid, norm, 1.0)
    s = (
        (dx * inv)[..., None] * w[0][:, None, :]
        + (dy * inv)[..., None] * w[1][:, None, :]
        + (dz * inv)[..., None] * w[2][:, None, :]
    )  # (M, 15, 6)
    separating = valid & ((s.max(axis=-1) <= DEAD_BAND) | (s.min(axis=-1) >= -DEAD_BAND))
    return valid.any(axis=1) & ~separating.any(axis=1)


def region_polygon(contacts: F64, a: F64, b: F64) -> F64:
    """The vertices (k, 2) of one candidate's R, counter-clockwise, deduplicated (for drawing)."""
    pts, ok = region_vertices(contacts[None], a[None], b[None])
    p = pts[0][ok[0]]
    if len(p) == 0:
        return np.zeros((0, 2))
    centre = p.mean(axis=0)
    p = p[np.argsort(np.arctan2(p[:, 1] - centre[1], p[:, 0] - centre[0]))]
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9
    return p[keep]
