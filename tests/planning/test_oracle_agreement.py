"""The vectorised planner against the pure-Python oracle, candidate by candidate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from host_sdk.services.planning import evaluate_candidates, oracle, plan_grasps
from host_sdk.services.planning.geometry import cone_edges, wrench_force_closure


def random_convex_polygon(rng: np.random.Generator, n: int, radius: float = 30.0) -> np.ndarray:
    """Vertices on an ellipse at jittered, increasing angles: convex and counter-clockwise."""
    angles = (np.arange(n) + rng.uniform(-0.35, 0.35, n)) * 2 * math.pi / n
    ax, ay = radius * rng.uniform(0.5, 1.0, 2)
    pts = np.stack([ax * np.cos(angles), ay * np.sin(angles)], axis=1)
    return pts + rng.uniform(-50, 50, 2)


CASES = [
    (seed, n, mu)
    for seed, (n, mu) in enumerate([(4, 0.3), (5, 0.55), (6, 0.8), (5, 1.2), (6, 0.2), (4, 0.55)])
]


@pytest.mark.parametrize(("seed", "n", "mu"), CASES)
@pytest.mark.parametrize("mode", ["reproduction", "exact"])
def test_vectorised_agrees_with_oracle_plan_by_plan(seed: int, n: int, mu: float, mode: str):
    rng = np.random.default_rng(seed)
    poly = random_convex_polygon(rng, n)
    ev = evaluate_candidates(poly, mu, 5, mode)  # type: ignore[arg-type]
    ref = oracle.evaluate(poly.tolist(), mu, 5, mode)
    assert len(ref) == len(ev.candidates)
    fc = np.array([c.force_closure for c in ref])
    assert fc.any()
    assert (fc == ev.force_closure).all()
    assert np.allclose([c.contacts for c in ref], ev.candidates.contacts, atol=1e-12)
    assert np.abs(np.array([c.r_n for c in ref]) - ev.r_n).max() <= 1e-9
    assert np.abs(np.array([c.A_n for c in ref]) - ev.A_n).max() <= 1e-9


def test_wrench_test_agrees_with_a_linear_program():
    """Positive spanning ⇔ Σλw = 0 has a solution with every λ ≥ 1 (scaled strict positivity)."""
    rng = np.random.default_rng(7)
    poly = random_convex_polygon(rng, 6)
    ev = evaluate_candidates(poly, 0.5, 4, "exact")
    pick = rng.choice(len(ev.candidates), 150, replace=False)
    c, nrm = ev.candidates.contacts[pick], ev.candidates.normals[pick]
    ours = wrench_force_closure(c, nrm, 0.5)
    e1, e2 = cone_edges(nrm, 0.5)
    agree = 0
    for m in range(len(pick)):
        w = []
        for k in range(3):
            for e in (e1[m, k], e2[m, k]):
                rel = c[m, k] - c[m].mean(axis=0)
                w.append([e[0], e[1], rel[0] * e[1] - rel[1] * e[0]])
        a = np.array(w).T
        res = linprog(np.zeros(6), A_eq=a, b_eq=np.zeros(3), bounds=[(1, None)] * 6, method="highs")
        lp = res.status == 0 and np.linalg.matrix_rank(a) == 3
        agree += lp == ours[m]
    assert agree == len(pick)


def test_oracle_ranking_matches(seed_exact):
    from host_sdk.services.planning import SEED_EXAMPLE_POLYGON_MM

    ref = oracle.ranked(oracle.evaluate(SEED_EXAMPLE_POLYGON_MM, 0.55, 10, "exact"))
    assert len(ref) == seed_exact.force_closure
    r_ours = seed_exact.evaluation.r_n[seed_exact.order]
    assert np.abs(np.array([c.r_n for c in ref]) - r_ours).max() <= 1e-9
    assert (
        oracle.summary(oracle.evaluate(SEED_EXAMPLE_POLYGON_MM, 0.55, 3, "exact"))["candidates"]
        == plan_grasps(SEED_EXAMPLE_POLYGON_MM, 0.55, 3).candidates
    )
