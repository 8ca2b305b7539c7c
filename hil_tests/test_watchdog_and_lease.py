"""The host watchdog and the control lease.

* The controlling host goes silent: after the configured timeout the hand applies the configured
  behaviour (HOLD: joints keep their positions; STOP: joints stop driving, IDLE) and reports
  WatchdogFired; when the host is heard again it reports HostReturned and takes commands again.
* Two clients: the second cannot command without taking the lease; taking it over is explicit
  and announced to the first, which is then refused.

The silent host is a raw protocol client (it must be able to stop sending); an SDK client watches.
"""

from __future__ import annotations

import time

import pytest

from hil_tests.helpers import POSITION_PRECISION_DEG
from host_sdk.conformance.checks._motion import settle, snapshot
from host_sdk.conformance.link import RawLink
from host_sdk.errors import LeaseError, LeaseRejected
from host_sdk.events import EventKind
from host_sdk.hand import Hand
from protocol.host import JointMode, LeaseRole, WatchdogBehaviour
from protocol.host import messages as m

TIMEOUT_MS = 200
"""The watchdog timeout armed here, ms."""

FIRE_MARGIN_S = 0.15


def _controller(url: str) -> RawLink:
    link = RawLink.open(url, name="hil-controller")
    assert isinstance(link.hello(), m.Welcome)
    assert isinstance(link.request(m.LeaseTakeOver("hil-controller")), m.Ack)
    link.heartbeats.set()
    return link


@pytest.mark.parametrize("behaviour", [WatchdogBehaviour.HOLD, WatchdogBehaviour.STOP])
def test_silent_host_then_return(hand_url, behaviour, hil_metric) -> None:
    with (
        _controller(hand_url) as ctl,
        Hand.connect(hand_url, control="watch", client_name="hil-watcher") as watcher,
    ):
        finger = settle(ctl, 3.0).fingers[0]
        target = m.JointTarget(finger.slot, 0, JointMode.POSITION, 25.0)
        assert isinstance(ctl.request(m.JointControl((target,))), m.Ack)
        settle(ctl, 3.0)
        assert isinstance(ctl.request(m.ConfigureWatchdog(TIMEOUT_MS, behaviour)), m.Ack)
        before = snapshot(settle(ctl, 3.0))
        ctl.heartbeats.clear()
        time.sleep(0.02)
        assert isinstance(ctl.request(m.QueryReportRate()), m.ReportRate)
        silent_from = time.monotonic()
        fired = watcher.expect_event(EventKind.WATCHDOG_FIRED, TIMEOUT_MS / 1e3 + 1.0)
        delay = fired.received_s - silent_from
        hil_metric("watchdog fired after", delay * 1e3, "ms", limit=f"{TIMEOUT_MS} ms")
        assert TIMEOUT_MS / 1e3 * 0.9 <= delay <= TIMEOUT_MS / 1e3 + FIRE_MARGIN_S
        assert isinstance(fired.message, m.WatchdogFired)
        assert fired.message.behaviour is behaviour
        time.sleep(0.3)
        during = watcher.state()
        if behaviour is WatchdogBehaviour.STOP:
            modes = {j.alias: j.mode for j in during.joints.values() if not j.spec.is_palm}
            assert all(md is JointMode.IDLE for md in modes.values()), modes
        else:
            after = snapshot(ctl.latest_state() or m.HandState(0, 0, 0, None, ()))
            worst = max(
                abs(after[k][1] - v[1]) for k, v in before.items() if k in after and k[0] != 0
            )
            hil_metric("HOLD: finger joints' worst drift while silent", worst, "°")
            assert worst <= 5 * POSITION_PRECISION_DEG
        # The host returns: HostReturned, and commands work again.
        ctl.heartbeats.set()
        back = watcher.expect_event(EventKind.HOST_RETURNED, 1.0)
        assert isinstance(back.message, m.HostReturned)
        assert back.message.silent_ms >= TIMEOUT_MS
        target = m.JointTarget(finger.slot, 0, JointMode.POSITION, 5.0)
        assert isinstance(ctl.request(m.JointControl((target,))), m.Ack)
        watcher.wait_for(
            lambda s: abs(s.joints[f"{'LRM'[finger.slot - 1]}0"].position_deg - 5.0) < 0.5,
            3.0,
            "the joint following the returned host",
        )
        ctl.request(m.ConfigureWatchdog(1000, WatchdogBehaviour.HOLD))


def test_second_client_cannot_command_without_the_lease(hand, hand_url) -> None:
    with Hand.connect(hand_url, control="watch", client_name="hil-second") as second:
        assert second.lease.role is LeaseRole.OTHER
        with pytest.raises(LeaseError):
            second.move({"L0": 30.0})  # refused by the SDK before sending
        with pytest.raises(LeaseError):
            second.lease.acquire()  # refused by the hand: LEASE_HELD
        assert second.report_rate() == 60  # watching and querying are allowed
        second.lease.take_over()
        assert second.lease.held
        hand.expect_event(EventKind.LEASE_CHANGED, 1.0)
        assert not hand.lease.held
        with pytest.raises((LeaseError, LeaseRejected)):
            hand.move({"L0": 30.0})
        second.move({"L0": 5.0}, wait=True, timeout=3.0)
    hand.lease.take_over()
    assert hand.lease.held
