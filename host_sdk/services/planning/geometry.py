"""Vectorised geometry of the planner: candidates, the region R, its quality and the wrench test.

Conventions (seed 5.1, see planner-notes.md): the outline is counter-clockwise; edge m runs from
V_m to V_{m+1}; its inward unit normal n_m is the edge direction turned by +90°; α = atan μ; the
friction-cone edges at a contact are e_1 = R(+α)·n and e_2 = R(−α)·n (seed eq. 5.2).

The region R of a candidate is the contact triangle intersected with the three forward friction
cones placed at their contacts (nine half-planes). Each cone is first clipped to the triangle's
interior angle at its contact (the chapter's disposition H), which leaves six half-planes
``a·p ≤ b`` with unit outward normals ``a``, two through each contact, and makes every vertex of R
either a contact or the crossing of sides of two different cones.

Layout (the reason this is fast). The kernels work on *rows × candidates* arrays: a short leading
axis K (3 contacts, 6 lines, 12 line pairs, ≤ 20 line triples) and the candidates M along the
last, contiguous axis, with x and y in separate arrays. Every arithmetic step is then one numpy
call over K·M contiguous float64 values — no strided ``[..., 0]`` views, no ``np.stack`` of
components — and a loop over the K rows of a constraint costs a handful of calls, not one per
candidate. Column subsets are taken with ``np.take(..., axis=1)``, which keeps rows contiguous
(``a[:, idx]`` would return a Fortran-ordered copy and slow every later step). Quantities that
depend on the edge only (normals, cone edges) are n-row tables gathered by edge index; the
contacts are an (edges × points) table gathered by contact index.

Work shrinks stage by stage: the cone-overlap test runs on every candidate, the sides of R on
its survivors, the largest inscribed circle on the plans with an R, over that R's sides only.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, fields
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
Mask = NDArray[np.bool_]

DEAD_BAND = 1e-9
"""Signed distances (mm) within this of a line count as on it (planner-notes.md item 4)."""

PARALLEL_SIN = 1e-12
"""Two lines whose unit normals have |sin| at or below this are treated as parallel."""

ARC_EPS = 1e-12
"""Direction tolerance (|sin|) of disposition H's "is this edge inside that angle" tests."""

AREA_EPS_MM2 = 1e-9
"""R has a non-empty interior when its area exceeds this (mm²); also bounds degenerate triangles."""

_NXT = np.array([1, 2, 0])
_PRV = np.array([2, 0, 1])


@dataclass(frozen=True)
class Candidates:
    """All contact triples of a search (seed algorithm 4, lines 2–20).

    Stored compactly: ``triples`` (T, 3) the edge triples a < b < c, ``table`` (n·num, 2) the
    distinct contact points (only 60 for the seed example), ``edge_normals`` (n, 2) and
    ``contact_ids`` (3, M), the row ``edge·num + i`` of each candidate contact in ``table``.
    The per-candidate arrays ``edges`` (M, 3), ``contacts`` (M, 3, 2) in mm, ``normals``
    (M, 3, 2) inward unit normals and ``params`` (M, 3) fractions i/num are gathered from these
    on first use (the planner itself only needs them for the few plans it reports).
    """

    triples: NDArray[np.intp]
    points_per_edge: int
    table: F64
    edge_normals: F64
    contact_ids: NDArray[np.intp]

    def __len__(self) -> int:
        return self.contact_ids.shape[1]

    @cached_property
    def edges(self) -> NDArray[np.intp]:
        """(M, 3) edge index of each contact."""
        return np.ascontiguousarray(self.contact_ids.T // self.points_per_edge)

    @cached_property
    def contacts(self) -> F64:
        """(M, 3, 2) contact points in mm."""
        return self.table[self.contact_ids.T]

    @cached_property
    def normals(self) -> F64:
        """(M, 3, 2) inward unit normals at the contacts."""
        return self.edge_normals[self.edges]

    @cached_property
    def params(self) -> F64:
        """(M, 3) fraction i/num of each contact along its edge."""
        i = self.contact_ids.T % self.points_per_edge
        return np.arange(self.points_per_edge, dtype=np.float64)[i] / self.points_per_edge


@dataclass(frozen=True)
class Lines:
    """Six half-planes ``ax·x + ay·y ≤ b`` per candidate, each array (6, M).

    Rows 2k and 2k+1 are the two sides (lo, hi) of the clipped cone at contact k; ``ax``, ``ay``
    is the unit outward normal and ``b`` the offset (mm).
    """

    ax: F64
    ay: F64
    b: F64

    def take(self, columns: NDArray[np.intp]) -> Lines:
        """The same lines for a subset of the candidates (contiguous copies)."""
        return Lines(*(np.take(r, columns, axis=1) for r in (self.ax, self.ay, self.b)))


def edge_normals(vertices: F64) -> F64:
    """Inward unit normals (n, 2) of a counter-clockwise outline: each edge turned by +90°."""
    d = np.roll(vertices, -1, axis=0) - vertices
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def build_candidates(vertices: F64, points_per_edge: int) -> Candidates:
    """Every unordered edge triple and every i, j, k in 0…num−1: C = V + (i/num)·D (notes item 3).

    Order: edge triples lexicographically, then i, j, k nested (k fastest). The n·num distinct
    contacts are computed once; a candidate is just three indices into that table, built by
    broadcasting (T, 1) edge rows against the (1, num³) grid of point indices.
    """
    n, num = len(vertices), points_per_edge
    d = np.roll(vertices, -1, axis=0) - vertices
    triples = np.array(list(itertools.combinations(range(n), 3)), dtype=np.intp).reshape(-1, 3)
    t = np.arange(num, dtype=np.float64) / num
    table = (vertices[:, None, :] + t[None, :, None] * d[:, None, :]).reshape(-1, 2)
    grid = np.indices((num, num, num)).reshape(3, -1)  # (3, num³): i, j, k, k fastest
    ids = (triples.T[:, :, None] * num + grid[:, None, :]).reshape(3, -1)
    return Candidates(triples, num, table, edge_normals(vertices), ids)


def _rotate(v: F64, angle: float) -> F64:
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1]], axis=-1)


def cone_edges(normals: F64, mu: float) -> tuple[F64, F64]:
    """The friction-cone edge directions e_1 = R(+α)·n, e_2 = R(−α)·n, α = atan μ (seed eq. 5.2)."""
    alpha = float(np.arctan(mu))
    return _rotate(normals, alpha), _rotate(normals, -alpha)


@dataclass(frozen=True)
class Contacts:
    """Contacts and cone edges of M candidates in the rows × candidates layout, each (3, M)."""

    x: F64
    y: F64
    e1x: F64
    e1y: F64
    e2x: F64
    e2y: F64

    @classmethod
    def from_arrays(cls, contacts: F64, normals: F64, mu: float) -> Contacts:
        """From (M, 3, 2) contacts and inward normals (the public array form)."""
        e1, e2 = cone_edges(normals, mu)
        rows = [contacts[..., 0], contacts[..., 1], e1[..., 0], e1[..., 1], e2[..., 0], e2[..., 1]]
        return cls(*(np.ascontiguousarray(r.T) for r in rows))

    @classmethod
    def from_candidates(cls, cands: Candidates, mu: float) -> Contacts:
        """Gathered from the contact table and the per-edge cone-edge tables (no recompute)."""
        e1, e2 = cone_edges(cands.edge_normals, mu)
        ids = cands.contact_ids
        edge = ids // cands.points_per_edge
        return cls(
            cands.table[:, 0][ids],
            cands.table[:, 1][ids],
            e1[:, 0][edge],
            e1[:, 1][edge],
            e2[:, 0][edge],
            e2[:, 1][edge],
        )

    def columns(self, lo: int, hi: int) -> Contacts:
        """Candidates lo…hi−1 as views (no copy): each row stays contiguous."""
        return Contacts(*(getattr(self, f.name)[:, lo:hi] for f in fields(self)))

    def take(self, columns: NDArray[np.intp]) -> Contacts:
        """The same contacts for a subset of the candidates."""
        return Contacts(*(np.take(getattr(self, f.name), columns, axis=1) for f in fields(self)))


def signed_area(c: Contacts) -> F64:
    """Signed contact-triangle area (M,) in mm² (A_c is its absolute value)."""
    ux, uy = c.x[1] - c.x[0], c.y[1] - c.y[0]
    wx, wy = c.x[2] - c.x[0], c.y[2] - c.y[0]
    return 0.5 * (ux * wy - uy * wx)


Vec = tuple[F64, F64]


def _in_arc(x: Vec, start: Vec, end: Vec) -> Mask:
    """Whether direction x lies in the arc from ``start`` counter-clockwise to ``end`` (< 180°)."""
    (xx, xy), (sx, sy), (ex, ey) = x, start, end
    return (sx * xy - sy * xx >= -ARC_EPS) & (xx * ey - xy * ex >= -ARC_EPS)


def clipped_cones(c: Contacts, area: F64) -> tuple[NDArray[np.intp], Lines, Contacts]:
    """R as six half-planes (the friction cones after disposition H) where R can be non-empty.

    Disposition H (seed eq. 5.9, read from its prose) clips the friction cone at each contact to
    the triangle's interior angle there; the three clipped cones intersect in R. ``area`` is the
    signed triangle area (M,). R is empty where some cone misses its interior angle or the
    triangle is degenerate; that cheap test runs first, on every candidate, and the lines are then
    built for the survivors only. Returns their columns (k,), their lines (6, k) and their
    contacts (3, k).
    """
    ux, uy = c.x[_NXT] - c.x, c.y[_NXT] - c.y
    wx, wy = c.x[_PRV] - c.x, c.y[_PRV] - c.y
    ccw = area > 0  # interior angle runs counter-clockwise from t_s to t_e
    tsx, tsy = np.where(ccw, ux, wx), np.where(ccw, uy, wy)
    e1, e2, ts = (c.e1x, c.e1y), (c.e2x, c.e2y), (tsx, tsy)
    tex, tey = np.where(ccw, wx, ux), np.where(ccw, wy, uy)
    e2_in = _in_arc(e2, ts, (tex, tey))
    nonempty = (e2_in | _in_arc(ts, e2, e1)).all(axis=0) & (np.abs(area) > AREA_EPS_MM2)
    sel = np.flatnonzero(nonempty)
    c = c.take(sel)
    tsx, tsy, tex, tey, e2_in = (np.take(r, sel, axis=1) for r in (tsx, tsy, tex, tey, e2_in))
    e1_in = _in_arc((c.e1x, c.e1y), (tsx, tsy), (tex, tey))
    lox, loy = np.where(e2_in, c.e2x, tsx), np.where(e2_in, c.e2y, tsy)
    hix, hiy = np.where(e1_in, c.e1x, tex), np.where(e1_in, c.e1y, tey)
    lo_n, hi_n = np.sqrt(lox * lox + loy * loy), np.sqrt(hix * hix + hiy * hiy)
    m = len(sel)
    ax, ay = np.empty((6, m)), np.empty((6, m))
    ax[0::2], ay[0::2] = loy / lo_n, -(lox / lo_n)  # cross(lo, p − C) ≥ 0
    ax[1::2], ay[1::2] = -(hiy / hi_n), hix / hi_n  # cross(p − C, hi) ≥ 0
    px, py = np.repeat(c.x, 2, axis=0), np.repeat(c.y, 2, axis=0)
    return sel, Lines(ax, ay, ax * px + ay * py), c


# The 12 pairs u < w of sides of different cones (sides of one cone meet at its apex).
_PAIRS = np.array(
    [(u, w) for u, w in itertools.combinations(range(6), 2) if u // 2 != w // 2], dtype=np.intp
)
# Row of the ordered pair (h, g) in the stacked (24, M) per-pair arrays: [u-sided; w-sided].
_ORDERED = np.array(
    [
        [
            int(np.flatnonzero((_PAIRS[:, 0] == min(h, g)) & (_PAIRS[:, 1] == max(h, g)))[0])
            + (len(_PAIRS) if h > g else 0)
            for g in range(6)
            if g // 2 != h // 2
        ]
        for h in range(6)
    ],
    dtype=np.intp,
)  # (6, 4)


@dataclass(frozen=True)
class Sides:
    """The side of R on each of the six lines, as an interval of t along it, each (6, M).

    A point of line h at coordinate t is b_h·a_h + t·τ_h, with τ_h = a_h turned by +90°.
    ``valid`` is False where the line does not touch R; ``duplicate`` flags a line that repeats
    an earlier line of the same candidate (two cones clipped by one triangle side), so that a
    side of R is counted once.
    """

    t_lo: F64
    t_hi: F64
    valid: Mask
    duplicate: Mask

    def take(self, columns: NDArray[np.intp]) -> Sides:
        """The same sides for a subset of the candidates."""
        return Sides(*(np.take(getattr(self, f.name), columns, axis=1) for f in fields(self)))


def region_sides(lines: Lines, apex_x: F64, apex_y: F64) -> Sides:
    """The sides of R: each line clipped by the other five (one-dimensional clipping).

    ``apex_x``, ``apex_y`` (3, M) are the contacts. On line h, constraint g reads
    t·c_hg ≤ b_g − b_h·d_hg with c_hg = a_h × a_g and d_hg = a_h·a_g: an upper bound on t where
    c_hg > 0, a lower bound where c_hg < 0, and for a parallel pair (|c| ≤ PARALLEL_SIN) all or
    nothing (dead band). The two sides of one cone need no such test: each is a ray from the apex
    (the lo side starts there, t ≥ t_apex; the hi side ends there, t ≤ t_apex). That leaves the
    12 pairs of sides of different cones; both orders of a pair share c and d, so the work is
    done on (12, M) arrays, and the 24 bounds are gathered into a (6, 4, M) table and reduced.
    This replaces enumerating 15 candidate vertices and their 90 point-in-half-plane tests: R is
    the intersection of the six half-planes and bounded (it lies in the contact triangle), so
    each line's clipped interval is exactly its side of R.
    """
    ax, ay, b = lines.ax, lines.ay, lines.b
    u, w = _PAIRS[:, 0], _PAIRS[:, 1]
    aux, auy, bu = ax[u], ay[u], b[u]
    awx, awy, bw = ax[w], ay[w], b[w]
    c = aux * awy - auy * awx
    d = aux * awx + auy * awy
    n_uw = bw - bu * d  # line u, constraint w: t·c ≤ n_uw
    pos, neg = c > PARALLEL_SIN, c < -PARALLEL_SIN
    parallel = ~(pos | neg)
    inv = 1.0 / np.where(parallel, 1.0, c)
    m, half = ax.shape[1], len(_PAIRS)
    t_all = np.empty((2 * half, m))  # [t on line u from w; t on line w from u]
    np.multiply(n_uw, inv, out=t_all[:half])
    np.multiply(bw, d, out=t_all[half:])  # −n_wu, so that the product is n_wu / (−c)
    t_all[half:] -= bu
    t_all[half:] *= inv
    upper = np.concatenate([pos, neg])[_ORDERED]  # (6, 4, M): c_hg > 0 bounds t from above
    lower = np.concatenate([neg, pos])[_ORDERED]
    t = t_all[_ORDERED]
    t_hi = np.where(upper, t, np.inf).min(axis=1)
    t_lo = np.where(lower, t, -np.inf).max(axis=1)
    # t_apex = τ_h·C with τ_h = a_h turned by +90°: lo sides (even rows) start at their apex,
    # hi sides (odd rows) end there.
    t_apex = np.repeat(apex_y, 2, axis=0) * ax - np.repeat(apex_x, 2, axis=0) * ay
    np.maximum(t_lo[0::2], t_apex[0::2], out=t_lo[0::2])
    np.minimum(t_hi[1::2], t_apex[1::2], out=t_hi[1::2])
    valid = (t_lo <= t_hi) & (t_hi - t_lo < np.inf)  # R is bounded: an infinite side is none
    duplicate = np.zeros((6, m), dtype=bool)
    p, q = np.nonzero(parallel)  # rare: handled on the sparse set
    valid[u[p[n_uw[p, q] < -DEAD_BAND]], q[n_uw[p, q] < -DEAD_BAND]] = False
    n_wu = bu[p, q] - bw[p, q] * d[p, q]  # line w, constraint u: t·(−c) ≤ n_wu
    valid[w[p[n_wu < -DEAD_BAND]], q[n_wu < -DEAD_BAND]] = False
    same = (d[p, q] > 0) & (np.abs(bu[p, q] - bw[p, q]) <= DEAD_BAND)
    duplicate[w[p[same]], q[same]] = True
    return Sides(t_lo, t_hi, valid, duplicate)


def area_centroid(lines: Lines, sides: Sides) -> tuple[F64, F64, F64]:
    """Area (M,) in mm² and area centroid x, y (M,) of R from its sides.

    R is split into one triangle per side, from a point inside (the mean of the sides'
    endpoints) to that side's endpoints; this needs no angular sort of the vertices.
    """
    ax, ay, b = lines.ax, lines.ay, lines.b
    valid = sides.valid
    length = np.where(valid, sides.t_hi - sides.t_lo, 0.0)
    t_sum = np.where(valid, sides.t_hi + sides.t_lo, 0.0)
    mid_x = 2.0 * b * ax - t_sum * ay  # p_lo + p_hi, x
    mid_y = 2.0 * b * ay + t_sum * ax
    weight = valid.astype(np.float64)
    count = np.maximum(2.0 * weight.sum(axis=0), 1.0)
    inner_x = (mid_x * weight).sum(axis=0) / count
    inner_y = (mid_y * weight).sum(axis=0) / count
    height = b - inner_x * ax - inner_y * ay
    part = 0.5 * np.maximum(height, 0.0) * length  # (6, M)
    part[sides.duplicate] = 0.0
    area = part.sum(axis=0)
    mx = ((part * mid_x).sum(axis=0) + area * inner_x) / 3.0
    my = ((part * mid_y).sum(axis=0) + area * inner_y) / 3.0
    positive = area > 0
    safe = np.where(positive, area, 1.0)
    return area, np.where(positive, mx / safe, inner_x), np.where(positive, my / safe, inner_y)


def clearance(lines: Lines, x: F64, y: F64) -> F64:
    """Distance (M,) from each point to the nearest of its six lines (its boundary if inside)."""
    return (lines.b - (x * lines.ax + y * lines.ay)).min(axis=0)


def _triples_of(k: int) -> NDArray[np.intp]:
    return np.array(list(itertools.combinations(range(k), 3)), dtype=np.intp).reshape(-1, 3)


_TRIPLES_OF = {k: _triples_of(k) for k in range(3, 7)}


def _chebyshev_of_lines(ax: F64, ay: F64, b: F64) -> tuple[F64, F64, F64]:
    """Largest circle inside ``ax·x + ay·y ≤ b`` (K, M): radius and centre x, y (M,).

    The LP max r s.t. a_h·p + r ≤ b_h has an optimal vertex where three constraints are tight, so
    its centre is one of the C(K, 3) points p_t equidistant from a triple t of the lines (Cramer's
    rule, as (C(K, 3), M) arrays). Instead of testing each vertex for feasibility and keeping the
    largest feasible r_t, the radius is taken as max_t clearance(p_t), clearance(p) =
    min_h (b_h − a_h·p): every clearance(p_t) is the radius of a circle inside the region (a lower
    bound) and the optimal vertex attains the optimum, so the two agree — without r_t, the
    feasibility masks or the dead band (a vertex outside by ε ≤ DEAD_BAND cannot lift r by ε).
    """
    tri = _TRIPLES_OF[len(ax)]
    i, j, k = tri[:, 0], tri[:, 1], tri[:, 2]
    x0, x1, x2, y0, y1, y2 = ax[i], ax[j], ax[k], ay[i], ay[j], ay[k]
    b0, b1, b2 = b[i], b[j], b[k]
    # Cofactors of the rows [ax, ay, 1]: det = Σ_i ax_i (ay_j − ay_k) over cyclic (i, j, k).
    cx0, cx1, cx2 = y1 - y2, y2 - y0, y0 - y1
    cy0, cy1, cy2 = x2 - x1, x0 - x2, x1 - x0
    det = x0 * cx0 + x1 * cx1 + x2 * cx2
    ok = np.abs(det) > PARALLEL_SIN
    inv = 1.0 / np.where(ok, det, 1.0)
    x = (b0 * cx0 + b1 * cx1 + b2 * cx2) * inv
    y = (b0 * cy0 + b1 * cy1 + b2 * cy2) * inv
    clear = np.where(ok, np.inf, -np.inf)  # singular triples have no centre
    slack, tmp = np.empty(x.shape), np.empty(x.shape)
    for h in range(len(ax)):
        np.multiply(x, ax[h], out=slack)
        np.multiply(y, ay[h], out=tmp)
        slack += tmp
        np.subtract(b[h], slack, out=slack)
        np.minimum(clear, slack, out=clear)
    best = np.argmax(clear, axis=0)[None]
    radius = np.take_along_axis(clear, best, axis=0)[0]
    cx = np.take_along_axis(x, best, axis=0)[0]
    cy = np.take_along_axis(y, best, axis=0)[0]
    return np.where(np.isfinite(radius), np.maximum(radius, 0.0), 0.0), cx, cy


def chebyshev_radius(lines: Lines, sides: Sides | None = None) -> tuple[F64, F64, F64]:
    """Largest inscribed circle of each R: radius (M,) and centre x, y (M,), exactly.

    Without ``sides`` the LP runs over all six lines (20 triples). With them, only the lines that
    carry a side of R (valid, not a duplicate) enter: the others are redundant constraints — R
    is the intersection of its sides' half-planes — so the optimum is the same, but R has only
    3–4 sides for most candidates, i.e. 1–4 triples instead of 20. Candidates are grouped by their
    number k of sides and each group is solved on its own (k, M_k) arrays, the kept lines in
    their original order (so each triple's arithmetic is unchanged). An empty R gives 0.
    """
    if sides is None:
        return _chebyshev_of_lines(lines.ax, lines.ay, lines.b)
    m = lines.ax.shape[1]
    radius, cx, cy = np.zeros(m), np.zeros(m), np.zeros(m)
    kept = sides.valid & ~sides.duplicate
    count = kept.sum(axis=0)
    for k in range(3, 7):
        cols = np.flatnonzero(count == k)
        if len(cols) == 0:
            continue
        rows = np.argsort(~kept[:, cols], axis=0, kind="stable")[:k]  # kept lines first, in order
        sub = lines.take(cols)
        ax, ay, b = (np.take_along_axis(r, rows, axis=0) for r in (sub.ax, sub.ay, sub.b))
        radius[cols], cx[cols], cy[cols] = _chebyshev_of_lines(ax, ay, b)
    rest = np.flatnonzero(count < 3)  # degenerate R (a sliver with coincident sides): all lines
    if len(rest):
        sub = lines.take(rest)
        radius[rest], cx[rest], cy[rest] = _chebyshev_of_lines(sub.ax, sub.ay, sub.b)
    return radius, cx, cy


_WRENCH_PAIRS = np.array(list(itertools.combinations(range(6), 2)), dtype=np.intp)  # 15


def wrench_closure(c: Contacts) -> Mask:
    """Exact 2-D force closure (M,): the six primitive wrenches positively span R³.

    Wrenches (f_x, f_y, τ/L) of both cone edges at each contact (rows e_1 of contacts 0–2, then
    e_2), with the torque taken about the contact centroid and scaled by the triangle's size L for
    conditioning. They positively span R³ iff no direction d ≠ 0 has d·w ≤ 0 for all six; such a
    d, if one exists, can be chosen normal to two of them, so the 15 pairwise cross products are
    the only candidates to try. The six dot products are folded into running max / min arrays
    (15, M) in place instead of materialising a (15, 6, M) array.
    """
    fx = np.concatenate([c.e1x, c.e2x])
    fy = np.concatenate([c.e1y, c.e2y])
    relx = c.x - (c.x[0] + c.x[1] + c.x[2]) / 3.0
    rely = c.y - (c.y[0] + c.y[1] + c.y[2]) / 3.0
    size = np.sqrt(relx * relx + rely * rely).max(axis=0)
    scale = np.where(size > 0, size, 1.0)
    relx, rely = relx / scale, rely / scale
    relx, rely = np.concatenate([relx, relx]), np.concatenate([rely, rely])
    w0, w1, w2 = fx, fy, relx * fy - rely * fx  # (6, M)
    p, q = _WRENCH_PAIRS[:, 0], _WRENCH_PAIRS[:, 1]
    dx = w1[p] * w2[q] - w2[p] * w1[q]
    dy = w2[p] * w0[q] - w0[p] * w2[q]
    dz = w0[p] * w1[q] - w1[p] * w0[q]
    norm = np.sqrt(dx * dx + dy * dy + dz * dz)
    valid = norm > PARALLEL_SIN
    inv = 1.0 / np.where(valid, norm, 1.0)
    dx *= inv
    dy *= inv
    dz *= inv
    s_max = np.full(dx.shape, -np.inf)
    s_min = np.full(dx.shape, np.inf)
    s, tmp = np.empty(dx.shape), np.empty(dx.shape)
    for i in range(6):
        np.multiply(dx, w0[i], out=s)
        np.multiply(dy, w1[i], out=tmp)
        s += tmp
        np.multiply(dz, w2[i], out=tmp)
        s += tmp
        np.maximum(s_max, s, out=s_max)
        np.minimum(s_min, s, out=s_min)
    separating = valid & ((s_max <= DEAD_BAND) | (s_min >= -DEAD_BAND))
    result: Mask = valid.any(axis=0) & ~separating.any(axis=0)
    return result


CONFINED_MARGIN_RAD = 1e-6
"""Forces count as confined to a half-plane when their widest angular gap exceeds π by this."""


def forces_confined(normals: F64, mu: float) -> Mask:
    """Per edge triple (T, 3, 2 normals): all six cone edges lie in one open half-plane.

    Then no combination of contact forces can push the object along the half-plane's normal, so
    none of the triple's candidates is force-closed, wherever the contacts sit on the edges: the
    wrench test for them is skipped. The widest gap between consecutive cone-edge angles must
    exceed π by :data:`CONFINED_MARGIN_RAD`, which makes the separating direction (f, 0) beat the
    wrench test's dead band by orders of magnitude, so the skip cannot change its verdict.
    """
    e1, e2 = cone_edges(normals, mu)
    f = np.concatenate([e1, e2], axis=1)  # (T, 6, 2)
    ang = np.sort(np.arctan2(f[..., 1], f[..., 0]), axis=1)
    gaps = np.diff(np.concatenate([ang, ang[:, :1] + 2 * np.pi], axis=1), axis=1)
    result: Mask = gaps.max(axis=1) > np.pi + CONFINED_MARGIN_RAD
    return result


def wrench_force_closure(contacts: F64, normals: F64, mu: float) -> Mask:
    """:func:`wrench_closure` for (M, 3, 2) contacts and inward normals (the public form)."""
    return wrench_closure(Contacts.from_arrays(contacts, normals, mu))


def region_polygon(contacts: F64, normals: F64, mu: float) -> F64:
    """The vertices (k, 2) of one candidate's R, counter-clockwise, deduplicated (for drawing).

    ``contacts`` and ``normals`` are (3, 2); an empty R gives a (0, 2) array.
    """
    c = Contacts.from_arrays(contacts[None], normals[None], mu)
    sel, lines, c = clipped_cones(c, signed_area(c))
    if len(sel) == 0:
        return np.zeros((0, 2))
    sd = region_sides(lines, c.x, c.y)
    h = np.flatnonzero(sd.valid[:, 0])
    ax, ay, off = lines.ax[h, 0], lines.ay[h, 0], lines.b[h, 0]
    t = np.concatenate([sd.t_lo[h, 0], sd.t_hi[h, 0]])
    ax, ay, off = np.tile(ax, 2), np.tile(ay, 2), np.tile(off, 2)
    p = np.stack([off * ax - t * ay, off * ay + t * ax], axis=-1)
    if len(p) == 0:
        return np.zeros((0, 2))
    centre = p.mean(axis=0)
    p = p[np.argsort(np.arctan2(p[:, 1] - centre[1], p[:, 0] - centre[0]))]
    keep = np.ones(len(p), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9
    return p[keep]
