"""A recording keeps its time step and says where its marks came from (issue #18, point 2)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from host_sdk.dataset import (
    DATASET_STEP_S,
    SIDECAR_FILE,
    SIDECAR_FORMAT,
    DatasetError,
    RecordBuilder,
    load_record,
    write_record,
)
from host_sdk.hand import Hand
from host_sdk.recorder import SessionRecorder

CHEEZ = Path(__file__).parent / "data" / "eagle_shoal" / "Cheez" / "100_432" / "right" / "5"


def _record_states(hand: Hand, rec: SessionRecorder, count: int) -> list[float]:
    """Keep ``rec`` recording until it has ``count`` states; their arrival times, s."""
    arrivals: list[float] = []
    remove = hand.on_state(lambda s: arrivals.append(s.received_s))
    try:
        deadline = time.monotonic() + 30.0
        while rec.samples < count and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        remove()
    assert rec.samples >= count, f"only {rec.samples} states in 30 s"
    return arrivals


def test_a_60_hz_recording_comes_back_with_its_own_time_axis(hand: Hand, tmp_path: Path) -> None:
    with SessionRecorder(hand, step_s=1 / 60) as rec:
        arrivals = _record_states(hand, rec, 60)
    folder = rec.save(tmp_path)
    record = load_record(folder)
    assert record.step_s == pytest.approx(1 / 60)
    # the recorded span (first to last state), not 3.6× longer as with a 0.06 s step
    span = arrivals[-1] - arrivals[0]
    assert record.times_s[-1] == pytest.approx(span, abs=2 / 60)
    info = json.loads((folder / SIDECAR_FILE).read_text())
    assert info["format"] == SIDECAR_FORMAT
    assert info["rate_hz"] == pytest.approx(60.0)
    assert info["steps"] == record.steps
    assert "zero-order hold" in info["resampling"]
    assert info["hand"]["product"] == "3F" and info["hand"]["client_name"] == hand.client_name
    assert info["versions"]["main"] and info["software"]["protocol"] == hand.protocol_version
    assert record.tactile_columns is not None and len(record.tactile_columns) == 16
    assert record.tactile_columns[0] == "left_proximal.0"
    assert record.tactile_columns[-1] == "palm.3"
    assert record.pos_columns is not None and record.pos_columns[0] == "finger_left_back_joint"


def test_a_step_that_disagrees_with_the_sidecar_is_an_error(hand: Hand, tmp_path: Path) -> None:
    with SessionRecorder(hand, step_s=1 / 60) as rec:
        _record_states(hand, rec, 5)
    folder = rec.save(tmp_path)
    with pytest.raises(DatasetError, match=r"recorded with a step of 0\.0166667 s \(60 Hz\)"):
        load_record(folder, step_s=DATASET_STEP_S)
    assert load_record(folder, step_s=1 / 60).step_s == pytest.approx(1 / 60)


def test_the_public_dataset_keeps_its_bytes_and_default_step(tmp_path: Path) -> None:
    record = load_record(CHEEZ)
    assert record.info is None and record.step_s == pytest.approx(0.06)
    out = write_record(record, tmp_path)
    for name in ("tactile.txt", "pos.txt", "label.txt"):
        assert (out / name).read_bytes() == (CHEEZ / name).read_bytes()
    assert load_record(out).step_s == pytest.approx(0.06)


@pytest.mark.parametrize(
    ("content", "hint"),
    [("{", "not a readable JSON"), ('{"format": "other"}', "format 'other'"),
     (json.dumps({"format": SIDECAR_FORMAT, "step_s": 0}), "step_s must be a positive")],
)  # fmt: skip
def test_a_broken_sidecar_is_named(tmp_path: Path, content: str, hint: str) -> None:
    write_record(load_record(CHEEZ), tmp_path)
    (tmp_path / "Cheez/100_432/right/5" / SIDECAR_FILE).write_text(content)
    with pytest.raises(DatasetError, match=hint):
        load_record(tmp_path / "Cheez/100_432/right/5")


def _builder_with_samples(n: int, step: float) -> RecordBuilder:
    b = RecordBuilder(step_s=step)
    for i in range(n):
        b.add(i * step, [0.0] * 16, [0.0] * 8)
    return b


def test_auto_marks_take_the_last_position_command_before_the_current_one() -> None:
    b = _builder_with_samples(100, 0.1)
    b.auto_mark("position", 0.0)  # opening the hand
    b.auto_mark("position", 2.0)  # the pre-grasp
    b.auto_mark("current", 3.0)  # closing
    b.auto_mark("position", 5.0)  # a later position move is not the grasp's
    b.auto_mark("current", 6.0)
    b.mark("lift", 7.0)
    r = b.build(success=True)
    assert r.label is not None
    assert (r.label.position_step, r.label.current_step, r.label.lift_step) == (20, 30, 70)
    assert r.info is not None
    assert r.info["marks"]["position"]["source"].startswith("auto: the last position")
    assert r.info["marks"]["lift"]["source"] == "script"


def test_the_script_s_marks_win() -> None:
    b = _builder_with_samples(100, 0.1)
    b.auto_mark("position", 2.0)
    b.mark("position", 1.0)
    b.mark("position", 1.5)  # a later call moves it
    b.auto_mark("current", 3.0)
    b.mark("lift", 7.0)
    r = b.build(success=False)
    assert r.label is not None and r.label.position_step == 15
    assert r.info is not None and r.info["marks"]["position"]["source"] == "script"


def test_a_session_s_opening_move_is_not_the_position_step(hand: Hand, tmp_path: Path) -> None:
    with SessionRecorder(hand, step_s=0.02) as rec:
        hand.state()
        t_start = time.monotonic()
        hand.move({"L0": -20, "R0": -20, "M0": -20}, wait=True)  # open first
        time.sleep(0.3)
        t_pregrasp = time.monotonic()
        hand.move({"L0": 20, "R0": 20, "M0": 20}, wait=True)
        hand.set_current({"L1": 100, "R1": 100, "M1": 100})
        time.sleep(0.1)
        rec.mark("lift")
        time.sleep(0.1)
    r = rec.record(success=True)
    assert r.label is not None and r.info is not None
    assert r.info["marks"]["position"]["source"].startswith("auto")
    opening_s = t_pregrasp - t_start
    assert r.label.position_step * r.step_s >= opening_s - 0.05  # the pre-grasp, not step 0


def test_the_cli_records_with_the_step_it_is_given(peer, tmp_path: Path, capsys) -> None:
    from host_sdk.cli import main as cli_main

    code = cli_main(
        ["--url", peer.url, "record", str(tmp_path), "--seconds", "1", "--step", "0.02"]
    )
    assert code == 0, capsys.readouterr().err
    info = json.loads((tmp_path / SIDECAR_FILE).read_text())
    assert info["step_s"] == pytest.approx(0.02) and info["rate_hz"] == pytest.approx(50.0)
    assert load_record(tmp_path).step_s == pytest.approx(0.02)
