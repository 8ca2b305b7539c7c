"""Recording a session, the live view, strategies run on a hand."""

from __future__ import annotations

import io
import time
from pathlib import Path

from host_sdk.dataset import AttemptKey, load_record
from host_sdk.hand import Hand
from host_sdk.liveview import LiveView, render_state
from host_sdk.recorder import SessionRecorder
from host_sdk.runner import run_strategy
from host_sdk.vendor import parse_strategy
from protocol.host import messages as m
from tests.sdk.fake_hand_peer import FakeHandPeer


def test_recorded_session_is_a_dataset_attempt_with_marks(hand: Hand, tmp_path: Path) -> None:
    with SessionRecorder(hand) as rec:
        hand.move({"L0": 20, "R0": 20, "M0": 20}, wait=True)
        hand.set_current({"L1": 100, "R1": 100, "M1": 100})
        time.sleep(0.15)
        rec.mark("lift")
        time.sleep(0.15)
    key = AttemptKey("Cheez", 100, 432, "right", 0)
    folder = rec.save(tmp_path, key, success=True)
    assert folder == tmp_path / "Cheez" / "100_432" / "right" / "0"
    r = load_record(folder)
    assert r.tactile_mn.shape[1] == 16 and r.positions_deg is not None
    assert r.positions_deg.shape[1] == 8 and r.steps >= 4
    assert r.label is not None and r.label.success
    assert r.label.position_step <= r.label.current_step <= r.label.lift_step
    assert r.tactile_mn[-1, 4] == 20.0  # right finger channel 0 in the peer's state


def test_render_state_shows_every_joint_and_module(hand: Hand) -> None:
    text = render_state(hand.state(), 60.0)
    for needle in ("finger_left_middle_joint", "RP", "palm", "left_distal", "faults: none"):
        assert needle in text


def test_live_view_writes_frames_to_a_stream(hand: Hand) -> None:
    out = io.StringIO()
    frames = LiveView(hand, out, refresh_hz=20).run(duration_s=0.3)
    assert frames >= 2
    assert out.getvalue().count("finger_middle_front_joint") == frames


def test_strategy_steps_are_sent_in_order(peer: FakeHandPeer, hand: Hand) -> None:
    s = parse_strategy(
        {
            "state_0": {"control_num": 1, "finger_id": [1], "joint_id": [0],
                        "target_type": "position", "target_value": [15], "duration_time": 50},
            "state_1": {"control_num": 1, "finger_id": [1], "joint_id": [1],
                        "target_type": "current", "target_value": [80], "duration_time": 50},
        }
    )  # fmt: skip
    n = len(peer.received_of(m.JointControl))
    assert run_strategy(hand, s, repeat=2) == 4
    sent = peer.received_of(m.JointControl)[n:]
    assert [(t.targets[0].slot, t.targets[0].joint, t.targets[0].value) for t in sent] == [
        (1, 0, 15.0), (1, 1, 80.0), (1, 0, 15.0), (1, 1, 80.0)
    ]  # fmt: skip
