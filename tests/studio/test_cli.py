"""``dorahand studio``: loopback without a token; an explicit --host prints and requires one."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from host_sdk.cli import main
from tests.sdk.fake_hand_peer import FakeHandPeer

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def served(peer: FakeHandPeer, request: pytest.FixtureRequest) -> Iterator[list[str]]:
    extra: list[str] = request.param
    cmd = [sys.executable, "-m", "host_sdk.cli", "--url", peer.url, "studio", "--port", "0", *extra]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ
    )
    assert proc.stdout is not None
    lines = [proc.stdout.readline()]
    if extra:
        lines.append(proc.stdout.readline())
    try:
        yield lines
    finally:
        proc.terminate()
        proc.wait(10)


@pytest.mark.parametrize("served", [[]], indirect=True)
def test_loopback_by_default_and_no_token(served: list[str]) -> None:
    url = re.search(r"http://127\.0\.0\.1:\d+/", served[0])
    assert url is not None, served
    assert "token" not in served[0]
    assert httpx.get(url.group(0) + "api/info", timeout=5).json()["product"] == "3F"


@pytest.mark.parametrize("served", [["--host", "127.0.0.1"]], indirect=True)
def test_an_explicit_host_requires_the_printed_token(served: list[str]) -> None:
    url = re.search(r"(http://127\.0\.0\.1:\d+/)\?token=(\S+)", served[0])
    assert url is not None, served
    base, token = url.group(1), url.group(2)
    assert served[1].strip() == f"token (required on every request): {token}"
    assert httpx.get(base + "api/info", timeout=5).status_code == 401
    r = httpx.get(base + "api/info", headers={"x-studio-token": token}, timeout=5)
    assert r.status_code == 200


def test_no_url_is_one_line_and_status_1(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv("DORAHAND_URL", raising=False)
    assert main(["studio"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("dorahand studio: no hand given") and err.count("\n") == 1
