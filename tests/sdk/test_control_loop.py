"""ControlLoop: absolute deadlines, missed-deadline accounting, commands sent without blocking."""

from __future__ import annotations

import pytest

from host_sdk.commands import JointCommand
from host_sdk.control_loop import ControlLoop
from host_sdk.errors import CommandRejected
from host_sdk.hand import Hand
from host_sdk.state import HandState
from protocol.host import RejectCode
from protocol.host import messages as m
from tests.sdk.fake_hand_peer import FakeHandPeer


class FakeClock:
    """Virtual time: sleep advances it; each fn call can cost a scripted amount."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt


def test_deadlines_are_absolute_and_missed_ones_are_counted(hand: Hand) -> None:
    clock = FakeClock()
    costs = iter([0.001] * 5 + [0.060] + [0.001] * 20)  # one 60 ms stall at 60 Hz

    def fn(state: HandState) -> JointCommand:
        clock.t += next(costs)
        return JointCommand.create("position", {"L0": 10})

    loop = ControlLoop(hand, fn, 60, clock=clock, sleep=clock.sleep)
    stats = loop.run(iterations=20)
    assert stats.iterations == 20 and stats.commands_sent == 20
    assert stats.missed_deadlines == 2  # it overruns the next two 16.7 ms slots entirely
    assert stats.period_mean_ms == pytest.approx(1000 / 60, rel=0.2)
    assert stats.state_age_p99_ms < 1000
    assert "missed deadlines" in str(stats)


def test_a_real_60hz_loop_against_the_peer(peer: FakeHandPeer, hand: Hand) -> None:
    n = len(peer.received_of(m.JointControl))

    def fn(state: HandState) -> JointCommand:
        return JointCommand.create("position", {"M0": 5})

    stats = ControlLoop(hand, fn, 60).run(duration_s=0.25)
    assert 10 <= stats.iterations <= 16
    assert len(peer.received_of(m.JointControl)) >= n + stats.commands_sent - 2


def test_a_rejected_loop_command_stops_the_loop(peer: FakeHandPeer, hand: Hand) -> None:
    peer.rejects[m.JointControl] = (RejectCode.CONFIG_BROKEN, "rewrite the config")

    def fn(state: HandState) -> JointCommand:
        return JointCommand.create("current", {"L1": 50})

    with pytest.raises(CommandRejected, match="rewrite the config"):
        ControlLoop(hand, fn, 60).run(duration_s=1.0)


def test_background_loop_start_stop(hand: Hand) -> None:
    with ControlLoop(hand, lambda s: None, 120) as loop:
        hand.state()
    assert loop.stats().iterations >= 0
    with pytest.raises(ValueError, match="rate_hz"):
        ControlLoop(hand, lambda s: None, 0)
