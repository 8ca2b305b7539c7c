"""A 62 mm cylinder in the hand (hand-spec §1, seed 4.1): current-mode grasps press on it.

Relation checked (firmware_sim/plant/grasp_object.py, plant/joint.py): at rest against the object,
a knuckle's contact force F at lever l balances the joint torque, F·l = τ, and a lossy gear holds
any τ between the forward stall torque of the commanded current, τ_f = N·η_f·(k·i − τ_c) (the
joint keeps closing below it) and the back-drive torque τ_b = N·(k·i + τ_c)/η_b (it yields above
it; joint 1's worm never yields). Where in that band a grasp ends depends on how it arrived:
the drive's reflected inertia (0.023 kg·m² at joint 0) and the current loop's ripple press it in
beyond τ_f, and the gear's losses hold what they pressed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import pytest

from firmware_sim.assembly.hand import VirtualHand
from firmware_sim.faults import FaultError
from firmware_sim.plant.finger import FingerPlant
from firmware_sim.plant.joint import JOINT0_AXIS
from protocol.host import JointMode
from protocol.host import messages as m
from tests.mainboard.rawhost import RawHost

FINGERS = (1, 2, 3)


@pytest.fixture
def hand() -> Iterator[VirtualHand]:
    with VirtualHand.start("3f", seed=5, pty=False) as h:
        h.advance(0.2)
        yield h


def _host(hand: VirtualHand) -> RawHost:
    host = RawHost(hand)
    host.hello()
    host.request(m.ConfigureWatchdog(timeout_ms=0))
    return host


def _command(
    host: RawHost, mode: JointMode, values: dict[int, float], slots: tuple[int, ...] = FINGERS
) -> None:
    targets = tuple(m.JointTarget(s, j, mode, v) for s in slots for j, v in values.items())
    assert isinstance(host.request(m.JointControl(targets=targets)), m.Ack)


def _plant(hand: VirtualHand, slot: int) -> FingerPlant:
    board = hand.faults.finger(slot)
    assert board is not None
    return board.plant


def _finger(host: RawHost, slot: int) -> m.FingerState:
    f = host.of(m.HandState)[-1].finger(slot)
    assert f is not None
    return f


def test_closing_in_current_mode_stops_at_the_cylinder_and_release_frees_it(
    hand: VirtualHand,
) -> None:
    host = _host(hand)
    cyl = hand.faults.place_object("cylinder", diameter_mm=62)
    _command(host, JointMode.POSITION, {0: 10.0, 1: 30.0})  # the demo's pre-grasp: clear of it
    host.pump(0.8)
    assert all(_finger(host, s).modules[0].force_mn == 0 for s in FINGERS)
    _command(host, JointMode.CURRENT, {0: 150.0, 1: 100.0})  # the demo's closing currents
    host.pump(1.5)
    for slot in FINGERS:
        plant = _plant(hand, slot)
        f = _finger(host, slot)
        q0, q1 = (math.radians(j.position_deg) for j in f.joints[:2])
        touch0, _ = cyl.touch_angles(plant)
        _, touch1 = cyl.touch_angles(plant, q0)
        # Joint 0 stops within 3° of the proximal touch angle (26.4°): pressed in by F/(k·l) or,
        # when the distal knuckle's reaction has pushed it back, just off the surface.
        assert math.degrees(abs(q0 - touch0)) < 3.0, (slot, math.degrees(q0))
        # Joint 1 stops on the surface (in air it would run to its 90° stop): within 5° of the
        # geometric touch angle for the joint 0 angle it ended at.
        assert 0.0 < math.degrees(q1 - touch1) < 5.0, (slot, math.degrees(q1), touch1)
        assert abs(f.joints[1].velocity_dps) < 5.0  # at rest (a Hall-derived estimate: noisy)
        # The films measure it: the distal module carries at least τ_f(100 mA)/l, through the
        # state stream; each knuckle's reading is the true contact force as its two films see
        # it (lever-rule shares, each capped at the film's 10 N range; ±5 % module precision).
        assert f.modules[1].force_mn > 5000
        for c in plant.contacts:
            shares = plant.modules[c.module].strut_shares(c.position_m, c.force_n)
            sensed_n = sum(min(share, 10.0) for share in shares)
            assert f.modules[c.module].force_mn == pytest.approx(sensed_n * 1e3, rel=0.05)
    assert isinstance(host.request(m.Release()), m.Ack)
    host.pump(0.8)
    for slot in FINGERS:
        f = _finger(host, slot)
        assert f.modules[0].force_mn == 0 and f.modules[1].force_mn == 0
        assert _plant(hand, slot).contacts == ()
    host.close()


def test_grip_torque_lies_in_the_gear_band_of_the_current_and_more_current_grips_harder(
    hand: VirtualHand,
) -> None:
    host = _host(hand)
    cyl = hand.faults.place_object("cylinder", diameter_mm=62)
    plant = _plant(hand, 1)
    touch0, _ = cyl.touch_angles(plant)
    _command(host, JointMode.POSITION, {0: math.degrees(touch0) - 0.3, 1: 0.0}, slots=(1,))
    host.pump(0.8)
    readings: list[float] = []
    current = 0.0
    for target in (60.0, 120.0):
        while current < target:  # 5 mA every 20 ms: a quasi-static close
            current += 5.0
            _command(host, JointMode.CURRENT, {0: current}, slots=(1,))
            host.pump(0.02)
        host.pump(0.3)
        f = _finger(host, 1)
        (contact,) = plant.contacts
        lever = plant.lever_arms(0, contact.position_m)[0]
        torque = f.modules[0].force_mn / 1e3 * lever
        # τ_f ≤ F·l ≤ τ_b, with 5 % for the films' ±3 % and the 10 mN steps.
        assert 0.95 * JOINT0_AXIS.stall_torque_nm(current / 1e3) <= torque, current
        assert torque <= 1.05 * _back_drive_torque_nm(current / 1e3), current
        # … and joint 0 rests on the surface, pressed in by F/k (k = 20 kN/m: < 1 mm).
        depth = cyl.penetration(plant, 0, plant.joints[0].angle_rad, 0.0)[0]
        assert depth == pytest.approx(contact.force_n / cyl.stiffness_n_per_m, abs=1e-4)
        readings.append(f.modules[0].force_mn)
    assert readings[1] > 1.3 * readings[0]  # 120 mA grips harder than 60 mA
    hand.faults.remove_object()
    host.pump(0.2)
    assert _finger(host, 1).modules[0].force_mn == 0
    host.close()


def _back_drive_torque_nm(current_a: float) -> float:
    """τ_b: the torque that back-drives joint 0 against ``current_a`` (plant/gears.py)."""
    p = JOINT0_AXIS
    motor = p.motor.torque_constant_nm_per_a * current_a + p.motor.coulomb_friction_nm
    return motor * p.gear.ratio / p.gear.backward_efficiency  # type: ignore[union-attr]


def test_bad_placements_are_refused(hand: VirtualHand) -> None:
    with pytest.raises(FaultError, match="unknown object kind"):
        hand.faults.place_object("sphere")
    with pytest.raises(FaultError, match="does not fit between"):
        hand.faults.place_object(diameter_mm=90)
    _plant(hand, 2).set_joint_angle(0, math.radians(45))
    with pytest.raises(FaultError, match="slot 2 is where the cylinder would be"):
        hand.faults.place_object(diameter_mm=62)
    assert hand.faults.object is None
