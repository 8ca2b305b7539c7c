"""The vendor's flat vector, 3F gestures and strategy files (vendor-and-peers §2.5–2.7)."""

import json
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from host_sdk.commands import JointCommand
from host_sdk.errors import StrategyError
from host_sdk.joints import THREE_FINGER, ControlMode
from host_sdk.vendor import (
    GESTURES_3F,
    NO_MOTION,
    dump_strategy,
    gesture,
    load_strategy,
    parse_strategy,
    parse_vendor_vector,
    to_vendor_vector,
)

N = NO_MOTION


def test_position_vector_moves_only_the_joints_given() -> None:
    cmd = parse_vendor_vector([0, 0, N, N, 30, 45, N, N, -10, N])
    assert cmd.mode is ControlMode.POSITION
    assert dict(cmd.targets) == {
        "finger_left_middle_joint": 30.0,
        "finger_left_front_joint": 45.0,
        "finger_middle_middle_joint": -10.0,
    }


def test_joint1_target_is_kept_when_joint0_is_9999_unlike_the_vendor_sample() -> None:
    cmd = parse_vendor_vector([0, 0, N, N, N, 30, N, N, N, N])
    assert dict(cmd.targets) == {"finger_left_front_joint": 30.0}


def test_palm_slots_are_left_and_right_back_joints() -> None:
    cmd = parse_vendor_vector([0, 0, 10, -20, N, N, N, N, N, N])
    assert dict(cmd.targets) == {"finger_left_back_joint": 10.0, "finger_right_back_joint": -20.0}


def test_current_vector_respects_the_700_and_400_ma_caps() -> None:
    ok = parse_vendor_vector([1, 0, N, N, 700, 400, N, N, N, N])
    assert ok.mode is ControlMode.CURRENT
    with pytest.raises(StrategyError, match=r"out of range \[-400, 400\] mA"):
        parse_vendor_vector([1, 0, N, N, 700, 401, N, N, N, N])


def test_palm_takes_no_current_in_a_vector() -> None:
    with pytest.raises(StrategyError, match="finger_left_back_joint does not take current"):
        parse_vendor_vector([1, 0, 100, N, N, N, N, N, N, N])


def test_force_vector_is_in_grams_force_by_default() -> None:
    cmd = parse_vendor_vector([3, 0, N, N, 100, N, N, N, N, N])
    assert cmd.targets["finger_left_middle_joint"] == pytest.approx(980.665)
    mn = parse_vendor_vector([3, 0, N, N, 100, N, N, N, N, N], force_unit="mN")
    assert mn.targets["finger_left_middle_joint"] == 100.0


@pytest.mark.parametrize(
    ("vec", "hint"),
    [
        ([0, 0, N, N], "has 10 values"),
        ([4, 0, N, N, 1, N, N, N, N, N], "unknown control mode 4"),
        ([0, 1, N, N, 1, N, N, N, N, N], "5F"),
        ([0, 0, N, N, N, N, N, N, N, N], "every joint target is 9999"),
        ([0, 0, N, N, 91, N, N, N, N, N], r"out of range \[-90, 90\]"),
        ([0.5, 0, N, N, 1, N, N, N, N, N], "mode must be"),
    ],
)
def test_bad_vectors_say_what_is_wrong(vec: list[float], hint: str) -> None:
    with pytest.raises(StrategyError, match=hint):
        parse_vendor_vector(vec)


@given(
    st.sampled_from([0, 1, 2]),
    st.lists(st.one_of(st.just(N), st.floats(-90, 90)), min_size=6, max_size=6),
)
def test_vector_round_trips(mode: int, fingers: list[float]) -> None:
    vec = [float(mode), 0.0, N, N, *fingers]
    if all(v == N for v in fingers):
        return
    if mode == 1:  # current: keep inside the 400 mA cap of joint 1
        vec = [v if v == N else v * 4 for v in vec]
        vec[0], vec[1] = 1.0, 0.0
    cmd = parse_vendor_vector(vec)
    assert to_vendor_vector(cmd) == pytest.approx(vec)


def test_the_seven_3f_gestures_cover_every_joint_within_range() -> None:
    assert set(GESTURES_3F) == {"RESET", "HOLD", "OPEN", "CATCH", "PITCH", "YEAH", "POINTER"}
    for g in GESTURES_3F.values():
        cmd = g.command()
        assert set(cmd.targets) == set(THREE_FINGER.joint_names)
    assert all(v == 0 for v in gesture("reset").positions_deg.values())


def test_5f_gestures_are_refused_with_the_3f_list() -> None:
    with pytest.raises(ValueError, match=r"needs the 5-finger hand.*RESET"):
        gesture("ROCK")
    with pytest.raises(ValueError, match="unknown gesture"):
        gesture("WAVE")


def _node(fingers, joints, kind, values, ms):
    return {
        "control_num": len(fingers),
        "finger_id": fingers,
        "joint_id": joints,
        "target_type": kind,
        "target_value": values,
        "duration_time": ms,
    }


def test_strategy_runs_in_numeric_node_order() -> None:
    doc = {
        "state_10": _node([1], [0], "position", [10], 100),
        "state_2": _node([1, 3], [0, 1], "current", [200, 100], 500),
        "state_9": _node([2], [1], "speed", [30], 250),
    }
    s = parse_strategy(doc)
    assert [st.name for st in s.steps] == ["state_2", "state_9", "state_10"]
    assert s.steps[0].command.mode is ControlMode.CURRENT
    assert dict(s.steps[0].command.targets) == {
        "finger_left_middle_joint": 200.0,
        "finger_middle_front_joint": 100.0,
    }
    assert s.steps[1].command.mode is ControlMode.VELOCITY
    assert s.duration_s == pytest.approx(0.85)


@pytest.mark.parametrize(
    ("doc", "hint"),
    [
        ({"stat_1": _node([1], [0], "position", [1], 10)}, "not a node name"),
        ({"state_1": _node([1], [0], "torque", [1], 10)}, "target_type 'torque'"),
        ({"state_1": {**_node([1], [0], "position", [1], 10), "control_num": 2}}, "2"),
        ({"state_1": _node([7], [0], "position", [1], 10)}, r"no joint \(7, 0\)"),
        ({"state_1": _node([1], [0], "position", [1], 0)}, "positive"),
        ({"state_1": _node([0], [0], "force", [1], 10)}, "does not take force"),
        ({"state_1": _node([1], [0], "position", [100], 10)}, "out of range"),
        ({"state_1": {**_node([1], [0], "position", [1], 10), "colour": 1}}, "unknown field"),
        ({}, "no state_N"),
        (
            {
                "state_1": _node([1], [0], "position", [1], 10),
                "state_01": _node([1], [0], "position", [1], 10),
            },
            "same number",
        ),
    ],
)
def test_bad_strategies_say_where(doc: dict, hint: str) -> None:
    with pytest.raises(StrategyError, match=hint):
        parse_strategy(doc)


def test_strategy_file_round_trip(tmp_path: Path) -> None:
    doc = {
        "state_0": _node([1, 2, 3], [0, 0, 0], "position", [20.0, 20.0, 20.0], 1000),
        "state_1": _node([1, 2], [1, 1], "force", [150.0, 150.0], 2000),
    }
    path = tmp_path / "grasp.json"
    path.write_text(json.dumps(doc))
    s = load_strategy(path)
    assert len(s) == 2 and s.source == str(path)
    back = dump_strategy(s)
    assert back["state_1"]["target_value"] == pytest.approx([150.0, 150.0])
    assert back["state_0"] == doc["state_0"]
    assert {k: v for k, v in back["state_1"].items() if k != "target_value"} == {
        k: v for k, v in doc["state_1"].items() if k != "target_value"
    }


def test_invalid_json_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text("{nope")
    with pytest.raises(StrategyError, match=r"bad\.json: not valid JSON"):
        load_strategy(path)


def test_joint_command_resolves_aliases_and_refuses_duplicates() -> None:
    cmd = JointCommand.create("position", {"L0": 10, "finger_left_front": 5})
    assert list(cmd.targets) == ["finger_left_middle_joint", "finger_left_front_joint"]
    with pytest.raises(ValueError, match="given twice"):
        JointCommand.create(0, [("L0", 1), ("finger_left_middle_joint", 2)])
    with pytest.raises(ValueError, match="unknown joint 'thumb'"):
        JointCommand.create(0, {"thumb": 1})
    with pytest.raises(ValueError, match="not a number"):
        JointCommand.create(0, {"L0": "ten"})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="out of range"):
        JointCommand.create(0, {"L0": float("nan")})
