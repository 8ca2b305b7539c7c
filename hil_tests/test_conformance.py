"""The conformance runner passes against the hand under test, and its CLI writes JUnit XML."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from host_sdk.cli import main as dorahand


def test_conformance_passes(hand_url, tmp_path, capsys, hil_metric) -> None:
    junit = tmp_path / "conformance.xml"
    code = dorahand(["conformance", "--url", hand_url, "--junit", str(junit)])
    out = capsys.readouterr().out
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite is not None
    hil_metric("conformance checks", f"{suite.get('tests')} run, {suite.get('failures')} failed")
    failed = [line for line in out.splitlines() if line.startswith(("FAIL", "ERROR"))]
    assert code == 0, "conformance failed:\n" + "\n".join(failed)
    assert int(suite.get("tests", "0")) >= 70
    assert out.splitlines()[-1].startswith("PASSED")
