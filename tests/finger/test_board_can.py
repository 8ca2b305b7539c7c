"""One finger board alone on a bus, a test as CAN master: spec figures through CAN frames only.

The plant is touched only through its public fault-injection API (outside torques, contacts,
heat); everything measured comes back as frames from the board.
"""

from __future__ import annotations

import math

import pytest

from firmware_sim.plant import SpringObstacle
from protocol import params as P
from protocol.can import FaultFlag, JointMode, NodeState, ParamOp, ParamStatus, StopAction
from tests.finger.bench import BenchMaster, make_bench

NODE = 2


@pytest.fixture
def bench():
    clock, board, master = make_bench(slot=NODE)
    board.power_on()
    master.start_sync(100.0)
    clock.advance(0.05)
    return clock, board, master


def _angles(master: BenchMaster, joint: int, since: float) -> list[tuple[float, float, float]]:
    return [
        (r.t, r.frame.signals[f"angle_j{joint}"], r.frame.signals[f"velocity_j{joint}"])
        for r in master.of("TELEMETRY_POS", since)
    ]


def _param_responses(master: BenchMaster, since: float) -> list[dict[str, float]]:
    return [r.frame.signals for r in master.of("PARAM_RESPONSE", since)]


# ---- power-up ------------------------------------------------------------------------------


@pytest.mark.parametrize("slot", [1, 3, 6])
def test_board_boots_takes_its_slot_as_node_id_and_announces_itself(slot: int) -> None:
    clock, board, master = make_bench(slot=slot)
    board.power_on()
    clock.advance(0.03)
    (hb,) = [r.frame for r in master.of("HEARTBEAT")]
    assert hb.node == slot
    assert hb.signals["boot"] == 1
    assert (hb.signals["firmware_major"], hb.signals["config_version"]) == (1, 1)
    assert master.latest("STATUS")["state"] == NodeState.OPERATIONAL


def test_board_with_no_valid_detection_voltage_stays_off_the_bus() -> None:
    from firmware_sim.assembly.finger_board import FingerBoard

    clock, _, master = make_bench(slot=1)
    stray = FingerBoard(clock, master.medium, slot_voltage=lambda: 0.75, name="stray")
    stray.power_on()
    clock.advance(0.05)
    assert not any(r.frame.node is None and r.frame.name == "HEARTBEAT" for r in master.frames)
    assert stray.node is None


def test_heartbeat_repeats_with_uptime(bench) -> None:
    clock, _, master = bench
    clock.advance(2.1)
    beats = master.of("HEARTBEAT")
    assert len(beats) == 3
    assert beats[-1].frame.signals["boot"] == 0
    assert beats[-1].frame.signals["uptime"] == 2


# ---- position control -------------------------------------------------------------------------


@pytest.mark.parametrize("joint", [0, 1])
def test_position_step_settles_within_0_1_deg_at_the_spec_speed(bench, joint: int) -> None:
    clock, _, master = bench
    t0 = clock.now
    target = 60.0
    seq = master.command(NODE, JointMode.POSITION, **{f"j{joint}": target})
    clock.advance(1.6)
    tel = _angles(master, joint, t0)
    peak_speed = max(v for _, _, v in tel)
    assert 63.0 < peak_speed < 77.0  # 70 °/s ± 10 %
    overshoot = max(a for _, a, _ in tel) - target
    assert overshoot < 0.3
    settled = [a for t, a, _ in tel if t > t0 + 60.0 / 70.0 + 0.6]
    assert settled and all(abs(a - target) <= 0.1 for a in settled)
    status = master.latest("STATUS")
    assert status[f"at_target_j{joint}"] == 1
    assert status["command_seq"] == seq


def test_speed_limit_is_settable(bench) -> None:
    clock, _, master = bench
    master.send(
        "LIMITS",
        {"max_current_j0": 700, "max_current_j1": 400, "max_speed_j0": 35, "max_speed_j1": 35},
        NODE,
    )
    t0 = clock.now
    master.command(NODE, JointMode.POSITION, j0=40.0)
    clock.advance(1.0)
    assert max(v for _, _, v in _angles(master, 0, t0)) == pytest.approx(35.0, abs=3.0)


def test_integral_separation_overshoots_less_than_plain_pid_through_can(bench) -> None:
    clock, _, master = bench

    def step_overshoot(target: float) -> float:
        t0 = clock.now
        master.command(NODE, JointMode.POSITION, j1=target)
        clock.advance(1.6)
        return max(a for _, a, _ in _angles(master, 1, t0)) - target

    separated = step_overshoot(50.0)
    master.param(NODE, ParamOp.WRITE, "j1.position.i_band", 1.0e6)  # the same gains, no band
    master.command(NODE, JointMode.POSITION, j1=0.0)
    clock.advance(1.6)
    plain = step_overshoot(50.0)
    # The position loop's in-position dead band empties the integral on arrival, so neither
    # overshoots past the spec's ±0.1° (the integral rule alone: test_control).
    assert separated <= plain
    assert separated < 0.1


def test_out_of_range_targets_are_refused_and_nothing_moves(bench) -> None:
    clock, _, master = bench
    t0 = clock.now
    master.command(NODE, JointMode.POSITION, j0=120.0, j1=10.0)
    master.command(NODE, JointMode.CURRENT, j1=900.0)
    clock.advance(0.3)
    assert master.latest("STATUS")["command_seq"] == 0
    assert all(abs(a) < 0.2 for _, a, _ in _angles(master, 1, t0))


def test_malformed_frames_do_not_disturb_the_board(bench) -> None:
    clock, board, master = bench
    from protocol.can import message_id

    master.send_raw(message_id("COMMAND", NODE), b"\x00\x01")  # wrong DLC
    master.send_raw(message_id("PARAM_REQUEST", NODE), b"\xff" * 8)  # undecodable op
    clock.advance(0.01)
    master.command(NODE, JointMode.POSITION, j0=10.0)
    clock.advance(0.5)
    assert master.latest("TELEMETRY_POS")["angle_j0"] == pytest.approx(10.0, abs=0.2)
    assert board.firmware is not None and board.firmware.counters.bad_frames >= 1


# ---- current and force modes ---------------------------------------------------------------------


def test_current_mode_tracks_its_target(bench) -> None:
    clock, board, master = bench
    board.plant.add_contact_source(SpringObstacle(0, 0.011, touch_angles_rad=(0.05, 0.0)))
    master.command(NODE, JointMode.CURRENT, j0=300.0)
    clock.advance(0.6)
    tail = [r.frame.signals["current_j0"] for r in master.of("TELEMETRY_CUR", clock.now - 0.2)]
    assert sum(tail) / len(tail) == pytest.approx(300.0, abs=10.0)


def test_force_mode_tracks_the_knuckle_module_force(bench) -> None:
    clock, board, master = bench
    board.plant.add_contact_source(
        SpringObstacle(0, 0.011, touch_angles_rad=(math.radians(20.0), 0.0))
    )
    master.command(NODE, JointMode.POSITION, j0=15.0)
    clock.advance(0.5)
    master.command(NODE, JointMode.FORCE, j0=8000.0)
    clock.advance(1.5)
    tail = [
        r.frame.signals["force_0"] + r.frame.signals["force_1"]
        for r in master.of("TACTILE", clock.now - 0.3)
    ]
    assert sum(tail) / len(tail) == pytest.approx(8000.0, rel=0.05)


def test_tactile_module_recovers_force_and_contact_position(bench) -> None:
    clock, board, master = bench
    for force, pos_mm in ((4.0, 5.0), (10.0, 11.0), (15.0, 14.0)):
        board.plant.apply_contact(0, pos_mm * 1e-3, force)
        clock.advance(0.05)
        t = master.latest("TACTILE")
        fc = t["force_0"] + t["force_1"]
        xc = t["force_1"] * 22.0 / fc  # eq. 3.3 with struts at 0 and 22 mm
        assert fc == pytest.approx(force * 1e3, rel=0.05)
        assert xc == pytest.approx(pos_mm, abs=1.0)


# ---- the worm joint and the plunger clutch ------------------------------------------------------


def test_worm_joint_holds_outside_torque_below_t_max_without_power(bench) -> None:
    clock, board, master = bench
    master.command(NODE, JointMode.POSITION, j1=30.0)
    clock.advance(1.0)
    before = master.latest("TELEMETRY_POS")["angle_j1"]
    board.power_off()
    t_max = board.plant.joints[1].params.clutch.max_torque_nm
    board.plant.apply_external_torque(1, 0.9 * t_max)
    clock.advance(1.0)
    board.power_on()
    clock.advance(0.05)
    assert master.latest("TELEMETRY_POS")["angle_j1"] == pytest.approx(before, abs=0.05)


@pytest.mark.parametrize("joint", [0, 1])
def test_overload_releases_the_clutch_and_is_reported_within_milliseconds(bench, joint) -> None:
    clock, board, master = bench
    master.command(NODE, JointMode.POSITION, **{f"j{joint}": 0.0})
    clock.advance(0.2)
    t_max = board.plant.joints[joint].params.clutch.max_torque_nm
    t0 = clock.now
    board.plant.apply_external_torque(joint, 1.4 * t_max)
    flag = FaultFlag.OVERLOAD_J0 if joint == 0 else FaultFlag.OVERLOAD_J1
    master.run_until(
        lambda: any(int(r.frame.signals["raised"]) & flag for r in master.of("FAULT", t0)),
        timeout=0.05,
    )
    (fault,) = [r for r in master.of("FAULT", t0) if int(r.frame.signals["raised"]) & flag]
    assert fault.t - t0 < 0.010
    clock.advance(0.1)
    assert master.latest("TELEMETRY_POS")[f"angle_j{joint}"] > 45.0  # the joint let go


def test_clutch_reseats_grooves_away_and_the_board_corrects_the_offset(bench) -> None:
    clock, board, master = bench
    master.command(NODE, JointMode.POSITION, j1=0.0)
    clock.advance(0.2)
    t_max = board.plant.joints[1].params.clutch.max_torque_nm
    board.plant.apply_external_torque(1, 1.5 * t_max)
    clock.advance(0.025)  # a knock: the knuckle swings some grooves away
    board.plant.apply_external_torque(1, 0.0)
    t_release = clock.now
    clock.advance(1.5)
    faults = master.of("FAULT", t_release)
    assert faults and not int(faults[-1].frame.signals["faults"]) & FaultFlag.OVERLOAD_J1
    # The plunger re-seated whole grooves away from the drive …
    assert board.plant.joints[1].clutch.offset_grooves != 0
    # … and the position loop, closed on the joint's own Hall sensor, brought the joint back.
    assert master.latest("TELEMETRY_POS")["angle_j1"] == pytest.approx(0.0, abs=0.15)


# ---- protection


def test_sustained_current_heats_the_motor_into_derating_before_the_stop(bench) -> None:
    clock, board, master = bench
    board.plant.set_ambient(55.0)  # a hot environment shortens the test
    for j in board.plant.joints:
        j.thermal.temperature_c = 55.0
    # Debug state (vendor: position protection off) lets the motor stall on the hard stop.
    master.param(NODE, ParamOp.WRITE, "config.state", int(P.ConfigState.DEBUG))
    master.command(NODE, JointMode.CURRENT, j0=700.0)
    t0 = clock.now
    master.run_until(lambda: master.latest("TEMPERATURE")["temperature_j0"] > 80.0, 60.0, 0.05)
    board.plant.heat_motor(0, 3.0)  # then its cooling is blocked: derating alone cannot save it
    master.run_until(
        lambda: any(
            int(r.frame.signals["raised"]) & FaultFlag.OVER_TEMPERATURE_J0
            for r in master.of("FAULT", t0)
        ),
        timeout=60.0,
        step=0.05,
    )
    temps = [(r.t, r.frame.signals["temperature_j0"]) for r in master.of("TEMPERATURE", t0)]
    currents = [(r.t, r.frame.signals["current_j0"]) for r in master.of("TELEMETRY_CUR", t0)]
    hot = next(t for t, c in temps if c > 78.0)  # within the derating band
    cur_hot = [c for t, c in currents if hot <= t < hot + 0.1]
    cur_cool = [c for t, c in currents if t0 + 1.7 < t < t0 + 2.0]  # stalled, still cool
    assert sum(cur_cool) / len(cur_cool) == pytest.approx(700.0, abs=15.0)
    assert sum(cur_hot) / len(cur_hot) < 0.8 * 700.0  # derated before the stop
    assert temps[-1][1] >= 89.0
    clock.advance(0.1)
    status = master.latest("STATUS")
    assert status["state"] == NodeState.FAULT
    assert abs(master.latest("TELEMETRY_CUR")["current_j0"]) < 5.0


# ---- parameters and NVM


def test_parameter_read_write_and_errors(bench) -> None:
    clock, _, master = bench
    t0 = clock.now
    master.param(NODE, ParamOp.READ, "j1.current.max_current")
    master.param(NODE, ParamOp.WRITE, "j1.current.max_current", 350)
    master.param(NODE, ParamOp.WRITE, "j0.velocity.max_speed", -5.0)
    master.param(NODE, ParamOp.WRITE, "rtkp.record_count", 3)
    master.send(
        "PARAM_REQUEST", {"op": 0, "value_type": 0, "param_id": 0x7777, "value_u32": 0}, NODE
    )
    clock.advance(0.02)
    r = _param_responses(master, t0)
    assert [x["status"] for x in r] == [
        ParamStatus.OK,
        ParamStatus.OK,
        ParamStatus.OUT_OF_RANGE,
        ParamStatus.READ_ONLY,
        ParamStatus.UNKNOWN_ID,
    ]
    assert r[0]["value_u32"] == 400 and r[1]["value_u32"] == 350


def test_config_survives_a_power_cycle_only_when_saved(bench) -> None:
    clock, board, master = bench
    master.param(NODE, ParamOp.WRITE, "comm.status_rate_hz", 10)
    master.param(NODE, ParamOp.WRITE, "config.version", 7)
    master.param(NODE, ParamOp.SAVE)
    master.param(NODE, ParamOp.WRITE, "comm.status_rate_hz", 50)  # not saved
    clock.advance(0.02)
    board.power_off()
    clock.advance(0.01)
    board.power_on()
    clock.advance(0.03)
    assert master.latest("HEARTBEAT")["config_version"] == 7
    t0 = clock.now
    master.param(NODE, ParamOp.READ, "comm.status_rate_hz")
    clock.advance(0.01)
    assert _param_responses(master, t0)[-1]["value_u32"] == 10


def test_broken_config_refuses_to_move_until_factory_defaults_are_restored(bench) -> None:
    clock, board, master = bench
    master.param(NODE, ParamOp.WRITE, "config.state", int(P.ConfigState.BROKEN))
    master.param(NODE, ParamOp.SAVE)
    clock.advance(0.02)
    board.power_off()
    board.power_on()
    clock.advance(0.05)
    status = master.latest("STATUS")
    assert status["state"] == NodeState.FAULT
    assert int(status["faults"]) & FaultFlag.CONFIG_BROKEN
    t0 = clock.now
    master.command(NODE, JointMode.POSITION, j0=20.0)
    clock.advance(0.3)
    assert all(abs(a) < 0.2 for _, a, _ in _angles(master, 0, t0))
    master.param(NODE, ParamOp.FACTORY_RESET)
    master.param(NODE, ParamOp.SAVE)
    clock.advance(0.02)
    board.power_off()
    board.power_on()
    clock.advance(0.05)
    assert master.latest("STATUS")["state"] == NodeState.OPERATIONAL
    master.command(NODE, JointMode.POSITION, j0=20.0)
    clock.advance(0.8)
    assert master.latest("TELEMETRY_POS")["angle_j0"] == pytest.approx(20.0, abs=0.15)


@pytest.mark.parametrize("cut", [10, 700, 2050, 2060, 2100])
def test_power_loss_during_a_save_leaves_the_old_or_the_new_config(cut: int) -> None:
    clock, board, master = make_bench(slot=NODE)
    board.power_on()
    clock.advance(0.05)
    master.param(NODE, ParamOp.WRITE, "config.version", 9)
    clock.advance(0.01)
    board.flash.cut_power_after(cut)
    master.param(NODE, ParamOp.SAVE)
    clock.advance(0.02)
    board.power_off()
    board.power_on()
    clock.advance(0.05)
    assert master.latest("HEARTBEAT")["config_version"] in (1, 9)
    assert master.latest("STATUS")["state"] == NodeState.OPERATIONAL


def test_runtime_key_parameters_follow_the_joints_and_persist(bench) -> None:
    clock, board, master = bench
    master.command(NODE, JointMode.POSITION, j0=30.0)
    clock.advance(1.0)
    master.param(NODE, ParamOp.RTKP_RECORD)
    clock.advance(0.02)
    board.power_off()
    board.power_on()
    clock.advance(0.05)
    t0 = clock.now
    master.param(NODE, ParamOp.READ_RTKP)
    clock.advance(0.05)
    got = {
        P.param_by_id(int(r["param_id"])).name: r
        for r in _param_responses(master, t0)
        if r["op"] == ParamOp.READ_RTKP
    }
    assert len(got) == len(P.RUNTIME_KEY_PARAMETERS)
    assert got["rtkp.j0.total_angle"]["value_f32"] == pytest.approx(30.0, abs=1.0)
    assert got["rtkp.record_count"]["value_u32"] >= 1
    assert got["rtkp.j0.max_temperature"]["value_f32"] > 20.0
    assert got["rtkp.j0.total_power"]["value_f32"] > 0.0


def test_stop_hold_and_release(bench) -> None:
    clock, _, master = bench
    master.command(NODE, JointMode.VELOCITY, j0=30.0)
    clock.advance(0.3)
    stopped_at = master.latest("TELEMETRY_POS")["angle_j0"]
    master.send("STOP", {"action": int(StopAction.HOLD), "node_mask": 0xFFFE})
    clock.advance(0.6)  # brakes from 30 °/s (about 0.4° past), comes back to where it stopped
    held = master.latest("TELEMETRY_POS")["angle_j0"]
    assert held == pytest.approx(stopped_at, abs=0.5)
    clock.advance(0.3)
    assert master.latest("TELEMETRY_POS")["angle_j0"] == pytest.approx(held, abs=0.1)
    assert master.latest("STATUS")["state"] == NodeState.STOPPED
    master.send("STOP", {"action": int(StopAction.RELEASE), "node_mask": 0xFFFE})
    clock.advance(0.05)
    assert master.latest("STATUS")["mode_j0"] == JointMode.OFF
