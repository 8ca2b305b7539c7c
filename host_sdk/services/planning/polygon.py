"""The object outline: parsing and validation of a top-view polygon in mm (seed 5.3).

The planner accepts any *simple* polygon (no two edges cross or touch except neighbours at their
shared vertex), convex or concave, given clockwise or counter-clockwise. It is returned
counter-clockwise, so that each edge's inward normal is its direction turned by +90° (seed eq. 5.2's
contact normal). Concave outlines are planned edge by edge exactly as the chapter does: contacts are
placed on any three edges and the test is the same; nothing checks that a fingertip can reach a
contact inside a notch without crossing the outline (see docs/planning.md).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import NDArray

from host_sdk.services.planning.errors import (
    DegeneratePolygon,
    PolygonError,
    SelfIntersectingPolygon,
    TooFewVertices,
)

MIN_EDGE_MM = 1e-6
"""Edges shorter than this (mm) are rejected as zero-length (duplicate vertices)."""


def parse_polygon(text: str) -> list[tuple[float, float]]:
    """Parse ``"x,y x,y ..."`` (mm; separated by spaces or ``;``) into vertex tuples."""
    vertices: list[tuple[float, float]] = []
    for token in text.replace(";", " ").split():
        parts = token.split(",")
        if len(parts) != 2:
            raise PolygonError(f"vertex {token!r} is not of the form x,y (two numbers, mm)")
        try:
            vertices.append((float(parts[0]), float(parts[1])))
        except ValueError:
            raise PolygonError(
                f"vertex {token!r} is not of the form x,y (two numbers, mm)"
            ) from None
    return vertices


def signed_area(vertices: NDArray[np.float64]) -> float:
    """Shoelace area in mm², positive for counter-clockwise vertices."""
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def _cross(
    ax: NDArray[np.float64],
    ay: NDArray[np.float64],
    bx: NDArray[np.float64],
    by: NDArray[np.float64],
) -> NDArray[np.float64]:
    return ax * by - ay * bx


def _check_simple(v: NDArray[np.float64]) -> None:
    """Raise SelfIntersectingPolygon if two non-adjacent edges meet or neighbours fold back."""
    n = len(v)
    p, q = v, np.roll(v, -1, axis=0)
    d = q - p
    # Neighbouring edges may only share their common vertex: reject a fold-back (spike).
    nxt = np.roll(d, -1, axis=0)
    cross_next = _cross(d[:, 0], d[:, 1], nxt[:, 0], nxt[:, 1])
    dot_next = (d * nxt).sum(axis=1)
    scale = np.linalg.norm(d, axis=1) * np.linalg.norm(nxt, axis=1)
    spike = (np.abs(cross_next) <= 1e-12 * scale) & (dot_next < 0)
    if spike.any():
        i = int(np.argmax(spike))
        raise SelfIntersectingPolygon(
            f"edges {i} and {(i + 1) % n} fold back on each other at vertex {(i + 1) % n} "
            f"({v[(i + 1) % n, 0]:g}, {v[(i + 1) % n, 1]:g}): the outline is not simple"
        )
    if n < 4:
        return
    ii, jj = np.triu_indices(n, k=2)
    keep = ~((ii == 0) & (jj == n - 1))  # first and last edge are neighbours
    i, j = ii[keep], jj[keep]
    pi, di, pj, dj = p[i], d[i], p[j], d[j]
    r = pj - pi
    o1 = _cross(di[:, 0], di[:, 1], r[:, 0], r[:, 1])
    o2 = _cross(di[:, 0], di[:, 1], (q[j] - pi)[:, 0], (q[j] - pi)[:, 1])
    o3 = _cross(dj[:, 0], dj[:, 1], (pi - pj)[:, 0], (pi - pj)[:, 1])
    o4 = _cross(dj[:, 0], dj[:, 1], (q[i] - pj)[:, 0], (q[i] - pj)[:, 1])
    tol = 1e-12 * float(np.abs(v).max() + 1.0) ** 2
    proper = (o1 * o2 < -tol) & (o3 * o4 < -tol)

    def on_segment(
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        c: NDArray[np.float64],
        o: NDArray[np.float64],
    ) -> NDArray[np.bool_]:
        lo, hi = np.minimum(a, b) - 1e-9, np.maximum(a, b) + 1e-9
        return (np.abs(o) <= tol) & (c >= lo).all(axis=1) & (c <= hi).all(axis=1)

    touch = (
        on_segment(pi, q[i], pj, o1)
        | on_segment(pi, q[i], q[j], o2)
        | on_segment(pj, q[j], pi, o3)
        | on_segment(pj, q[j], q[i], o4)
    )
    bad = proper | touch
    if bad.any():
        k = int(np.argmax(bad))
        raise SelfIntersectingPolygon(
            f"edges {int(i[k])} and {int(j[k])} of the outline cross or touch: the outline must be "
            "a simple polygon (its vertices in order along the boundary, no figure-eight)"
        )


def validate_polygon(
    vertices: Iterable[Sequence[float]] | NDArray[np.float64],
) -> NDArray[np.float64]:
    """Check an outline and return it as a counter-clockwise ``(n, 2)`` float array in mm.

    Raises a :class:`PolygonError` subclass with a message saying what is wrong: fewer than three
    vertices, a non-finite coordinate, a repeated vertex (zero-length edge), no area, or a
    self-intersection. A closing vertex equal to the first one is dropped.
    """
    try:
        v = np.array([tuple(p) for p in vertices], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise PolygonError(f"the outline must be a sequence of (x, y) pairs in mm: {exc}") from None
    if v.ndim != 2 or (len(v) and v.shape[1] != 2):
        raise PolygonError("the outline must be a sequence of (x, y) pairs in mm")
    if not np.isfinite(v).all():
        raise DegeneratePolygon("the outline has a non-finite coordinate (nan or inf)")
    if len(v) >= 2 and np.linalg.norm(v[0] - v[-1]) < MIN_EDGE_MM:
        v = v[:-1]  # a closed ring given with its first vertex repeated at the end
    if len(v) < 3:
        raise TooFewVertices(f"the outline needs at least 3 vertices, got {len(v)}")
    lengths = np.linalg.norm(np.roll(v, -1, axis=0) - v, axis=1)
    if (lengths < MIN_EDGE_MM).any():
        k = int(np.argmax(lengths < MIN_EDGE_MM))
        raise DegeneratePolygon(
            f"vertices {k} and {(k + 1) % len(v)} coincide ({v[k, 0]:g}, {v[k, 1]:g}): "
            "remove the duplicate"
        )
    _check_simple(v)
    area = signed_area(v)
    if abs(area) < 1e-9 * float(lengths.sum()) ** 2:
        raise DegeneratePolygon("the outline encloses no area (all vertices on one line)")
    return v if area > 0 else v[::-1].copy()
