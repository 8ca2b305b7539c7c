"""The hand's joint values for a contact triple: seed eq. 5.13 (general) and 5.14 (parallel).

Inputs are contacts in finger order (finger 1 = left, finger 2 = right, finger 3 = thumb/middle;
which of fingers 1 and 2 is the vendor's "left" is an assumption; eq. 5.10 puts finger 1 at
θ0 − 90°)
and the inward contact normals, whose directions are θ_ci (the direction each fingertip pushes).
Outputs, per plan: [x0, y0 (mm), θ0, θ00, θ01, θ10, θ20, θ30 (°)].

Where the print needs reading (docs/planning.md):
- eq. 5.13 divides by sin θ00; when θ00 = 0 and θ01 ≠ 0 the chapter says to solve "the non-zero
  side first": finger 2 then fixes the palm and finger 1 is solved by distance.
- θ20 and θ30 are printed as arcsin of a distance, which loses their sign; the sign is restored from
  eq. 5.11 / 5.12 (on which side of its base the fingertip lies), the magnitude is the printed one.
- eq. 5.14 divides by (l_f10 + l_f30)²; (l_f10 + l_f30) is the dimensionally right divisor.
- finger 2's base is fixed once finger 1 and the thumb fix the palm, so its contact is generally
  off the line its tip can move along; ``tip_error_mm`` reports each fingertip's distance from its
  contact by the forward kinematics of eq. 5.10–5.12 (the chapter does not check it).
A plan is feasible when θ00, θ01, θ10, θ20, θ30 all lie within ±joint_limit_deg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from host_sdk.services.planning.hand import HandDimensions

F64 = NDArray[np.float64]

ZERO_ANGLE_SIN = 1e-9
"""|sin θ00| (or θ01) at or below this counts as 0° (the special cases of seed 5.2)."""

JOINT_NAMES = ("x0", "y0", "theta0", "theta00", "theta01", "theta10", "theta20", "theta30")
"""The order of the eight values of seed 5.2: palm position (mm), then angles (°)."""


@dataclass(frozen=True)
class JointSolution:
    """Vectorised result: ``values`` (P, 8), ``feasible`` (P,), ``tip_error_mm`` (P, 3)."""

    values: F64
    feasible: NDArray[np.bool_]
    tip_error_mm: F64


def _wrap_deg(x: F64) -> F64:
    return (x + 180.0) % 360.0 - 180.0


def _signed_reach(c: F64, base: F64, direction: F64) -> F64:
    """|c − base| signed by which way along ``direction`` the contact lies (mm)."""
    v = c - base
    dist = np.linalg.norm(v, axis=-1)
    side = np.where((v * direction).sum(axis=-1) < 0, -1.0, 1.0)
    return side * dist


def _unit(angle: F64) -> F64:
    return np.stack([np.cos(angle), np.sin(angle)], axis=-1)


def forward_tips(values: F64, hand: HandDimensions) -> F64:
    """Fingertip positions (P, 3, 2) in mm from joint values (seed eq. 5.10–5.12)."""
    x0, y0 = values[:, 0], values[:, 1]
    t0, t00, t01, t10, t20, t30 = np.deg2rad(values[:, 2:]).T
    palm = np.stack([x0, y0], axis=-1)
    tip1 = (
        palm
        + hand.d_f1_mm * _unit(t0 - np.pi / 2)
        + (hand.l_f10_mm * np.sin(t10))[:, None] * _unit(t0 - t00)
    )
    tip2 = (
        palm
        + hand.d_f2_mm * _unit(t0 + np.pi / 2)
        + (hand.l_f20_mm * np.sin(t20))[:, None] * _unit(t0 + t01)
    )
    tip3 = palm + ((hand.d_f3_mm + hand.l_f30_mm * np.sin(t30))[:, None]) * _unit(t0 - np.pi)
    return np.stack([tip1, tip2, tip3], axis=1)


def solve_joints(contacts: F64, normals: F64, hand: HandDimensions) -> JointSolution:
    """Joint values for contacts (P, 3, 2) and normals (P, 3, 2) given in finger order."""
    c1, c2, c3 = contacts[:, 0], contacts[:, 1], contacts[:, 2]
    tc = np.arctan2(normals[..., 1], normals[..., 0])  # θ_ci, rad
    t0 = tc[:, 2]
    s0, k0 = np.sin(t0), np.cos(t0)
    u0 = np.stack([k0, s0], axis=-1)
    t00 = np.deg2rad(_wrap_deg(np.rad2deg(t0 - tc[:, 0] - np.pi)))
    t01 = np.deg2rad(_wrap_deg(np.rad2deg(tc[:, 1] - t0 + np.pi)))
    sin00, sin01 = np.sin(t00), np.sin(t01)
    zero00 = np.abs(sin00) <= ZERO_ANGLE_SIN
    zero01 = np.abs(sin01) <= ZERO_ANGLE_SIN
    parallel = zero00 & zero01
    second_first = zero00 & ~zero01
    d1, d2, d3 = hand.d_f1_mm, hand.d_f2_mm, hand.d_f3_mm
    l1, l2, l3 = hand.l_f10_mm, hand.l_f20_mm, hand.l_f30_mm
    perp = np.stack([s0, -k0], axis=-1)  # finger 1 base direction, θ0 − 90°

    # General case (eq. 5.13): finger 1 and the thumb's line fix the palm.
    reach1 = ((c1 - c3) * perp).sum(axis=-1) - d1
    reach1 = reach1 / np.where(zero00, 1.0, sin00)
    # Finger 2 first (θ00 = 0, θ01 ≠ 0): the mirrored solution on the non-zero side.
    reach2 = ((c3 - c2) * perp).sum(axis=-1) - d2
    reach2 = reach2 / np.where(zero01, 1.0, sin01)
    # Parallel case (eq. 5.14): fingers 1, 2 and the thumb share one joint value.
    # sin θ = |c1 − c3 − d1·perp − d3·u0| / (l_f10 + l_f30), signed along u0;
    # reach_par = l_f10 sin θ.
    reach_par = _signed_reach(c1, c3 + d1 * perp + d3 * u0, u0) * (l1 / (l1 + l3))
    reach1 = np.where(parallel, reach_par, reach1)
    n1 = _unit(tc[:, 0])
    n2 = _unit(tc[:, 1])
    palm_from1 = c1 - d1 * perp + reach1[:, None] * n1
    palm_from2 = c2 + d2 * perp + reach2[:, None] * n2
    palm = np.where(second_first[:, None], palm_from2, palm_from1)

    base1 = palm + d1 * perp
    base2 = palm - d2 * perp
    base3 = palm - d3 * u0
    arg1 = np.where(second_first, _signed_reach(c1, base1, -n1), reach1) / l1
    arg2 = np.where(second_first, reach2, _signed_reach(c2, base2, -n2)) / l2
    arg3 = _signed_reach(c3, base3, -u0) / l3
    arg2 = np.where(parallel, arg1, arg2)
    arg3 = np.where(parallel, reach_par / l1, arg3)
    limit = np.deg2rad(hand.joint_limit_deg)
    feasible = (
        (np.abs(t00) <= limit + 1e-12)
        & (np.abs(t01) <= limit + 1e-12)
        & (np.abs(arg1) <= 1.0)
        & (np.abs(arg2) <= 1.0)
        & (np.abs(arg3) <= 1.0)
    )
    t10, t20, t30 = (np.arcsin(np.clip(x, -1.0, 1.0)) for x in (arg1, arg2, arg3))
    feasible &= (np.abs(np.stack([t10, t20, t30])) <= limit + 1e-12).all(axis=0)
    values = np.stack(
        [palm[:, 0], palm[:, 1], *(np.rad2deg(x) for x in (t0, t00, t01, t10, t20, t30))], axis=-1
    )
    values[:, 2] = _wrap_deg(values[:, 2])
    tips = forward_tips(values, hand)
    tip_error = np.linalg.norm(tips - contacts, axis=-1)
    return JointSolution(values, feasible, tip_error)
