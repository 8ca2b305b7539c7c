"""The compiled (mypyc) build of the simulator: it computes what the sources compute, bit for bit,
and a build that no longer matches its sources never runs (dorahand_native)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import dorahand_native as native

TRACE_SCRIPT = r"""
import hashlib, socket, struct
from firmware_sim.assembly.hand import VirtualHand
from dorahand_native import native_status
from protocol.host import JointMode, encode_message, messages

digest = hashlib.sha256()
with VirtualHand.start("3f", seed=11, pty=False) as hand:
    sock = socket.create_connection(hand.tcp_server.address)
    sock.setblocking(False)
    sock.sendall(encode_message(messages.Hello(protocol_version=1, client_name="trace"), 1))
    hand.advance(0.6)
    targets = (messages.JointTarget(1, 0, JointMode.POSITION, 30.0),
               messages.JointTarget(2, 1, JointMode.POSITION, -20.0),
               messages.JointTarget(3, 0, JointMode.VELOCITY, 15.0))
    sock.sendall(encode_message(messages.JointControl(targets=targets), 2))
    hand.faults.external_torque(2, 1, 0.5)
    hand.faults.contact_force(1, 0, 0.01, 2.0)
    for _ in range(300):
        hand.advance(0.002)
        for slot in sorted(hand.main.wiring):
            plant = hand.main.wiring[slot].finger.plant
            for j in (0, 1):
                digest.update(struct.pack("<dd", plant.joints[j].angle_rad,
                                          plant.motor_current_a(j)))
        try:
            while data := sock.recv(1 << 16):
                digest.update(data)
        except BlockingIOError:
            pass
    sock.close()
print(native_status().compiled, digest.hexdigest())
"""


def _trace(pure: bool) -> tuple[bool, str]:
    env = dict(os.environ)
    env[native.PURE_PYTHON_ENV] = "1" if pure else "0"
    out = subprocess.run(
        [sys.executable, "-c", TRACE_SCRIPT],
        env=env,
        cwd=native.ROOT_DIR,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout.split()
    return out[0] == "True", out[1]


@pytest.mark.skipif(
    native.stale_reason() is not None, reason="no current compiled build (make setup)"
)
def test_the_compiled_build_computes_exactly_what_the_sources_compute() -> None:
    compiled, compiled_digest = _trace(pure=False)
    pure, pure_digest = _trace(pure=True)
    assert compiled and not pure
    # Every joint angle and motor current of three fingers, each 2 ms for 0.6 s, and every byte
    # of the state stream, identical: the same IEEE-double arithmetic in the same order.
    assert compiled_digest == pure_digest


def test_the_pure_python_switch_is_honoured() -> None:
    pure, _digest = _trace(pure=True)
    assert not pure


def _manifest_in(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, manifest: object) -> None:
    path = tmp_path / "manifest.json"
    path.write_text(json.dumps(manifest))
    monkeypatch.setattr(native, "MANIFEST_PATH", path)


def _digests() -> dict[str, str]:
    return {n: native.source_digest(n) for n in native.compiled_module_names()}


def test_a_changed_source_makes_the_build_stale(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    digests = _digests()
    digests["firmware_sim.plant.joint"] = "0" * 64
    _manifest_in(
        tmp_path, monkeypatch, {"interpreter": native.interpreter_tag(), "modules": digests}
    )
    assert native.stale_reason() == "firmware_sim/plant/joint.py changed since the build"


def test_a_build_for_another_interpreter_is_stale(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _manifest_in(tmp_path, monkeypatch, {"interpreter": ".cpython-312-x.so", "modules": _digests()})
    reason = native.stale_reason()
    assert reason is not None and "cpython-312" in reason


def test_an_unreadable_or_missing_manifest_is_stale(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _manifest_in(tmp_path, monkeypatch, ["not", "a", "manifest"])
    assert "unreadable build manifest" in str(native.stale_reason())
    monkeypatch.setattr(native, "MANIFEST_PATH", tmp_path / "absent.json")
    assert "no compiled build" in str(native.stale_reason())


def test_a_new_module_makes_the_build_stale(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    digests = _digests()
    digests.pop("firmware_sim.plant.joint")
    _manifest_in(
        tmp_path, monkeypatch, {"interpreter": native.interpreter_tag(), "modules": digests}
    )
    assert native.stale_reason() == "the set of modules changed since the build"


def test_the_guard_never_compiles_itself_or_the_programs() -> None:
    names = native.compiled_module_names()
    assert "protocol.docgen" not in names
    assert "firmware_sim.sim_cli" not in names
    assert all(not n.endswith("__init__") for n in names)
    assert "firmware_sim.plant.joint" in names
    assert "firmware_sim.firmware.finger.firmware" in names


def test_the_status_line_says_which_build_runs() -> None:
    status = native.native_status()
    line = status.describe()
    if status.compiled:
        assert line.startswith("compiled (mypyc, ")
    else:
        assert line.startswith("pure Python (")
