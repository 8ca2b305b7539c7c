"""The conformance runner's pieces that need no device: registry, report text, JUnit XML, CLI."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from host_sdk.cli import main as dorahand
from host_sdk.conformance import (
    GROUPS,
    CheckResult,
    ConformanceReport,
    Status,
    run_conformance,
    selected_checks,
    to_junit,
    write_junit,
)
from host_sdk.conformance.runner import ConformanceError
from protocol.host.vectors import load


def _report() -> ConformanceReport:
    return ConformanceReport(
        "tcp://127.0.0.1:2020",
        [
            CheckResult("stream", "rate_60hz", "60 Hz ± 2 %", Status.PASS, "60.01 Hz"),
            CheckResult(
                "malformed",
                "bad_version",
                "BAD_VERSION",
                Status.FAIL,
                "no answer",
                "Reject BAD_VERSION",
            ),
            CheckResult("lease", "second_client", "needs TCP", Status.SKIP, "a serial link"),
            CheckResult("queries", "rtkp", "RtkpGet", Status.ERROR, "KeyError: 3", "", "trace"),
        ],
        {"product": "HAND_3F"},
        1.5,
    )


def test_every_malformed_vector_has_its_check() -> None:
    names = {c.name for c in selected_checks(["malformed"])}
    vectors = {v["malformed"] for v in load() if "malformed" in v}
    assert vectors <= names


def test_checks_run_in_group_order_and_select_by_glob() -> None:
    order = [GROUPS.index(c.group) for c in selected_checks()]
    assert order == sorted(order)
    assert {c.id for c in selected_checks(["stream.rate_*"])} == {
        "stream.rate_60hz",
        "stream.rate_30hz",
    }
    assert len(selected_checks()) >= 70


def test_report_says_what_was_observed_and_expected() -> None:
    text = _report().render()
    assert "PASS  stream.rate_60hz" in text and "60.01 Hz" in text
    assert "FAIL  malformed.bad_version" in text and "(expected Reject BAD_VERSION)" in text
    assert "SKIP" in text and "ERROR" in text and "trace" in text
    assert text.splitlines()[-1].startswith("FAILED: 1 passed, 1 failed, 1 errors, 1 skipped")
    assert not _report().passed


def test_junit_counts_and_messages(tmp_path) -> None:
    path = write_junit(_report(), tmp_path / "out" / "c.xml")
    suite = ET.parse(path).getroot().find("testsuite")
    assert suite is not None
    assert (
        suite.get("tests"),
        suite.get("failures"),
        suite.get("errors"),
        suite.get("skipped"),
    ) == (
        "4",
        "1",
        "1",
        "1",
    )
    failure = suite.find("testcase[@name='bad_version']/failure")
    assert failure is not None and "expected Reject BAD_VERSION" in failure.get("message", "")
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    assert props["device.product"] == "HAND_3F"
    root = to_junit(_report()).getroot()
    assert root is not None and root.tag == "testsuites"


def test_no_device_is_a_clear_error() -> None:
    with pytest.raises(ConformanceError, match="cannot open"):
        run_conformance("tcp://127.0.0.1:9")


def test_cli_lists_checks_and_refuses_without_url(capsys, monkeypatch) -> None:
    monkeypatch.delenv("DORAHAND_URL", raising=False)
    assert dorahand(["conformance", "--list", "--select", "watchdog"]) == 0
    assert "watchdog.fires_and_host_returns" in capsys.readouterr().out
    assert dorahand(["conformance"]) == 2
    assert dorahand(["conformance", "--url", "tcp://127.0.0.1:9"]) == 2
    assert "cannot open" in capsys.readouterr().err
