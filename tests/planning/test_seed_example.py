"""The seed's worked example (seed 5.3) in both modes, against planner-notes.md."""

from __future__ import annotations

import numpy as np

from host_sdk.services.planning import PlanningResult


def test_reproduction_mode_gives_the_specified_statistics(seed_reproduction: PlanningResult):
    r = seed_reproduction
    assert r.candidates == 20_000
    assert r.force_closure == 11_589
    assert r.r_n_above_mm == {1: 9_483, 2: 6_602, 5: 1_488}
    assert round(r.max_r_n_mm, 2) == 9.13


def test_exact_mode_gives_the_specified_statistics(seed_exact: PlanningResult):
    r = seed_exact
    assert r.candidates == 20_000
    assert r.force_closure == 12_311
    assert r.r_n_above_mm == {1: 10_092, 2: 8_044, 5: 2_472}
    assert round(r.max_r_n_mm, 2) == 9.66


def test_best_plan_is_on_every_other_edge(seed_reproduction: PlanningResult):
    best = seed_reproduction.best
    assert best is not None and best.rank == 0
    assert sorted(best.edges) == [1, 3, 5]


def test_every_reproduction_plan_is_force_closed_by_the_exact_test(
    seed_reproduction: PlanningResult, seed_exact: PlanningResult
):
    repro = seed_reproduction.evaluation.force_closure
    exact = seed_exact.evaluation.force_closure
    assert not (repro & ~exact).any()


def test_plans_are_sorted_by_rn_then_an_then_ac(seed_exact: PlanningResult):
    ev, order = seed_exact.evaluation, seed_exact.order
    keys = list(zip(ev.r_n[order], ev.A_n[order], ev.A_c[order], strict=True))
    assert keys == sorted(keys, reverse=True)


def test_joint_values_lie_within_limits_and_reach_finger_one_and_thumb(
    seed_exact: PlanningResult,
):
    plans = seed_exact.plans(50, reachable_only=True)
    assert len(plans) == 50
    for p in plans:
        assert p.joints is not None and p.tip_error_mm is not None
        j = p.joints
        for v in (j.theta00_deg, j.theta01_deg, j.theta10_deg, j.theta20_deg, j.theta30_deg):
            assert -90.0 <= v <= 90.0
        # eq. 5.13 places finger 1 and the thumb exactly on their contacts
        assert p.tip_error_mm[0] < 1e-9 and p.tip_error_mm[2] < 1e-9
        # the thumb pushes along θ0 = θ_c3 (its contact normal)
        n3 = np.array(p.normals[2])
        assert np.allclose(n3, [np.cos(np.radians(j.theta0_deg)), np.sin(np.radians(j.theta0_deg))])
