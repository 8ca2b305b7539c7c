"""Golden traces (tools/golden.py): seeded 3F and 2F scenarios — moves in every mode, a hot swap,
an overload, a CAN fault, a host session — produce exactly the recorded joint angles and motor
currents per ms, CAN frames with their times and host-stream bytes, in both builds.

After a deliberate behaviour change: ``python -m tools.golden --update``, in a commit of its own
that says why.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import dorahand_native as native
from tools import golden


def _record(pure: bool) -> dict[str, object]:
    env = dict(os.environ)
    env[native.PURE_PYTHON_ENV] = "1" if pure else "0"
    out = subprocess.run(
        [sys.executable, "-m", "tools.golden", "--json"],
        env=env,
        cwd=native.ROOT_DIR,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    ).stdout
    data: dict[str, object] = json.loads(out)
    return data


def _check(pure: bool) -> None:
    run = _record(pure)
    assert str(run["build"]).startswith("pure Python" if pure else "compiled")
    diffs = golden.differences(golden.load()["scenarios"], run["scenarios"])  # type: ignore[arg-type]
    assert not diffs, f"{run['build']}: " + "; ".join(diffs)


def test_the_pure_python_simulator_reproduces_the_golden_traces() -> None:
    _check(pure=True)


@pytest.mark.skipif(
    native.stale_reason() is not None, reason="no current compiled build (make setup)"
)
def test_the_compiled_simulator_reproduces_the_golden_traces() -> None:
    _check(pure=False)


def test_the_traces_cover_every_stream_of_both_variants() -> None:
    stored = golden.load()["scenarios"]
    assert set(stored) == {"3f", "2f"}
    for streams in stored.values():
        assert set(streams) == set(golden.STREAMS)
        assert all(s["records"] > 50 for s in streams.values())


def test_a_difference_names_the_stream_and_the_first_window() -> None:
    stored = golden.load()["scenarios"]
    changed = json.loads(json.dumps(stored))
    changed["3f"]["can"]["sha256"] = "0" * 64
    changed["3f"]["can"]["windows"][4] = "0" * golden.WINDOW_HEX
    assert golden.differences(stored, changed) == [
        f"3f/can: differs from 400 ms on (records {stored['3f']['can']['records']} stored, "
        f"{stored['3f']['can']['records']} now)"
    ]
