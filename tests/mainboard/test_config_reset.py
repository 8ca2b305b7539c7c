"""A committed ConfigWrite changes a finger's stored limits; ConfigReset restores its factory image.

This is what a fuzz client's valid ``ConfigWrite`` with ``commit`` does to a hand (issue 13): later
moves are refused as outside the finger's configured limits, and survive a power cycle. The host
link's ``ConfigReset`` (``Hand.config_reset``, ``dorahand config reset``) puts the board's own
factory configuration back, in RAM and in flash.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from firmware_sim.assembly.hand import VirtualHand
from firmware_sim.firmware.finger.config import factory_config
from protocol.host import JointMode, RejectCode, messages
from tests.mainboard.rawhost import RawHost

UP_S = 0.3
SLOT = 3


@pytest.fixture
def host() -> Iterator[RawHost]:
    with VirtualHand.start("3f", seed=5, pty=False, tcp="127.0.0.1:0") as hand:
        h = RawHost(hand)
        h.hello()
        h.pump(UP_S)
        yield h
        h.close()


def _config(host: RawHost, slot: int) -> dict[str, float]:
    values: dict[str, float] = {}
    page, count = 0, 1
    while page < count:
        reply = host.request(messages.ConfigRead(slot, page), timeout_s=1.0)
        assert isinstance(reply, messages.ConfigPage), reply
        count = reply.page_count
        values.update({p.param.name: p.value for p in reply.params})
        page += 1
    return values


def _move(host: RawHost, deg: float) -> messages.Message:
    target = messages.JointTarget(SLOT, 0, JointMode.POSITION, deg)
    return host.request(messages.JointControl((target,)), timeout_s=1.0)


def _power_cycle(host: RawHost) -> None:
    finger = host.hand.faults.unplug(SLOT)
    host.pump(0.05)
    host.hand.faults.plug(SLOT, finger)
    host.pump(UP_S)


def test_a_committed_config_write_sticks_and_config_reset_restores_the_factory_image(
    host: RawHost,
) -> None:
    factory = _config(host, SLOT)
    expected = factory_config()
    assert all(factory[k] == pytest.approx(v) for k, v in expected.items() if k in factory)
    # the fuzz client's write: joint 0's window ends at 200 (20° with the factory offset −180)
    write = messages.ConfigWrite(
        SLOT, (messages.ParamValue.named("j0.position.angle_max", 200.0),), commit=True
    )
    assert isinstance(host.request(write, timeout_s=2.0), messages.Ack)
    _power_cycle(host)  # stored in flash: it survives
    assert _config(host, SLOT)["j0.position.angle_max"] == pytest.approx(200.0)
    refused = _move(host, 30.0)
    assert isinstance(refused, messages.Reject), refused
    assert f"config reset --slot {SLOT}" in refused.reason  # says why, and what to do
    # reset: the board's own factory image, saved
    reset = host.request(messages.ConfigReset(SLOT, commit=True), timeout_s=2.0)
    assert isinstance(reset, messages.Ack), reset
    assert _config(host, SLOT) == pytest.approx(factory)
    _power_cycle(host)
    assert _config(host, SLOT) == pytest.approx(factory)
    assert isinstance(_move(host, 30.0), messages.Ack)


def test_config_reset_needs_the_lease_and_a_present_finger(host: RawHost) -> None:
    absent = host.request(messages.ConfigReset(6), timeout_s=1.0)
    assert isinstance(absent, messages.Reject)
    assert absent.code in (RejectCode.UNKNOWN_JOINT, RejectCode.FINGER_ABSENT)
    other = RawHost(host.hand)
    other.hello("other")
    assert isinstance(host.request(messages.LeaseAcquire(), timeout_s=1.0), messages.Ack)
    refused = other.request(messages.ConfigReset(SLOT), timeout_s=1.0)
    assert isinstance(refused, messages.Reject) and refused.code is RejectCode.NOT_LEASE_HOLDER
    other.close()
