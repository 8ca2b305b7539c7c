"""The pytest plugin, run in a child pytest against an external URL (no hand is contacted)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

INNER = textwrap.dedent(
    """
    import pytest

    def test_url(hand_url, hil_metric):
        assert hand_url == "tcp://127.0.0.1:9"
        hil_metric("answer", 42.0, "mm", limit="≤ 50")

    def test_needs_sim(sim):
        raise AssertionError("must be skipped against an external hand")

    @pytest.mark.emulator
    def test_marked_emulator():
        raise AssertionError("must be skipped against an external hand")

    @pytest.mark.vcan
    def test_vcan():
        pass

    def test_not_hil():
        pass
    """
)


def _run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    (tmp_path / "test_inner.py").write_text(INNER, encoding="utf-8")
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-rs", *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


@pytest.fixture
def inner(tmp_path: Path) -> subprocess.CompletedProcess[str]:
    return _run(
        tmp_path,
        "--hand-url",
        "tcp://127.0.0.1:9",
        "--junitxml",
        "junit.xml",
        "--hil-summary",
        "summary.txt",
    )


def test_external_url_skips_emulator_tests_with_a_reason(inner) -> None:
    out = inner.stdout
    assert inner.returncode == 0, out + inner.stderr
    assert "needs the emulator's fault-injection API; --hand-url points at tcp://127.0.0.1:9" in out
    assert "2 passed" in out and "skipped" in out


def test_summary_and_junit_carry_the_measured_figures(inner, tmp_path: Path) -> None:
    out = inner.stdout
    assert "DoraHand HIL summary" in out
    assert "target: external hand at tcp://127.0.0.1:9" in out
    assert "answer  42 mm  (spec ≤ 50)" in out
    summary = (tmp_path / "summary.txt").read_text(encoding="utf-8")
    assert "HIL tests: 1 passed, 2 skipped" in summary
    assert "skipped: needs the emulator" in summary
    case = ET.parse(tmp_path / "junit.xml").getroot().find(".//testcase[@name='test_url']")
    assert case is not None
    props = {p.get("name"): p.get("value") for p in case.iter("property")}
    assert props["hil:target"] == "external hand at tcp://127.0.0.1:9"
    assert '"value": "42"' in str(props["hil:answer"])


def test_options_are_listed_in_help(tmp_path: Path) -> None:
    out = _run(tmp_path, "--help").stdout
    for option in ("--hand-url", "--hand-variant", "--hil-summary"):
        assert option in out
