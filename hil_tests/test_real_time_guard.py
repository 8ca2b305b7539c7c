"""Real time that says when it is not: a HIL test during which the emulator fell behind the wall
clock fails with "emulator fell N ms behind real time", however its own assertions went.

Run as an inner pytest session with its own emulator (a ``dorahand-sim`` child), which the inner
test freezes for 120 ms (SIGSTOP/SIGCONT: what a machine that takes the emulator's CPU does):
beyond its 50 ms catch-up bound the simulation slips about 70 ms in a test of about 0.3 s.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

INNER = textwrap.dedent(
    """
    import os, signal, time

    def test_frozen(emulated_hand):
        pid = emulated_hand.hand.proc.pid
        os.kill(pid, signal.SIGSTOP)
        time.sleep(0.12)
        os.kill(pid, signal.SIGCONT)
        time.sleep(0.2)

    def test_counters(emulated_hand):
        t = emulated_hand.timing()
        assert t["count"] > 0 and t["missed_ticks"] >= 0 and t["late_ticks"] >= t["missed_ticks"]
    """
)


@pytest.mark.slow
def test_a_test_whose_emulator_fell_behind_fails_saying_so(tmp_path: Path) -> None:
    (tmp_path / "test_inner.py").write_text(INNER, encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-p", "no:xdist", "-q"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    text = out.stdout + out.stderr
    assert out.returncode == 1, text[-3000:]
    assert "ERROR at teardown of test_frozen" in text, text[-3000:]
    assert "emulator fell" in text and "ms behind real time during this test" in text
    behind = float(text.split("emulator fell ", 1)[1].split(" ms", 1)[0])
    assert behind >= 115.0  # the 120 ms freeze, less the tick that was due just after it
    # test_frozen's own call passed; test_counters too: the next test's window starts afresh
    assert "2 passed" in text and "1 error" in text, text[-1500:]
    assert "ERROR at teardown of test_counters" not in text
