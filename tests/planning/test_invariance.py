"""Results do not depend on the starting vertex, the orientation, a rotation or a translation."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from host_sdk.services.planning import SEED_EXAMPLE_POLYGON_MM, plan_grasps

from .test_oracle_agreement import random_convex_polygon


def _stats(poly, mode):
    r = plan_grasps(poly, 0.6, 4, mode)
    return r.summary(), np.sort(r.evaluation.r_n[r.order])


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(4, 6),
    shift=st.integers(0, 5),
    angle=st.floats(0, 2 * math.pi),
    offset=st.tuples(st.floats(-500, 500), st.floats(-500, 500)),
    mode=st.sampled_from(["reproduction", "exact"]),
)
def test_rigid_motion_and_relabelling_do_not_change_results(seed, n, shift, angle, offset, mode):
    poly = random_convex_polygon(np.random.default_rng(seed), n)
    base_summary, base_r = _stats(poly, mode)
    c, s = math.cos(angle), math.sin(angle)
    moved = poly @ np.array([[c, s], [-s, c]]) + np.array(offset)
    moved = np.roll(moved, shift % n, axis=0)
    for variant in (moved, moved[::-1]):
        summary, r = _stats(variant, mode)
        assert summary == {**base_summary, "max_r_n_mm": summary["max_r_n_mm"]}
        assert np.allclose(r, base_r, atol=1e-7)


def test_seed_example_rotated_a_quarter_turn_and_relabelled(seed_reproduction):
    poly = np.array(SEED_EXAMPLE_POLYGON_MM)
    turned = np.roll(np.stack([-poly[:, 1], poly[:, 0]], axis=1), 2, axis=0)
    r = plan_grasps(turned, 0.55, 10, "reproduction")
    assert r.summary() == {**seed_reproduction.summary(), "max_r_n_mm": r.max_r_n_mm}
    assert abs(r.max_r_n_mm - seed_reproduction.max_r_n_mm) < 1e-9
