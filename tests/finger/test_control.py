"""The control library on its own and closing the finger plant (no board): spec §4 figures."""

import math

import pytest

from firmware_sim.firmware.control import ControlMode, IntegralSeparatedPid, PidGains
from firmware_sim.firmware.finger import tuning
from firmware_sim.plant import JOINT0_AXIS, JOINT1_AXIS, SpringObstacle
from tests.finger.direct_loop import DirectLoop


def _pid(**kw) -> IntegralSeparatedPid:
    gains = PidGains(kp=2.0, ki=10.0, kd=0.0, integral_band=1.0)
    return IntegralSeparatedPid(gains, dt=1e-3, output_limits=(-5.0, 5.0), **kw)


def test_integral_acts_only_inside_the_band() -> None:
    pid = _pid()
    for _ in range(100):
        out = pid.update(2.0, 0.0)  # error 2 > band 1: PD only
    assert out == pytest.approx(4.0)
    assert pid.integral_term == 0.0
    for _ in range(100):
        out = pid.update(0.5, 0.0)
    assert pid.integral_term == pytest.approx(10.0 * 0.5 * 0.1)
    assert out == pytest.approx(1.0 + 0.5)


def test_plain_pid_integrates_everywhere() -> None:
    pid = IntegralSeparatedPid(
        PidGains(kp=2.0, ki=10.0, integral_band=1.0),
        dt=1e-3,
        output_limits=(-100.0, 100.0),
        separation=False,
    )
    for _ in range(100):
        pid.update(2.0, 0.0)
    assert pid.integral_term == pytest.approx(10.0 * 2.0 * 0.1, rel=0.01)


def test_anti_windup_stops_integrating_in_saturation() -> None:
    pid = IntegralSeparatedPid(
        PidGains(kp=1.0, ki=100.0), dt=1e-3, output_limits=(-1.0, 1.0), separation=False
    )
    for _ in range(1000):
        assert pid.update(10.0, 0.0) == 1.0
    assert pid.integral_term <= 1.0 + 1e-9
    # and it comes off the limit as soon as the error reverses
    assert pid.update(-0.5, 0.0) < 1.0


def test_output_limits_apply_and_may_shrink_while_running() -> None:
    pid = _pid()
    assert pid.update(100.0, 0.0) == 5.0
    pid.set_output_limits(-0.4, 0.4)
    assert pid.update(100.0, 0.0) == 0.4


def test_bumpless_transfer_inside_and_outside_the_band() -> None:
    pid = _pid()
    pid.transfer(1.7, setpoint=0.2, measurement=0.0)
    assert pid.update(0.2, 0.0) == pytest.approx(1.7, abs=0.01)
    pid = _pid()
    pid.transfer(-3.0, setpoint=2.0, measurement=0.0)  # outside the band: a decaying bias
    first = pid.update(2.0, 0.0)
    assert first == pytest.approx(-3.0, abs=0.2)
    for _ in range(500):
        last = pid.update(2.0, 0.0)
    assert last == pytest.approx(4.0, abs=0.05)  # back to pure PD


def test_derivative_acts_on_the_measurement_not_the_setpoint() -> None:
    pid = IntegralSeparatedPid(PidGains(kp=0.0, kd=1.0), dt=1e-3, output_limits=(-1e9, 1e9))
    pid.update(0.0, 0.0)
    assert pid.update(100.0, 0.0) == 0.0  # a setpoint step gives no derivative kick
    assert pid.update(100.0, 0.001) == pytest.approx(-1.0)


def _step(joint: int, separation: bool = True, target_deg: float = 60.0, dead_band: bool = True):
    loop = DirectLoop(separation=separation)
    if not dead_band:  # compare the integral rule alone (the dead band stops both overshooting)
        loop.ctl[joint].position.dead_band = 0.0
    loop.command(joint, ControlMode.POSITION, math.radians(target_deg))
    return loop.run(2.0)[joint]


def _settling_time(tr, target: float, band: float) -> float | None:
    a = tr.angle_deg
    for k in range(len(a)):
        if all(abs(x - target) < band for x in a[k:]):
            return tr.t[k]
    return None


@pytest.mark.parametrize("joint", [0, 1])
def test_position_step_reaches_0_1_deg_at_spec_speed_with_small_overshoot(joint: int) -> None:
    tr = _step(joint)
    assert abs(tr.angle_deg[-1] - 60.0) < 0.1
    assert max(tr.angle_deg) - 60.0 < 0.3  # overshoot bound: 0.3°
    peak = max(tr.velocity_deg_s)
    assert 65.0 < peak < 80.0  # the 70 °/s speed limit, ±10 %
    settle = _settling_time(tr, 60.0, 0.1)
    assert settle is not None and settle < 60.0 / 70.0 + 0.5


@pytest.mark.parametrize("joint", [0, 1])
def test_integral_separation_overshoots_less_than_plain_pid(joint: int) -> None:
    separated = max(_step(joint, True, dead_band=False).angle_deg) - 60.0
    plain = max(_step(joint, False, dead_band=False).angle_deg) - 60.0
    assert separated < plain
    assert plain > 0.05


def test_current_mode_tracks_its_target_against_a_stall() -> None:
    loop = DirectLoop()
    loop.plant.set_joint_angle(0, math.radians(85.0))
    loop.command(0, ControlMode.CURRENT, 0.3)
    tr = loop.run(0.5)[0]
    assert 89.5 < tr.angle_deg[-1] < 92.0  # braked at the 90° soft limit, off the 93° stop
    loop = DirectLoop()
    loop.plant.add_contact_source(SpringObstacle(0, 0.011, touch_angles_rad=(0.1, 0.0)))
    loop.plant.set_joint_angle(0, 0.1)
    loop.command(0, ControlMode.CURRENT, 0.3)
    tr = loop.run(0.6)[0]
    tail = tr.current_a[-200:]
    assert sum(tail) / len(tail) == pytest.approx(0.3, abs=0.01)


@pytest.mark.parametrize("joint", [0, 1])
def test_force_mode_settles_on_the_module_force(joint: int) -> None:
    loop = DirectLoop()
    if joint == 0:
        touch = (math.radians(20.0), 0.0)
        loop.command(0, ControlMode.POSITION, math.radians(15.0))
    else:  # the proximal knuckle rests on its stop, as on a bench fixture
        loop.plant.set_joint_angle(0, -math.radians(93.0))
        touch = (-math.radians(93.0), math.radians(20.0))
        loop.command(1, ControlMode.POSITION, math.radians(15.0))
    loop.plant.add_contact_source(SpringObstacle(joint, 0.011, touch_angles_rad=touch))
    loop.run(0.5)
    loop.command(joint, ControlMode.FORCE, 8.0)
    tr = loop.run(1.5)[joint]
    tail = tr.force_n[-300:]
    assert sum(tail) / len(tail) == pytest.approx(8.0, rel=0.05)


def test_fingertip_force_about_25_n_with_joint1_at_its_current_limit() -> None:
    loop = DirectLoop()
    loop.plant.set_joint_angle(0, -math.radians(93.0))  # proximal knuckle on its stop
    loop.plant.add_contact_source(
        SpringObstacle(1, 0.038, touch_angles_rad=(-math.radians(93.0), math.radians(10.0)))
    )
    loop.plant.set_joint_angle(1, math.radians(10.0))
    for step in range(1, 21):  # a bench tester ramps the current
        loop.command(1, ControlMode.CURRENT, 0.02 * step)
        loop.run(0.05)
    (contact,) = loop.plant.contacts
    assert contact.force_n == pytest.approx(25.0, abs=2.0)


def test_firmware_datasheet_matches_the_plant() -> None:
    for axis, sheet in zip((JOINT0_AXIS, JOINT1_AXIS), tuning.DATASHEETS, strict=True):
        assert sheet.resistance_ohm == axis.motor.resistance_ohm
        assert sheet.back_emf_v_s_per_rad == axis.motor.torque_constant_nm_per_a
        assert sheet.gear_ratio == axis.gear.ratio
        assert sheet.output_torque_nm_per_a == pytest.approx(
            axis.motor.torque_constant_nm_per_a * axis.gear.ratio * axis.gear.forward_efficiency,
            rel=1e-3,
        )
        assert sheet.groove_pitch_rad == pytest.approx(axis.clutch.groove_pitch_rad)


def _hold_after_arrival(loop: DirectLoop, joint: int, target_deg: float) -> tuple[float, float]:
    """Seconds to arrive (first within ±0.1°), then the worst 10 ms mean error over the next 5 s
    (from 0.2 s after arrival: the last of the approach), of the board's measured angle."""
    loop.command(joint, ControlMode.POSITION, math.radians(target_deg))
    err: list[float] = []
    for _ in range(7000):
        loop.run(1e-3)
        err.append(math.degrees(loop.angle(joint)) - target_deg)
    arrive = next(k for k, e in enumerate(err) if abs(e) < 0.1)
    start = arrive + 200
    means = [sum(err[k : k + 10]) / 10 for k in range(start, start + 5000, 10)]
    return arrive * 1e-3, max(abs(m) for m in means)


@pytest.mark.parametrize("joint", [0, 1])
def test_position_move_after_a_current_mode_run_reaches_0_1_deg(joint: int) -> None:
    """Issue: a joint stopped after a current-mode run stalled one integral band (2°) short of
    its next target; the speed it had at the switch went into the position integral."""
    loop = DirectLoop()
    loop.command(joint, ControlMode.POSITION, 0.0)
    loop.run(0.5)
    loop.command(joint, ControlMode.CURRENT, 0.1)
    loop.run(0.3)
    assert math.degrees(loop.trackers[joint].velocity) > 40.0  # running when stopped
    loop.command(joint, ControlMode.POSITION, loop.angle(joint))  # STOP: hold where it is
    loop.run(0.3)
    arrive, worst = _hold_after_arrival(loop, joint, 0.0)
    assert arrive < 1.0
    assert worst < 0.1  # spec ±0.1°


@pytest.mark.parametrize(
    ("joint", "torque_nm"),
    [(0, 0.0), (0, -0.3), (1, 0.0), (1, 0.1), (1, -0.1)],
)
@pytest.mark.parametrize("target_deg", [20.0, -15.0, 40.0])
def test_position_hold_stays_within_0_1_deg_for_5_s(
    joint: int, torque_nm: float, target_deg: float
) -> None:
    """Issue: a held joint crept 0.1–0.15° within 2 s of arriving (a stick-slip hunt of the
    integral against static friction). Outside torques well below T_max (3.9 / 1.75 N·m)."""
    loop = DirectLoop()
    loop.command(joint, ControlMode.POSITION, 0.0)
    loop.plant.apply_external_torque(joint, torque_nm)
    loop.run(0.5)
    arrive, worst = _hold_after_arrival(loop, joint, target_deg)
    assert arrive < 1.2
    assert worst < 0.1  # spec ±0.1°
