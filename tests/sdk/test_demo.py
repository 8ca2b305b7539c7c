"""The make-demo grasp script runs start to finish on a hand and exits 0."""

from __future__ import annotations

from host_sdk.cli import main as cli_main
from host_sdk.demo import main
from protocol.host import JointMode
from protocol.host import messages as m
from tests.sdk.fake_hand_peer import FakeHandPeer


def test_demo_script_grasps_and_releases(peer: FakeHandPeer, capsys) -> None:
    assert main(["--url", peer.url, "--hold", "0.2"]) == 0
    out = capsys.readouterr().out
    for phase in ("[open", "[pre-grasp", "[close", "[hold", "demo done"):
        assert phase in out
    modes = [{t.mode for t in c.targets} for c in peer.received_of(m.JointControl)]
    assert {JointMode.POSITION} in modes and {JointMode.CURRENT} in modes
    assert peer.received_of(m.Release)


def test_demo_subcommand_and_its_failure_line(peer: FakeHandPeer, capsys) -> None:
    assert cli_main(["--url", peer.url, "demo", "--hold", "0.1"]) == 0
    assert main(["--url", "tcp://127.0.0.1:1"]) == 1
    assert "nothing listens" in capsys.readouterr().err
