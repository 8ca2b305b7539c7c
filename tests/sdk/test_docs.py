"""Every ```python block of docs/sdk.md runs against the real emulator, with URL bound to it.

Each example gets a freshly powered emulated 3F hand (:class:`tests.sdk.emulator.PacedHand`,
over TCP), as a reader trying one snippet on a hand would: the examples stand on their own and
one that drives joints in current mode does not leave its state to the next.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.sdk.doc_snippets import snippets
from tests.sdk.emulator import PacedHand

BLOCKS = [s.code for s in snippets("sdk.md", "python")]


@pytest.fixture
def emulator() -> Iterator[PacedHand]:
    with PacedHand("3f", seed=5, tcp="127.0.0.1:0", pty=False) as hand:
        yield hand


def test_the_guide_has_examples() -> None:
    assert len(BLOCKS) >= 8


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_example_runs(
    index: int, emulator: PacedHand, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code = compile(BLOCKS[index], f"docs/sdk.md example {index + 1}", "exec")
    exec(code, {"URL": emulator.urls["tcp"], "__name__": f"sdk_md_{index}"})
    assert os.getcwd() == str(tmp_path)
