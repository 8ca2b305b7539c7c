"""The host watchdog's timing logic (the hand's reaction is tested with the main board)."""

from __future__ import annotations

import pytest

from firmware_sim.firmware.main import HostWatchdog, SafeBehaviour


def test_unarmed_watchdog_never_expires() -> None:
    wd = HostWatchdog(0.5)
    assert not wd.armed
    assert not wd.check(100.0)


def test_expires_once_after_the_timeout_and_reports_the_silence_on_return() -> None:
    wd = HostWatchdog(0.5, SafeBehaviour.STOP)
    wd.feed(1.0)
    assert not wd.check(1.5)
    assert wd.check(1.501)
    assert wd.expired and wd.expiries == 1
    assert not wd.check(2.0)  # only once
    assert wd.feed(3.0) == pytest.approx(2.0)
    assert not wd.expired
    assert wd.feed(3.1) is None


def test_disarm_and_configure() -> None:
    wd = HostWatchdog()
    wd.feed(0.0)
    wd.disarm()
    assert not wd.check(10.0)
    wd.configure(0.2, SafeBehaviour.HOLD)
    assert wd.timeout_s == 0.2
    with pytest.raises(ValueError):
        wd.configure(0.0, SafeBehaviour.HOLD)
