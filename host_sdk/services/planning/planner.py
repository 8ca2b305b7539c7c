"""The analytic three-finger grasp planner of seed chapter 5 (algorithm 4), vectorised in numpy.

Two modes (planner-notes.md):

``"reproduction"``
    The chapter's test as it reads (algorithms 1 and 2 with disposition H): a candidate is
    force-closed when R — the contact triangle ∩ the three forward friction cones — has a non-empty
    interior; r_n is the distance from R's area centroid to its boundary. This is the reading that
    reproduces the printed statistics of seed 5.3.
``"exact"`` (default)
    Force closure by the exact wrench-space test (the six primitive wrenches positively span R³)
    and r_n as R's true largest inscribed circle (Chebyshev centre). Force-closed plans whose R is
    empty get quality 0 (r_n = A_n = 0).

Plans are ranked by (r_n, A_n, A_c), descending (seed 5.1.2); each is then given the first finger
assignment whose joint values (eq. 5.13 / 5.14) lie within the joint limits.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from host_sdk.services.planning import geometry
from host_sdk.services.planning.errors import PlanningInputError, TooManyCandidates
from host_sdk.services.planning.hand import DORAHAND_3F, HandDimensions
from host_sdk.services.planning.joints import solve_joints
from host_sdk.services.planning.polygon import validate_polygon

F64 = NDArray[np.float64]
Mode = Literal["reproduction", "exact"]
MODES: tuple[Mode, ...] = ("reproduction", "exact")

R_N_THRESHOLDS_MM = (1, 2, 5)
"""The r_n thresholds the seed's statistics count plans above (seed 5.3)."""

MAX_CANDIDATES = 2_000_000
"""Largest search accepted (C(n,3)·num³ candidates); an assumption sized for a few hundred MB."""

CHUNK = 4096
"""Candidates evaluated per numpy pass (bounds the temporaries to a few tens of MB)."""

FINGER_NAMES = ("left", "right", "middle")
"""Finger 1, 2, 3 of eq. 5.10–5.12: finger 1 = left, finger 2 = right (assumed), 3 = thumb."""

ASSIGNMENTS: tuple[tuple[int, ...], ...] = tuple(itertools.permutations(range(3)))
"""Finger assignments tried in this order: entry p puts candidate contact p[f] under finger f."""

INTERIOR_SURE_MM = 1e-4
"""Exact mode: an R holding a disc of this radius (mm) is force-closed without the wrench test."""

_JOINT_BLOCK = 64


@dataclass(frozen=True)
class Joints:
    """The eight values of seed 5.2: palm position (mm) and yaw θ0, palm rotations θ00/θ01, and
    joint 0 of fingers 1, 2 and the thumb (°)."""

    x0_mm: float
    y0_mm: float
    theta0_deg: float
    theta00_deg: float
    theta01_deg: float
    theta10_deg: float
    theta20_deg: float
    theta30_deg: float

    def as_dict(self) -> dict[str, float]:
        """JSON form: ``{"x0_mm": …, …, "theta30_deg": …}``."""
        return {k: float(v) for k, v in self.__dict__.items()}


@dataclass(frozen=True)
class GraspPlan:
    """One force-closed plan, with its contacts in finger order when a reachable assignment exists.

    ``contacts_mm`` / ``normals`` / ``edges``: per contact (normals inward, unit). ``fingers``: the
    finger taking each contact ("left", "right", "middle"). ``joints`` is None when no assignment is
    within the joint limits (then contacts keep the candidate order and ``fingers`` is empty).
    ``tip_error_mm``: each fingertip's distance from its contact by eq. 5.10–5.12.
    """

    rank: int
    candidate: int
    contacts_mm: tuple[tuple[float, float], ...]
    normals: tuple[tuple[float, float], ...]
    edges: tuple[int, ...]
    fingers: tuple[str, ...]
    r_n_mm: float
    A_n_mm2: float
    A_c_mm2: float
    mu: float
    joints: Joints | None
    tip_error_mm: tuple[float, ...] | None

    @property
    def reachable(self) -> bool:
        """Whether the hand can take this plan within its joint limits."""
        return self.joints is not None

    def congruence_key(self) -> tuple[float, ...]:
        """What a mirrored or rotated copy of this grasp shares with it: its scores and its
        contact triangle's sides (sorted), rounded to 0.01 mm (mm²)."""
        pts = self.contacts_mm
        sides = sorted(
            math.dist(pts[i], pts[j]) for i in range(len(pts)) for j in range(i + 1, len(pts))
        )
        return tuple(round(v, 2) for v in (self.r_n_mm, self.A_n_mm2, self.A_c_mm2, *sides))

    def region_mm(self) -> list[tuple[float, float]]:
        """The vertices of the region R (counter-clockwise, mm); empty when R is empty."""
        poly = geometry.region_polygon(np.array(self.contacts_mm), np.array(self.normals), self.mu)
        return [(float(x), float(y)) for x, y in poly]

    def as_dict(self) -> dict[str, object]:
        """JSON form of the plan (the CLI's ``plans`` entries)."""
        return {
            "rank": self.rank,
            "contacts_mm": [list(p) for p in self.contacts_mm],
            "normals": [list(n) for n in self.normals],
            "edges": list(self.edges),
            "fingers": list(self.fingers),
            "r_n_mm": self.r_n_mm,
            "A_n_mm2": self.A_n_mm2,
            "A_c_mm2": self.A_c_mm2,
            "joints": None if self.joints is None else self.joints.as_dict(),
            "tip_error_mm": None if self.tip_error_mm is None else list(self.tip_error_mm),
        }


@dataclass(frozen=True)
class CandidateEvaluation:
    """Per-candidate outcome (M,): force-closure flag, r_n (mm), A_n and A_c (mm²)."""

    candidates: geometry.Candidates
    force_closure: NDArray[np.bool_]
    r_n: F64
    A_n: F64
    A_c: F64


def _check_inputs(mu: float, points_per_edge: int, mode: str) -> None:
    if mode not in MODES:
        raise PlanningInputError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    if not (isinstance(mu, int | float) and math.isfinite(mu) and mu > 0):
        raise PlanningInputError(f"the friction coefficient μ must be a number > 0, got {mu!r}")
    if isinstance(points_per_edge, bool) or not isinstance(points_per_edge, int | np.integer):
        raise PlanningInputError(f"points per edge must be an integer, got {points_per_edge!r}")
    if points_per_edge < 1:
        raise PlanningInputError(f"points per edge must be ≥ 1, got {points_per_edge}")


def evaluate_candidates(
    vertices: Iterable[Sequence[float]] | F64,
    mu: float,
    points_per_edge: int,
    mode: Mode = "exact",
    *,
    max_candidates: int = MAX_CANDIDATES,
) -> CandidateEvaluation:
    """Build every candidate of the search and test and score each (no ranking, no joints)."""
    _check_inputs(mu, points_per_edge, mode)
    v = validate_polygon(vertices)
    n = len(v)
    count = math.comb(n, 3) * points_per_edge**3
    if count > max_candidates:
        raise TooManyCandidates(
            f"{n} edges × {points_per_edge} points per edge make {count:,} candidates "
            f"(limit {max_candidates:,}): simplify the outline (e.g. cv2.approxPolyDP) or use "
            "fewer points per edge"
        )
    cands = geometry.build_candidates(v, points_per_edge)
    m = len(cands)
    fc = np.zeros(m, dtype=bool)
    r_n = np.zeros(m)
    a_n = np.zeros(m)
    a_c = np.zeros(m)
    everyone = geometry.Contacts.from_candidates(cands, mu)
    # Exact mode: triples whose forces all lie in one half-plane are never force-closed.
    confined = geometry.forces_confined(cands.edge_normals[cands.triples], mu)
    hopeless = np.repeat(confined, points_per_edge**3)
    for lo in range(0, m, CHUNK):
        c = everyone.columns(lo, min(lo + CHUNK, m))
        k = len(c.x[0])
        area = geometry.signed_area(c)
        a_c[lo : lo + k] = np.abs(area)
        # Only candidates whose R can be non-empty go on to the sides of R.
        sel, ls, cs = geometry.clipped_cones(c, area)
        sd = geometry.region_sides(ls, cs.x, cs.y)
        region, gx, gy = geometry.area_centroid(ls, sd)
        inside = np.flatnonzero(region > geometry.AREA_EPS_MM2)
        idx = sel[inside]
        if mode == "reproduction":
            fc[lo + idx] = True
            a_n[lo + idx] = region[inside]
            r_n[lo + idx] = geometry.clearance(ls, gx, gy)[inside]
            continue
        radius = geometry.chebyshev_radius(ls.take(inside), sd.take(inside))[0]
        # An R with an interior point makes the grasp force-closed (the chapter's test is
        # sufficient, planner-notes.md): forces through a point of R, inside every cone, balance
        # any wrench. Where R holds a disc of radius > INTERIOR_SURE_MM that margin dwarfs the
        # wrench test's dead band, so the test is skipped there; everywhere else it is run.
        closed = np.zeros(k, dtype=bool)
        closed[idx[radius > INTERIOR_SURE_MM]] = True
        test = np.flatnonzero(~closed & ~hopeless[lo : lo + k])
        closed[test] = geometry.wrench_closure(c.take(test))
        fc[lo : lo + k] = closed
        scored = closed[idx]
        a_n[lo + idx[scored]] = region[inside][scored]
        r_n[lo + idx[scored]] = radius[scored]
    return CandidateEvaluation(cands, fc, r_n, a_n, a_c)


@dataclass
class PlanningResult:
    """The ranked plans of one search and the seed's summary statistics.

    ``order`` holds the candidate indices of the force-closed plans, best first. Joint values are
    solved lazily, in rank order, as plans are asked for.
    """

    mode: Mode
    mu: float
    points_per_edge: int
    vertices: F64
    hand: HandDimensions
    evaluation: CandidateEvaluation
    order: NDArray[np.intp]
    _joint_blocks: dict[int, tuple[F64, NDArray[np.intp], F64]] = field(
        default_factory=dict, repr=False
    )

    @property
    def candidates(self) -> int:
        """Number of candidate plans searched."""
        return len(self.evaluation.candidates)

    @property
    def force_closure(self) -> int:
        """Number of force-closed plans."""
        return len(self.order)

    @property
    def r_n_above_mm(self) -> dict[int, int]:
        """Plans with r_n strictly above 1, 2 and 5 mm (the seed's statistics)."""
        r = self.evaluation.r_n[self.order]
        return {t: int((r > t).sum()) for t in R_N_THRESHOLDS_MM}

    @property
    def max_r_n_mm(self) -> float:
        """The largest r_n (mm), 0 when no plan is force-closed."""
        return float(self.evaluation.r_n[self.order[0]]) if len(self.order) else 0.0

    def _joint_block(self, block: int) -> tuple[F64, NDArray[np.intp], F64]:
        """Joint values (k, 8), assignment index (k,; −1 if none) and tip errors of one block.

        All six finger assignments of the block's k plans are solved in one vectorised call on a
        (6·k) stack, and each plan takes the first feasible assignment in :data:`ASSIGNMENTS`.
        """
        if block not in self._joint_blocks:
            idx = self.order[block * _JOINT_BLOCK : (block + 1) * _JOINT_BLOCK]
            cands = self.evaluation.candidates
            ids = cands.contact_ids[:, idx].T  # (k, 3): only the block's contacts are gathered
            perms = np.array(ASSIGNMENTS)[:, None, :]  # (6, 1, 3)
            stacked = np.take_along_axis(ids[None], perms, axis=2).reshape(-1, 3)
            edges = stacked // cands.points_per_edge
            sol = solve_joints(cands.table[stacked], cands.edge_normals[edges], self.hand)
            k = len(idx)
            feasible = sol.feasible.reshape(len(ASSIGNMENTS), k)
            found = np.any(feasible, axis=0, keepdims=True)[0]
            first = np.argmax(feasible, axis=0)
            pick = first * k + np.arange(k)
            values = np.where(found[:, None], sol.values[pick], np.nan)
            errors = np.where(found[:, None], sol.tip_error_mm[pick], np.nan)
            chosen = np.where(found, first, -1).astype(np.intp)
            self._joint_blocks[block] = (values, chosen, errors)
        return self._joint_blocks[block]

    def plan(self, rank: int) -> GraspPlan:
        """The plan of the given rank (0 = best r_n)."""
        if not 0 <= rank < len(self.order):
            raise IndexError(f"rank {rank} out of range: {len(self.order)} force-closed plans")
        values, chosen, errors = self._joint_block(rank // _JOINT_BLOCK)
        j = rank % _JOINT_BLOCK
        cand = int(self.order[rank])
        ev = self.evaluation
        perm: list[int] = list(ASSIGNMENTS[chosen[j]]) if chosen[j] >= 0 else [0, 1, 2]
        ids = ev.candidates.contact_ids[perm, cand]
        edges = ids // ev.candidates.points_per_edge
        contacts = ev.candidates.table[ids]
        normals = ev.candidates.edge_normals[edges]
        reachable = chosen[j] >= 0
        return GraspPlan(
            rank=rank,
            candidate=cand,
            contacts_mm=tuple((float(x), float(y)) for x, y in contacts),
            normals=tuple((float(x), float(y)) for x, y in normals),
            edges=tuple(int(e) for e in edges),
            fingers=FINGER_NAMES if reachable else (),
            r_n_mm=float(ev.r_n[cand]),
            A_n_mm2=float(ev.A_n[cand]),
            A_c_mm2=float(ev.A_c[cand]),
            mu=self.mu,
            joints=Joints(*(float(x) for x in values[j])) if reachable else None,
            tip_error_mm=tuple(float(e) for e in errors[j]) if reachable else None,
        )

    def plans(
        self, top: int | None = None, *, reachable_only: bool = False, distinct: bool = False
    ) -> list[GraspPlan]:
        """The best ``top`` plans (all when None), optionally only those the hand can take.

        ``distinct``: list once plans that are the same grasp mirrored or rotated — on a
        symmetric outline they score alike (:meth:`GraspPlan.congruence_key`).
        """
        out: list[GraspPlan] = []
        seen: set[tuple[float, ...]] = set()
        limit = len(self.order) if top is None else top
        for rank in range(len(self.order)):
            if len(out) >= limit:
                break
            if reachable_only:
                _, chosen, _ = self._joint_block(rank // _JOINT_BLOCK)
                if chosen[rank % _JOINT_BLOCK] < 0:
                    continue
            plan = self.plan(rank)
            if distinct:
                key = plan.congruence_key()
                if key in seen:
                    continue
                seen.add(key)
            out.append(plan)
        return out

    @property
    def best(self) -> GraspPlan | None:
        """The first plan in rank order that the hand can take (seed algorithm 4's output)."""
        found = self.plans(1, reachable_only=True)
        return found[0] if found else None

    def summary(self) -> dict[str, object]:
        """The seed's statistics: candidates, force-closure, counts above 1/2/5 mm, largest r_n."""
        return {
            "mode": self.mode,
            "candidates": self.candidates,
            "force_closure": self.force_closure,
            "r_n_above_mm": {str(k): v for k, v in self.r_n_above_mm.items()},
            "max_r_n_mm": self.max_r_n_mm,
        }

    def to_json_dict(self, top: int = 5, *, reachable_only: bool = True) -> dict[str, object]:
        """The CLI's ``--json`` object: the summary and the ``top`` best plans."""
        out = self.summary()
        out["mu"] = self.mu
        out["points_per_edge"] = self.points_per_edge
        out["plans"] = [p.as_dict() for p in self.plans(top, reachable_only=reachable_only)]
        return out


def rank_order(r_n: F64, a_n: F64, a_c: F64) -> NDArray[np.intp]:
    """Indices sorting plans by (r_n, A_n, A_c) descending, ties kept in index order (seed 5.1.2).

    The same order as ``np.lexsort((-a_c, -a_n, -r_n))``, about 4× faster: one stable sort on
    r_n, then a lexsort of only the runs of equal r_n (few: r_n is a continuous quantity).
    """
    order = np.argsort(-r_n, kind="stable")
    r = r_n[order]
    tied = np.zeros(len(r), dtype=bool)
    same = r[1:] == r[:-1]
    tied[1:] |= same
    tied[:-1] |= same
    if tied.any():
        pos = np.flatnonzero(tied)
        run = np.cumsum(np.concatenate([[True], ~same])[pos])  # run number, ascending
        members = order[pos]
        order[pos] = members[np.lexsort((-a_c[members], -a_n[members], run))]
    return order


def plan_grasps(
    polygon: Iterable[Sequence[float]] | F64,
    mu: float = 0.55,
    points_per_edge: int = 10,
    mode: Mode = "exact",
    hand: HandDimensions = DORAHAND_3F,
    *,
    max_candidates: int = MAX_CANDIDATES,
) -> PlanningResult:
    """Plan three-finger grasps on a top-view outline (mm), best first (seed algorithm 4).

    ``polygon``: at least three vertices, a simple polygon in either orientation (see
    :func:`~host_sdk.services.planning.polygon.validate_polygon`). ``mu``: Coulomb friction
    coefficient (the seed uses 0.55). ``points_per_edge``: contacts at i/num of each edge, i < num.
    Raises a :class:`ValueError` subclass on bad input.
    """
    ev = evaluate_candidates(polygon, mu, points_per_edge, mode, max_candidates=max_candidates)
    fc_idx = np.flatnonzero(ev.force_closure)
    order = fc_idx[rank_order(ev.r_n[fc_idx], ev.A_n[fc_idx], ev.A_c[fc_idx])]
    result = PlanningResult(
        mode=mode,
        mu=float(mu),
        points_per_edge=int(points_per_edge),
        vertices=validate_polygon(polygon),
        hand=hand,
        evaluation=ev,
        order=order,
    )
    _ = result.best  # algorithm 4 ends by finding the first reachable plan
    return result
