"""End to end: the ``dorahand`` command line against the emulator, over TCP and the pty.

In process (``host_sdk.cli.main``) against one paced emulated hand for the module, both
transports; and once as the real programs a user runs: ``dorahand-sim`` and ``dorahand`` in
their own processes (``python -m``), over TCP.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator

import pytest

from host_sdk.cli import main as cli_main
from host_sdk.joints import THREE_FINGER
from protocol.host import JointMode
from tests.sdk.emulator import PacedHand
from tools.demo import start_emulator, stop_emulator

MODES = {mode.name.lower() for mode in JointMode}
JOINT_KEYS = {"position_deg", "velocity_dps", "current_ma", "mode"}


@pytest.fixture(scope="module")
def emulator() -> Iterator[PacedHand]:
    with PacedHand("3f", seed=11, tcp="127.0.0.1:0", pty=True) as hand:
        yield hand


@pytest.fixture(scope="module", params=["tcp", "serial"])
def url(request: pytest.FixtureRequest, emulator: PacedHand) -> str:
    return emulator.urls[request.param]


def _check_state_json(doc: dict[str, object], *, healthy: bool = True) -> None:
    """The shape issue 6 gives; ``healthy``: no faults and every finger present as well."""
    assert set(doc) >= {"joints", "tactile", "fingers_present", "faults", "timestamp", "seq"}
    joints = doc["joints"]
    assert isinstance(joints, dict)
    assert set(joints) == {j.name for j in THREE_FINGER.joints}
    for name, joint in joints.items():
        assert set(joint) >= JOINT_KEYS, name
        assert isinstance(joint["position_deg"], float | int)
        assert joint["mode"] in MODES, joint["mode"]
    assert isinstance(doc["fingers_present"], list)
    assert isinstance(doc["tactile"], dict) and isinstance(doc["faults"], dict)
    if healthy:
        assert doc["fingers_present"] == ["palm", "left", "right", "middle"]
        assert "palm" in doc["tactile"] and "left_distal" in doc["tactile"]
        assert doc["faults"] == {}
    assert isinstance(doc["seq"], int) and isinstance(doc["timestamp"], float)


def test_versions(url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["--url", url, "versions"]) == 0
    out = capsys.readouterr().out
    assert "product 3F" in out and "main board 1.0.0" in out
    assert cli_main(["--url", url, "versions", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["boards"]) == {"palm", "left", "right", "middle"}


def test_state_json_shape(url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["--url", url, "state", "--json"]) == 0
    _check_state_json(json.loads(capsys.readouterr().out))


def test_move_wait_then_stop(url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["--url", url, "move", "L0=15", "finger_right_middle_joint=-10", "--wait"]) == 0
    capsys.readouterr()
    assert cli_main(["--url", url, "state", "--json"]) == 0
    joints = json.loads(capsys.readouterr().out)["joints"]
    assert abs(joints["finger_left_middle_joint"]["position_deg"] - 15) <= 0.5
    assert abs(joints["finger_right_middle_joint"]["position_deg"] + 10) <= 0.5
    assert cli_main(["--url", url, "stop"]) == 0
    assert cli_main(["--url", url, "move", "L0=0", "R0=0", "--wait"]) == 0


def test_bad_target_is_one_line_on_stderr(url: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli_main(["--url", url, "move", "L0=120"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out of range" in err[0]


def test_the_real_programs_over_tcp() -> None:
    proc, url = start_emulator(["--no-pty", "--seed", "2"])
    try:
        env = {**os.environ, "DORAHAND_URL": url}

        def dorahand(*args: str) -> subprocess.CompletedProcess[str]:
            cmd = [sys.executable, "-m", "host_sdk.cli", *args]
            done = subprocess.run(
                cmd, check=False, env=env, capture_output=True, text=True, timeout=30
            )
            assert done.returncode == 0, done.stderr
            return done

        assert "product 3F" in dorahand("versions").stdout
        # Shape only: the real-time emulator on a loaded machine may report a starved finger
        # (COMM_TIMEOUT), see tests/sdk/emulator.py.
        _check_state_json(json.loads(dorahand("state", "--json").stdout), healthy=False)
        dorahand("stop")
    finally:
        assert stop_emulator(proc) == 0
