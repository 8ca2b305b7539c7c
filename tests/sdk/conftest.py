"""Fixtures of the SDK tests: a FakeHandPeer (test double of the hand's link) and clients."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from host_sdk.hand import Hand
from tests.sdk.fake_hand_peer import FakeHandPeer


@pytest.fixture
def peer() -> Iterator[FakeHandPeer]:
    p = FakeHandPeer()
    yield p
    p.close()


@pytest.fixture
def hand(peer: FakeHandPeer) -> Iterator[Hand]:
    h = Hand.connect(peer.url, timeout=2.0, client_name="test")
    yield h
    h.close()
