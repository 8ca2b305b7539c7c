"""A short ``tools.fuzz`` campaign (CI size) against ``dorahand-sim`` in its own process.

Bursts of mutated golden vectors on connections of their own, two at once, each followed by a
fresh SDK session that must work; no failure, flat memory, and every stored configuration the
fuzz's valid ConfigWrites changed is restored by ``dorahand config reset``. The full campaign
(``python -m tools.fuzz --frames 1000000``) is run by hand; its figures are in docs/hil.md.
"""

from __future__ import annotations

import time

import pytest

from hil_tests.flood import SimProcess
from host_sdk.cli import main as dorahand
from tools.fuzz import LATE_GROWTH_LIMIT_KIB, report, run_campaign, stored_configs

pytestmark = pytest.mark.emulator

FRAMES = 8000
"""Inputs of the CI campaign (a few bursts: about 10 s here)."""


def test_a_short_fuzz_campaign_leaves_the_hand_working(hil_metric) -> None:
    with SimProcess(["--seed", "4"]) as sim:
        time.sleep(1.0)
        start = stored_configs(sim.url)
        result = run_campaign(sim.url, FRAMES, connections=2, seed=4, pid=sim.pid)
        print(report(result))
        assert sim.alive()
        assert result.failures == []
        assert result.frames_sent == FRAMES and result.sessions_checked == result.bursts >= 3
        assert result.rejects > 0  # the malformed vectors were answered
        growth = result.late_growth_kib
        assert growth is not None and growth <= LATE_GROWTH_LIMIT_KIB
        hil_metric("fuzz campaign frames/s", result.frames_per_s, "frames/s")
        hil_metric("fuzz campaign sessions checked", result.sessions_checked)
        # whatever the fuzz committed to flash, `dorahand config reset` restores
        for finger in result.changed_configs:
            slot = {"left": 1, "right": 2, "middle": 3}[finger]
            args = ["--url", sim.url, "config", "reset", "--slot", str(slot), "--take-over"]
            assert dorahand(args) == 0
        after = stored_configs(sim.url)
        for finger, cfg in after.items():
            assert cfg.diff(against=start[finger].values) == [], finger
