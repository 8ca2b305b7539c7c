"""Fixtures of the studio's server tests: the app over a Hand connected to a FakeHandPeer."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

pytest.importorskip("fastapi", reason="the studio extra (fastapi) is not installed")

from fastapi.testclient import TestClient

from host_sdk.hand import Hand
from host_sdk.studio.app import PAGE_HEADER, create_app
from host_sdk.studio.studio import CLIENT_NAME, Studio
from tests.sdk.fake_hand_peer import FakeHandPeer


@pytest.fixture
def peer() -> Iterator[FakeHandPeer]:
    p = FakeHandPeer()
    yield p
    p.close()


@pytest.fixture
def studio(peer: FakeHandPeer) -> Iterator[Studio]:
    hand = Hand.connect(peer.url, control="watch", client_name=CLIENT_NAME, timeout=2.0)
    s = Studio(hand)
    yield s
    s.close()
    hand.close()


@pytest.fixture
def client(studio: Studio) -> Iterator[TestClient]:
    with TestClient(create_app(studio)) as c:
        yield c


class Page:
    """One open page: its websocket and its id (sent with every request)."""

    def __init__(self, client: TestClient, ws: Any, hello: dict[str, Any]) -> None:
        self.client = client
        self.ws = ws
        self.hello = hello
        self.id: str = hello["page"]

    def post(self, path: str, body: Any = None) -> Any:
        return self.client.post(
            path, json={} if body is None else body, headers={PAGE_HEADER: self.id}
        )

    def get(self, path: str) -> Any:
        return self.client.get(path, headers={PAGE_HEADER: self.id})

    def receive_until(
        self, pred: Callable[[dict[str, Any]], bool], limit: int = 400
    ) -> dict[str, Any]:
        for _ in range(limit):
            msg = self.ws.receive_json()
            if pred(msg):
                return msg
        raise AssertionError("no such message on the page's stream")


@pytest.fixture
def open_page(client: TestClient) -> Callable[[], contextlib.AbstractContextManager[Page]]:
    @contextlib.contextmanager
    def opener() -> Iterator[Page]:
        with client.websocket_connect("/ws") as ws:
            hello = ws.receive_json()
            assert hello["type"] == "hello"
            yield Page(client, ws, hello)

    return opener


def wait_until(pred: Callable[[], bool], timeout: float = 3.0) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError("condition not met in time")
        time.sleep(0.01)
