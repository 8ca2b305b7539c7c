"""``pytest hil_tests --hand-url URL`` against dorahand-sim running in another process.

The tests that need no fault API run and pass; those that do are skipped with the reason.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SELECTION = "report_rate or second_client or hostile or test_sustained"
"""A cheap cross-section: a timing test, a lease test, a host-link test, and one that needs the
fault API (must be skipped)."""


@pytest.mark.slow
def test_hil_suite_against_dorahand_sim_in_another_process(tmp_path: Path) -> None:
    sim = subprocess.Popen(
        [sys.executable, "-m", "firmware_sim.sim_cli", "--tcp", "127.0.0.1:0", "--no-pty"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        assert sim.stdout is not None
        line = sim.stdout.readline()
        match = re.search(r"tcp://[\d.]+:\d+", line)
        assert match, f"dorahand-sim did not say where it listens: {line!r}"
        env = {k: v for k, v in os.environ.items() if k != "DORAHAND_HAND_URL"}
        inner = subprocess.run(
            [
                sys.executable,
                "-m",
                "pytest",
                "-p",
                "no:cacheprovider",
                "-p",
                "no:xdist",
                "-q",
                "-rs",
                str(ROOT / "hil_tests"),
                "--hand-url",
                match.group(0),
                "-k",
                SELECTION,
            ],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=240,
            env=env,
            check=False,
        )
    finally:
        sim.send_signal(signal.SIGINT)
        try:
            sim.wait(10)
        except subprocess.TimeoutExpired:
            sim.kill()
    out = inner.stdout
    assert inner.returncode == 0, out[-3000:] + inner.stderr[-2000:]
    assert "target: external hand at tcp://127.0.0.1:" in out
    assert re.search(r"\b[4-9] passed", out), out[-2000:]
    assert "needs the emulator's fault-injection API" in out
