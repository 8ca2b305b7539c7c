"""What a new user trips over first (issue #18), against the emulator in virtual time.

Every hand here is a :class:`VirtualHand` in virtual time driven through ``sim.connect()``: its
clock runs on a background thread in step with the wall clock, so the SDK's waits see the
hand's time pass (and a slow machine slows the hand instead of making it skip ticks).
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_sim.assembly.hand import VirtualHand
from host_sdk import FingerConfig, Hand
from host_sdk.cli import main as cli_main
from host_sdk.errors import (
    ConnectionFailed,
    ConnectionLost,
    LeaseError,
    MoveIncomplete,
    StaleState,
)
from host_sdk.hand import DEFAULT_TOLERANCE_DEG, default_client_name
from host_sdk.vendor import gesture
from protocol.host import messages as m
from tests.sdk.fake_hand_peer import FakeHandPeer

SPEC_PRECISION_DEG = 0.1
"""Joint-angle precision of the Hall sensors, ± ° (hand-spec §1)."""

LOADED_TIMEOUT_S = 60.0
"""Wall-clock timeout of the waits here: a loaded machine slows the emulated hand (it slips
rather than skipping ticks), so a wait's default timeout, in wall-clock seconds, could run out
first; what these tests check does not depend on it."""


@pytest.fixture
def sim() -> Iterator[VirtualHand]:
    with VirtualHand.start("3f", seed=3, pty=False) as hand:
        yield hand


def test_sim_connect_gives_a_working_hand_and_gives_the_clock_back(sim: VirtualHand) -> None:
    with sim.connect() as hand:
        assert set(hand.fingers_present) == {"palm", "left", "right", "middle"}
        t0 = sim.now
        hand.move({"M0": 20}, wait=True, timeout=LOADED_TIMEOUT_S)
        assert sim.now > t0  # the hand's time ran while the client waited
        finger = sim.faults.unplug(2)  # the fault API works from this thread meanwhile
        sim.advance(0.2)  # waits for 0.2 s of the hand's time
        assert 2 not in sim.operational_slots()
        sim.faults.plug(2, finger)
        assert sim.run_until(lambda: 2 in sim.operational_slots(), 2.0)
    t1 = sim.now
    time.sleep(0.05)
    assert sim.now == t1  # closed: the clock is the script's again
    sim.advance(0.01)
    assert sim.now == pytest.approx(t1 + 0.01)


def test_a_hello_nobody_answers_explains_the_stopped_clock(sim: VirtualHand) -> None:
    with pytest.raises(ConnectionFailed, match=r"clock is not running.*sim\.connect\(\)"):
        Hand.connect(sim.url, timeout=0.3)


def test_release_leaves_the_joints_and_open_opens_the_hand(sim: VirtualHand) -> None:
    with sim.connect() as hand:
        hand.move({"L0": 40, "L1": 40, "M0": 40, "M1": 40}, wait=True, timeout=LOADED_TIMEOUT_S)
        hand.release()
        time.sleep(0.4)
        s = hand.state()
        for alias in ("L0", "L1", "M0", "M1"):  # motors off: nothing opens
            assert s.joints[alias].position_deg == pytest.approx(40, abs=2.0)
        opened = hand.open(wait=True, timeout=LOADED_TIMEOUT_S)
        assert opened is not None
        for name, target in gesture("OPEN").positions_deg.items():
            assert abs(opened.joints[name].position_deg - target) <= SPEC_PRECISION_DEG


def test_move_wait_returns_within_the_spec_precision(sim: VirtualHand) -> None:
    assert DEFAULT_TOLERANCE_DEG == SPEC_PRECISION_DEG
    with sim.connect() as hand:
        s = hand.move({"L0": 30, "R0": 30, "M0": 30}, wait=True, timeout=LOADED_TIMEOUT_S)
        assert s is not None
        for alias in ("L0", "R0", "M0"):
            assert abs(s.joints[alias].position_deg - 30) <= SPEC_PRECISION_DEG


def test_a_blocked_move_ends_early_naming_only_the_blocked_joints(sim: VirtualHand) -> None:
    sim.faults.place_object("cylinder", diameter_mm=62)
    with sim.connect() as hand:
        hand.move({"LP": 0, "RP": 0}, wait=True, timeout=LOADED_TIMEOUT_S)
        with pytest.raises(MoveIncomplete) as info:
            hand.move({"LP": 0, "L0": 80, "M0": 80}, wait=True, timeout=LOADED_TIMEOUT_S)
        err = info.value
        assert err.blocked  # ended because blocked, not at the (long) timeout
        assert set(err.missed) == {"L0", "M0"}  # the palm base arrived: not named
        assert "LP" not in str(err)
        for alias, (pos, target) in err.missed.items():
            assert target - pos > 1.0
            assert re.search(rf"{alias} at {pos:.2f}° \({target - pos:.2f}° short", str(err))


# ---------------------------------------------------------------- staleness and identity


def test_a_state_from_a_link_gone_quiet_is_refused_saying_how_old(peer: FakeHandPeer) -> None:
    with Hand.connect(peer.url, stale_after_s=0.2) as hand:
        assert hand.state().age_s < hand.max_state_age_s
        peer.streaming = False
        time.sleep(hand.max_state_age_s + 0.1)
        with pytest.raises(StaleState, match=r"is \d\.\d\d s old") as info:
            hand.state(timeout=0.1)
        assert info.value.state is hand.last_state
        assert info.value.age_s > hand.max_state_age_s
        peer.streaming = True
        assert hand.state(timeout=10.0).age_s < hand.max_state_age_s  # fresh again


def test_a_dropped_link_makes_state_raise(peer: FakeHandPeer) -> None:
    with Hand.connect(peer.url) as hand:
        hand.state()
        peer.drop_connections()
        deadline = time.monotonic() + 2.0
        while hand.connected and time.monotonic() < deadline:
            time.sleep(0.01)
        with pytest.raises(ConnectionLost):
            hand.state()


def test_default_client_names_say_program_host_and_pid(peer: FakeHandPeer) -> None:
    name = default_client_name()
    assert re.fullmatch(rf".+@.+:{os.getpid()}", name) and len(name.encode()) <= 32
    assert default_client_name("x" * 60).endswith(f":{os.getpid()}")
    assert len(default_client_name("x" * 60).encode()) <= 32
    with Hand.connect(peer.url) as hand:
        assert hand.client_name == name
    with Hand.connect(peer.url, client_name="cell-3 robot") as hand:
        assert hand.client_name == "cell-3 robot"
    hellos = [h.client_name for h in peer.received_of(m.Hello)]
    assert hellos[-2:] == [name, "cell-3 robot"]


def test_the_cli_lease_hint_names_the_holder_and_its_own_flag(
    peer: FakeHandPeer, capsys: pytest.CaptureFixture[str]
) -> None:
    with Hand.connect(peer.url, client_name="grasp-bot@lab1"):
        code = cli_main(["--url", peer.url, "move", "L0=10"])
    err = capsys.readouterr().err
    assert code == 1
    assert "grasp-bot@lab1" in err and "--take-over" in err
    assert "control=" not in err and "take_over" not in err


def test_on_close_runs_after_the_client_closed(peer: FakeHandPeer) -> None:
    seen: list[bool] = []
    hand = Hand.connect(peer.url)
    hand.on_close(lambda: seen.append(hand.connected))
    hand.close()
    hand.close()
    assert seen == [False]


def test_a_lease_error_from_the_emulator_names_the_holder(sim: VirtualHand) -> None:
    with sim.connect(client_name="grasp-bot@lab1"), pytest.raises(LeaseError) as info:
        Hand.connect(sim.url)
    assert info.value.holder == "grasp-bot@lab1"


def test_a_fresh_board_diffed_against_its_own_baseline_is_empty(
    sim: VirtualHand, tmp_path: Path
) -> None:
    with sim.connect() as hand:
        fresh = hand.config_read("left")
        assert fresh.diff(fresh) == []
        fresh.save(tmp_path / "left.json")
        hand.config_write("left", {"j0.current.max_current": 650})
        (change,) = hand.config_read("left").diff(FingerConfig.load(tmp_path / "left.json"))
        assert (change.name, change.value, change.factory) == ("j0.current.max_current", 650, 700)
        assert str(change) == "j0.current.max_current: 650 mA (was 700)"
        template = fresh.diff()  # documented: the board's factory calibration shows
        assert {d.name for d in template} >= {"j0.position.offset", "j0.current.max_current"}
        assert all(d.reference == "catalogue default" for d in template)


# ---------------------------------------------------------------- smaller things


def test_a_state_prints_as_one_short_line_and_dumps_in_full(hand: Hand) -> None:
    state = hand.state()
    line = repr(state)
    assert "\n" not in line and len(line) < 200
    assert line.startswith("<HandState 3F seq=") and "L0=" in line and "age=" in line
    dump = state.dump()
    for js in state.joints.values():
        assert js.name in dump
    for module in state.tactile:
        assert module in dump


def test_help_texts_have_no_rest_markup(capsys: pytest.CaptureFixture[str]) -> None:
    for command in ("dbc", "release", "open", "record", "plan"):
        with pytest.raises(SystemExit):
            cli_main([command, "--help"])
        out = capsys.readouterr().out
        assert "``" not in out and ":class:" not in out and ":func:" not in out, command
    with pytest.raises(SystemExit):
        cli_main(["release", "--help"])
    assert "it does not open the hand" in " ".join(capsys.readouterr().out.split())
