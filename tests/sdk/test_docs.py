"""Every ```python block of docs/sdk.md runs, with URL bound to a hand.

The hand is FakeHandPeer (the SDK's test double of the host link) until the emulator's main board
serves the link (dorahand-sim); then these run against the emulator too.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from tests.sdk.fake_hand_peer import FakeHandPeer

DOC = Path(__file__).resolve().parents[2] / "docs" / "sdk.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)


def test_the_guide_has_examples() -> None:
    assert len(BLOCKS) >= 8


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_example_runs(index: int, peer: FakeHandPeer, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    code = compile(BLOCKS[index], f"docs/sdk.md example {index + 1}", "exec")
    exec(code, {"URL": peer.url, "__name__": f"sdk_md_{index}"})
    assert os.getcwd() == str(tmp_path)
