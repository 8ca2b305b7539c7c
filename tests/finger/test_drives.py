"""Drives under load (issue 20), in virtual time through the host link and the fault API.

What a robotics engineer expects of these drives (seed 3.2.1; hand-spec §2), each checked on the
whole emulated hand (:mod:`tools.characterize.drives`, the same experiments the characterization
reports):

* an outside torque below the clutch's T_max is held — joint 0 by its gear's static band (it gives
  a few degrees while its current loop comes up, and a load above its stall torque stays where it
  left the joint), joint 1 by its self-locking worm — and nothing is reported;
* above T_max the plunger slips: exactly one Overload event and one raise and one clear of the
  joint's OVERLOAD flag per real slip, the event within 10 ms of the plunger leaving its groove,
  and the joint back at its target once the torque is gone;
* a current-limited drive stalls at its documented stall torque N·η_f·(k_t·i − τ_c), ±5 %;
* a current-mode grasp of the 62 mm cylinder at the current limits leaves every clutch seated;
* a coasting joint 0, or one back-driven into its end stop below T_max, reports nothing.
"""

from __future__ import annotations

import pytest

from tools.characterize import drives

HOLD_DEFLECTION_DEG = {
    ("step", 0): 16.0,
    ("ramp", 0): 5.0,
    ("step", 1): 0.1,
    ("ramp", 1): 0.1,
}
"""Most a held joint gives under 0.97 × T_max (measured: joint 0 9.2° for a step, while its
current comes up to the 700 mA limit, which the duty window never lets it pass, and the 0.023 kg·m²
reflected inertia is braked by the 1.3 N·m between the load and the 8.5 N·m back-drive torque; a
0.5 s ramp gives the loop time; joint 1's worm 0.04°, the Hall sensor's noise)."""

LATENCY_MS = 10.0
"""Overload reported within 10 ms of the slip (docs/finger.md: "within a few ms")."""


@pytest.mark.parametrize("profile", ["step", "ramp"])
@pytest.mark.parametrize("fraction", [0.5, 0.9, 0.97])
@pytest.mark.parametrize("joint", [0, 1])
def test_a_torque_below_t_max_is_held_without_an_event(
    joint: int, fraction: float, profile: str
) -> None:
    r = drives.hold_under_torque(joint, fraction, profile, push_s=0.6)
    assert r.slips == 0 and r.overload_events == 0, r
    assert r.max_deflection_deg <= HOLD_DEFLECTION_DEG[(profile, joint)], r


@pytest.mark.parametrize("fraction", [1.03, 1.4])
@pytest.mark.parametrize("joint", [0, 1])
def test_an_overload_gives_one_event_per_slip_and_recovers(joint: int, fraction: float) -> None:
    r = drives.overload(joint, fraction)
    assert r.slips == 1, r
    assert (r.overload_events, r.flag_raised, r.flag_cleared) == (1, 1, 1), r
    assert r.latency_ms < LATENCY_MS, r
    assert r.return_error_deg <= 0.1, r  # the spec's ±0.1°, on the joint's own Hall sensor


def test_a_strong_overload_is_reported_within_10_ms_of_being_applied() -> None:
    r = drives.overload(0, 1.4)
    assert r.release_after_ms + r.latency_ms < LATENCY_MS, r


@pytest.mark.parametrize("joint", [0, 1])
def test_a_current_limited_drive_stalls_at_its_stall_torque(joint: int) -> None:
    current = drives.CURRENT_LIMIT_MA[joint]
    tau = drives.stall_torque(joint, current)
    assert drives.advance_against(joint, current, 0.95 * tau) > 5.0  # below: it closes
    assert abs(drives.advance_against(joint, current, 1.05 * tau)) < 0.1  # above: it stalls


def test_a_cylinder_grasp_at_the_current_limits_leaves_every_clutch_seated() -> None:
    r = drives.cylinder_grasp(*drives.CURRENT_LIMIT_MA)
    assert r.slips == 0 and r.overload_events == 0, r
    for proximal, distal in r.module_forces_n:
        assert proximal > 5.0 and distal > 5.0, r  # and it does grasp


def test_a_coasting_joint_pushed_into_its_end_stop_reports_nothing() -> None:
    assert drives.coasting_push(0.5) == (0, 0)


def test_a_joint_back_driven_into_its_end_stop_below_t_max_reports_nothing() -> None:
    events, slips, angle = drives.backdriven_into_stop(0.9, 150.0)
    assert (events, slips) == (0, 0)
    assert angle < -90.0  # it was back-driven all the way (150 mA holds far less than 0.9 T_max)


def test_a_joint_placed_by_a_fixture_is_not_an_overload_and_stays_controllable() -> None:
    """The HIL plugin puts the joints back at 0° between tests (``FingerPlant.set_joint_angle``):
    a jump no slip can make. It must neither report an overload nor leave the joint released,
    nor open the bridge to full voltage (the slot's 1.5 A switch would trip)."""
    from protocol.host import JointMode, messages
    from tools.characterize.rig import Rig

    with Rig(1) as rig:
        rig.command({(1, j): (JointMode.POSITION, 20.0) for j in (0, 1)})
        rig.run(1.0)
        rig.clear()
        board = rig.faults.finger(1)
        assert board is not None
        plant = board.plant
        for j in (0, 1):
            plant.set_joint_angle(j, 0.0)
        rig.run(0.5)
        assert rig.take(messages.Overload) == []
        rig.command({(1, j): (JointMode.POSITION, 30.0) for j in (0, 1)})
        rig.run(1.0)
        for js in rig.finger_state(1).joints:
            assert abs(js.position_deg - 30.0) <= 0.1


@pytest.mark.parametrize("joint", [0, 1])
def test_a_stop_while_the_clutch_slips_still_ends_in_a_reseat(joint: int) -> None:
    """A host stopping the finger mid-slip (bridge off: the drive no longer observable) must not
    leave the joint flagged and released for good once the torque is gone."""
    from protocol.host import FaultBits, JointMode, messages
    from tools.characterize.rig import Rig

    with Rig(1) as rig:
        rig.command({(1, joint): (JointMode.POSITION, 20.0)})
        rig.run(1.0)
        rig.clear()
        rig.faults.external_torque(1, joint, -1.4 * drives.t_max(joint))
        rig.run(0.02)
        rig.request(messages.Stop(slot=1, joint=255))
        rig.run(0.1)
        rig.faults.external_torque(1, joint, 0.0)
        rig.run(1.0)
        faults = [f.bits for _, f in rig.take(messages.Fault)]
        assert faults and faults[-1] == FaultBits.NONE, faults
        rig.command({(1, joint): (JointMode.POSITION, 20.0)})
        rig.run(2.0)
        assert abs(rig.finger_state(1).joints[joint].position_deg - 20.0) <= 0.1
