"""Force mode against a stiff obstacle: approach at the capped speed, then settle on the target.

Targets 1–10 N on joint 0 and joint 1, against the SpringObstacle default pad (5 kN/m) and a
stiffer one (10 kN/m), closed directly in virtual time (:mod:`tests.finger.direct_loop`).
Figures: overshoot ≤ 10 %, within ±5 % of the target (the knuckle module's precision) within
1 s of contact and staying there, the approach at the 20 °/s cap whatever the target.
"""

from __future__ import annotations

import math

import pytest

from firmware_sim.firmware.control import ControlMode
from firmware_sim.firmware.control.cascade import FORCE_APPROACH_SPEED_RAD_S
from firmware_sim.plant.contact import SpringObstacle
from tests.finger.direct_loop import DirectLoop

SETTLE_S = 1.0
"""Most time from contact to staying within the tolerance of the target, s."""

FRICTION_BOUND = {(0, 1.0): 0.07}
"""Cases where the drive's friction, not the loop, sets the error (else ±5 %, the module's
precision): 1 N on joint 0 is 0.03 N·m, a fifth of the drive's Coulomb friction at the joint
(0.14 N·m), and since the gear model takes each direction's efficiency from the power flow
(issue 20) the joint sticks at +4.6–5.3 % instead of +3.5 %."""


def press(joint: int, target_n: float, stiffness: float) -> tuple[list[float], list[float], float]:
    """Force mode from 5° short of the obstacle: (times from the command, forces, peak speed)."""
    loop = DirectLoop()
    if joint == 0:
        touch = (math.radians(20.0), 0.0)
        loop.command(0, ControlMode.POSITION, math.radians(15.0))
    else:  # the proximal knuckle rests on its stop, as on a bench fixture
        loop.plant.set_joint_angle(0, -math.radians(93.0))
        touch = (-math.radians(93.0), math.radians(20.0))
        loop.command(1, ControlMode.POSITION, math.radians(15.0))
    loop.plant.add_contact_source(
        SpringObstacle(joint, 0.011, touch_angles_rad=touch, stiffness_n_per_m=stiffness)
    )
    loop.run(0.5)
    n0 = len(loop.traces[joint].t)
    loop.command(joint, ControlMode.FORCE, target_n)
    tr = loop.run(1.8)[joint]
    t0 = tr.t[n0]
    return [t - t0 for t in tr.t[n0:]], tr.force_n[n0:], max(tr.velocity_deg_s[n0:])


@pytest.mark.parametrize("stiffness", [5000.0, 10000.0])
@pytest.mark.parametrize("joint", [0, 1])
@pytest.mark.parametrize("target", [1.0, 3.0, 5.0, 10.0])
def test_force_mode_settles_without_overshoot(joint: int, target: float, stiffness: float) -> None:
    t, f, v_peak = press(joint, target, stiffness)
    contact = next(i for i, x in enumerate(f) if x > 0.1)
    assert max(f) <= 1.10 * target, f"overshoot {max(f) / target - 1:.1%}"
    tol = FRICTION_BOUND.get((joint, target), 0.05)
    outside = [i for i, x in enumerate(f) if abs(x - target) > tol * target]
    settle = t[outside[-1]] - t[contact]
    assert outside[-1] < len(f) - 1 and settle <= SETTLE_S, f"settles {settle:.2f} s after contact"
    tail = f[-300:]
    assert sum(tail) / len(tail) == pytest.approx(target, rel=tol)
    assert v_peak <= math.degrees(FORCE_APPROACH_SPEED_RAD_S) * 1.1  # the approach cap
