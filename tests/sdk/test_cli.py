"""The dorahand CLI against FakeHandPeer: output shapes, exit status, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from host_sdk.cli import main
from protocol.host import RejectCode
from protocol.host import messages as m
from tests.sdk.fake_hand_peer import FakeHandPeer

FIXTURE = Path(__file__).parent / "data" / "eagle_shoal" / "Cheez" / "100_432" / "right" / "5"


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_state_json_has_the_documented_shape(peer: FakeHandPeer, capsys) -> None:
    code, out, _ = _run(capsys, "--url", peer.url, "state", "--json")
    assert code == 0
    doc = json.loads(out)
    assert set(doc) >= {"joints", "tactile", "fingers_present", "faults", "timestamp", "seq"}
    j = doc["joints"]["finger_left_middle_joint"]
    assert set(j) >= {"position_deg", "velocity_dps", "current_ma", "mode"}
    assert doc["fingers_present"] == ["palm", "left", "right", "middle"]


def test_versions_and_state_watch_without_taking_control(peer: FakeHandPeer, capsys) -> None:
    assert _run(capsys, "--url", peer.url, "versions")[0] == 0
    assert _run(capsys, "--url", peer.url, "state")[0] == 0
    assert not peer.received_of(m.LeaseAcquire)


def test_move_sends_targets_and_waits(peer: FakeHandPeer, capsys) -> None:
    code, out, _ = _run(capsys, "--url", peer.url, "move", "L0=20", "M1=-5", "--wait")
    assert code == 0 and "L0=20" in out
    (ctl,) = peer.received_of(m.JointControl)
    assert {(t.slot, t.joint, t.value) for t in ctl.targets} == {(1, 0, 20.0), (3, 1, -5.0)}


@pytest.mark.parametrize(
    ("argv", "hint"),
    [
        (["move", "L0=120"], "out of range [-90, 90]"),
        (["move", "thumb=1"], "unknown joint 'thumb'"),
        (["move", "L0"], "expected NAME=VALUE"),
        (["set", "--report-rate", "99"], "[1, 60] Hz"),
        (["gesture", "ROCK"], "needs the 5-finger hand"),
        (["grasp", "--distance", "300"], "[0, 200] mm"),
    ],
)
def test_user_mistakes_are_one_line_and_exit_1(
    peer: FakeHandPeer, capsys, argv: list[str], hint: str
) -> None:
    code, _, err = _run(capsys, "--url", peer.url, *argv)
    assert code == 1
    assert hint in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not peer.received_of(m.JointControl)


def test_a_rejection_is_one_line(peer: FakeHandPeer, capsys) -> None:
    peer.rejects[m.Reset] = (RejectCode.BUSY, "still homing")
    code, _, err = _run(capsys, "--url", peer.url, "reset")
    assert code == 1 and "reset rejected by the hand: still homing (code 10)" in err


def test_no_url_and_nothing_listening(capsys, monkeypatch) -> None:
    monkeypatch.delenv("DORAHAND_URL", raising=False)
    code, _, err = _run(capsys, "state")
    assert code == 1 and "no hand given" in err
    code, _, err = _run(capsys, "--url", "tcp://127.0.0.1:1", "state")
    assert code == 1 and "nothing listens on tcp://127.0.0.1:1" in err
    code, _, err = _run(capsys, "--url", "http://x", "state")
    assert code == 1 and "accepted:" in err


def test_another_client_in_control_needs_take_over(peer: FakeHandPeer, hand, capsys) -> None:
    code, _, err = _run(capsys, "--url", peer.url, "reset")
    assert code == 1 and "'test' controls the hand" in err and "--take-over" in err
    assert _run(capsys, "--url", peer.url, "stop")[0] == 0  # e-stop works from anyone
    assert _run(capsys, "--url", peer.url, "reset", "--take-over")[0] == 0


def test_grasp_stop_release_set_vector_gesture(peer: FakeHandPeer, capsys) -> None:
    u = ["--url", peer.url]
    assert _run(capsys, *u, "grasp", "--posture", "two", "--current", "150", "100")[0] == 0
    assert _run(capsys, *u, "grasp", "--posture", "two_opposite")[0] == 0
    assert _run(capsys, *u, "stop", "L1")[0] == 0
    assert _run(capsys, *u, "release")[0] == 0
    assert _run(capsys, *u, "set", "--report-rate", "30", "--speed", "120")[0] == 0
    assert _run(capsys, *u, "set", "--max-current", "L0=600", "L1=300")[0] == 0
    vec = ["0", "0", "9999", "9999", "9999", "30", "9999", "9999", "9999", "9999"]
    assert _run(capsys, *u, "vector", *vec)[0] == 0
    assert _run(capsys, *u, "gesture", "open")[0] == 0
    assert peer.received_of(m.SetPosture)
    assert peer.received_of(m.GraspCurrent)
    assert peer.report_rate_hz == 30
    speeds = peer.received_of(m.SetSpeed)[-1].speeds
    assert len(speeds) == 8 and {s.speed_dps for s in speeds} == {120.0}
    vector_cmd = peer.received_of(m.JointControl)[0]
    assert [(t.slot, t.joint, t.value) for t in vector_cmd.targets] == [(1, 1, 30.0)]


def test_gesture_list_and_strategy_check_need_no_hand(capsys, tmp_path: Path) -> None:
    code, out, _ = _run(capsys, "gesture", "--list")
    assert code == 0 and "POINTER" in out
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"state_0": {
        "control_num": 1, "finger_id": [1], "joint_id": [0], "target_type": "position",
        "target_value": [10], "duration_time": 100}}))  # fmt: skip
    code, out, _ = _run(capsys, "run", str(path), "--check")
    assert code == 0 and "1 steps, 0.1 s per pass" in out
    path.write_text("{}")
    code, _, err = _run(capsys, "run", str(path), "--check")
    assert code == 1 and "no state_N nodes" in err


def test_run_strategy_on_the_hand(peer: FakeHandPeer, capsys, tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"state_0": {
        "control_num": 2, "finger_id": [1, 2], "joint_id": [0, 0], "target_type": "position",
        "target_value": [10, 12], "duration_time": 30}}))  # fmt: skip
    code, out, _ = _run(capsys, "--url", peer.url, "run", str(path), "--repeat", "2")
    assert code == 0 and out.count("state_0") == 2
    assert len(peer.received_of(m.JointControl)) == 2


def test_config_read_write_save_load_diff(peer: FakeHandPeer, capsys, tmp_path: Path) -> None:
    u = ["--url", peer.url]
    code, out, _ = _run(capsys, *u, "config", "diff", "left")
    assert code == 0 and "same as the catalogue's template values" in out
    assert _run(capsys, *u, "config", "write", "left", "j0.current.max_current=650")[0] == 0
    code, out, _ = _run(capsys, *u, "config", "diff", "left")
    assert "j0.current.max_current: 650" in out
    f = tmp_path / "left.json"
    assert _run(capsys, *u, "config", "save", "left", str(f))[0] == 0
    code, out, _ = _run(capsys, "config", "diff", str(f), "--json")
    assert json.loads(out)[0]["value"] == 650
    assert _run(capsys, *u, "config", "load", str(f), "--finger", "right")[0] == 0
    assert peer.config[2]["j0.current.max_current"] == 650
    code, _, err = _run(capsys, *u, "config", "write", "left", "j0.current.max_current=9000")
    assert code == 1 and "j0.current.max_current" in err


def test_rtkp_and_network(peer: FakeHandPeer, capsys) -> None:
    u = ["--url", peer.url]
    code, out, _ = _run(capsys, *u, "rtkp", "get", "middle", "--json")
    assert code == 0 and all(k.startswith("rtkp.") for k in json.loads(out))
    assert _run(capsys, *u, "rtkp", "clear", "middle")[0] == 0
    code, out, _ = _run(capsys, *u, "network")
    assert "192.168.1.20" in out
    assert _run(capsys, *u, "network", "--ip", "10.0.0.9", "--netmask", "255.255.255.0")[0] == 0
    assert peer.network[0] == "10.0.0.9"


def test_record_then_plot(peer: FakeHandPeer, capsys, tmp_path: Path) -> None:
    u = ["--url", peer.url]
    argv = ["record", str(tmp_path), "--seconds", "0.3", "--object", "Cup", "--current", "50",
            "--weight", "120", "--direction", "top", "--attempt", "3"]  # fmt: skip
    code, out, _ = _run(capsys, *u, *argv)
    assert code == 0, out
    folder = tmp_path / "Cup" / "50_120" / "top" / "3"
    assert (folder / "tactile.txt").is_file() and (folder / "pos.txt").is_file()
    code, out, _ = _run(capsys, "plot", str(folder))
    assert code == 0 and (folder / "tactile.png").is_file() and (folder / "pos.png").is_file()


def test_plot_the_public_dataset_format(capsys, tmp_path: Path) -> None:
    code, _, _ = _run(capsys, "plot", str(FIXTURE), "--out", str(tmp_path))
    assert code == 0 and (tmp_path / "tactile.png").read_bytes()[:4] == b"\x89PNG"
    code, _, err = _run(capsys, "plot", str(tmp_path / "nothing"))
    assert code == 1 and "no tactile.txt" in err


def test_monitor_for_a_moment(peer: FakeHandPeer, capsys) -> None:
    code, out, _ = _run(capsys, "--url", peer.url, "monitor", "--seconds", "0.3", "--refresh", "10")
    assert code == 0 and "finger_right_front_joint" in out
