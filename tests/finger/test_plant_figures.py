"""The finger plant against the spec's figures (hand-spec.md §1–3, seed 3.2)."""

import math

import pytest

from firmware_sim.plant import (
    JOINT0_AXIS,
    JOINT1_AXIS,
    FingerPlant,
    JointAxis,
    SpringObstacle,
    WormGear,
)
from firmware_sim.plant.finger import DISTAL_TIP_M
from firmware_sim.plant.joint import HARD_STOP_RAD

DT = 1e-3


def test_joint0_gives_more_than_twice_joint1_torque_at_the_vendor_current_limits() -> None:
    t0 = JOINT0_AXIS.stall_torque_nm(0.700)
    t1 = JOINT1_AXIS.stall_torque_nm(0.400)
    assert t0 > 2.0 * t1


def test_fingertip_force_is_about_25_newtons_at_joint1_current_limit() -> None:
    tip_force = JOINT1_AXIS.stall_torque_nm(0.400) / DISTAL_TIP_M
    assert tip_force == pytest.approx(25.0, abs=1.5)


@pytest.mark.parametrize("axis", [JOINT0_AXIS, JOINT1_AXIS], ids=["joint0", "joint1"])
def test_motors_reach_the_spec_speed_with_margin_at_12v(axis) -> None:
    assert math.degrees(axis.speed_at_voltage(12.0)) > 75.0


def test_plunger_clutch_limit_follows_eq_3_2() -> None:
    for axis, current in ((JOINT0_AXIS, 0.7), (JOINT1_AXIS, 0.4)):
        c = axis.clutch
        expected = c.plunger_force_n * c.coupling_radius_m / math.sin(c.groove_half_angle_rad)
        assert c.max_torque_nm == pytest.approx(expected)
        # The motor at its current limit must not slip its own clutch.
        assert c.max_torque_nm > 1.2 * axis.stall_torque_nm(current)


def test_worm_gear_is_self_locking_and_planetary_is_not() -> None:
    assert isinstance(JOINT1_AXIS.gear, WormGear)
    assert JOINT1_AXIS.gear.self_locking
    assert not JOINT0_AXIS.gear.self_locking
    assert JOINT1_AXIS.gear.forward_efficiency < 0.5


def _run(plant: FingerPlant, seconds: float) -> None:
    for _ in range(round(seconds / DT)):
        plant.step(DT)


def test_unpowered_worm_joint_holds_outside_torque_below_t_max() -> None:
    p = FingerPlant()
    t_max = p.joints[1].params.clutch.max_torque_nm
    for torque in (0.5 * t_max, -0.9 * t_max):
        p.apply_external_torque(1, torque)
        _run(p, 0.5)
        assert abs(math.degrees(p.joints[1].angle_rad)) < 1e-9
        assert p.joints[1].clutch.engaged


def test_powered_worm_joint_is_not_back_driven_either() -> None:
    p = FingerPlant()
    p.set_motor_voltage(1, 0.0)  # bridge on, braking
    p.apply_external_torque(1, 1.5)
    _run(p, 0.5)
    assert p.joints[1].angle_rad == 0.0


def test_planetary_joint_is_back_drivable_when_unpowered() -> None:
    p = FingerPlant()
    p.apply_external_torque(0, 1.0)
    _run(p, 0.2)
    assert math.degrees(p.joints[0].angle_rad) > 5.0
    assert p.joints[0].clutch.engaged


@pytest.mark.parametrize("joint", [0, 1])
def test_torque_above_t_max_releases_the_clutch_and_only_the_joint_moves(joint: int) -> None:
    p = FingerPlant()
    ax = p.joints[joint]
    p.apply_external_torque(joint, 1.3 * ax.params.clutch.max_torque_nm)
    _run(p, 0.3)
    assert not ax.clutch.engaged
    assert ax.angle_rad == pytest.approx(HARD_STOP_RAD)  # ran free to the stop
    # The drive side stayed: the worm not at all; the back-drivable train only until breakaway.
    assert abs(math.degrees(ax.drive_angle_rad)) < (15.0 if joint == 0 else 0.5)


def test_clutch_reseats_whole_grooves_away_when_the_load_falls() -> None:
    p = FingerPlant()
    ax = p.joints[1]
    pitch = ax.params.clutch.groove_pitch_rad
    p.apply_external_torque(1, 1.5 * ax.params.clutch.max_torque_nm)
    _run(p, 0.02)
    assert not ax.clutch.engaged
    p.apply_external_torque(1, 0.0)
    _run(p, 0.01)
    assert ax.clutch.engaged
    assert ax.clutch.offset_grooves >= 1
    assert ax.angle_rad - ax.drive_angle_rad == pytest.approx(ax.clutch.offset_grooves * pitch)
    assert ax.clutch.slip_count == 1
    # Seated again: it holds a torque below T_max.
    angle = ax.angle_rad
    p.apply_external_torque(1, -0.8 * ax.params.clutch.max_torque_nm)
    _run(p, 0.2)
    assert ax.angle_rad == pytest.approx(angle)


def test_hard_stops_sit_just_beyond_90_degrees() -> None:
    p = FingerPlant()
    p.set_motor_voltage(0, -6.0)
    _run(p, 2.0)
    assert math.degrees(p.joints[0].angle_rad) == pytest.approx(-93.0)


def test_stalled_motor_heats_up_with_the_thermal_time_constant() -> None:
    ax = JointAxis(JOINT0_AXIS)
    ax.set_angle(HARD_STOP_RAD)
    volts = 0.7 * JOINT0_AXIS.motor.resistance_ohm
    tau = JOINT0_AXIS.thermal.time_constant_s
    for _ in range(round(tau / 0.01)):
        ax.step(0.01, volts, True, 0.0)
    rise = ax.thermal.temperature_c - JOINT0_AXIS.thermal.ambient_c
    # one time constant: about 63 % of the final rise of i²R·R_th (with R rising with temperature)
    final = (
        0.7**2 * JOINT0_AXIS.motor.resistance_ohm * JOINT0_AXIS.thermal.thermal_resistance_k_per_w
    )
    assert 0.55 * final < rise < 0.8 * final
    assert ax.motor.current_a < 0.7  # the winding's resistance has risen with its temperature


def test_contact_on_the_fingertip_loads_joint1_with_its_lever_arm() -> None:
    p = FingerPlant()
    p.set_joint_angle(1, 0.0)
    obstacle = SpringObstacle(1, 0.038, touch_angles_rad=(0.0, 0.0), stiffness_n_per_m=5000.0)
    p.add_contact_source(obstacle)
    p.set_joint_angle(1, math.radians(2.0))
    p.step(DT)
    (c,) = p.contacts
    depth = math.radians(2.0) * 0.050
    assert c.force_n == pytest.approx(5000.0 * depth, rel=1e-6)
