"""JUnit XML for a conformance run (what CI systems show as a test report).

One ``<testsuite name="dorahand-conformance">`` with one ``<testcase>`` per check
(``classname`` = the check's group); a failed check has a ``<failure>`` whose message says what
was observed and what was expected, an errored one an ``<error>``, a skipped one ``<skipped>``.
The device's self-description and the URL go into ``<properties>``. Built with
:mod:`xml.etree.ElementTree` (the format is small and fixed; no dependency is needed).
"""

from __future__ import annotations

import os
import socket
import xml.etree.ElementTree as ET
from datetime import UTC, datetime
from pathlib import Path

from host_sdk.conformance.report import ConformanceReport, Status

__all__ = ["SUITE_NAME", "to_junit", "write_junit"]

SUITE_NAME = "dorahand-conformance"


def to_junit(report: ConformanceReport) -> ET.ElementTree:
    """The JUnit XML document of ``report``."""
    counts = report.counts()
    root = ET.Element("testsuites")
    suite = ET.SubElement(
        root,
        "testsuite",
        {
            "name": SUITE_NAME,
            "tests": str(len(report.results)),
            "failures": str(counts[Status.FAIL]),
            "errors": str(counts[Status.ERROR]),
            "skipped": str(counts[Status.SKIP]),
            "time": f"{report.duration_s:.3f}",
            "timestamp": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%S"),
            "hostname": socket.gethostname(),
        },
    )
    props = ET.SubElement(suite, "properties")
    ET.SubElement(props, "property", {"name": "url", "value": report.url})
    for key, value in report.device.items():
        ET.SubElement(props, "property", {"name": f"device.{key}", "value": value})
    for r in report.results:
        case = ET.SubElement(
            suite,
            "testcase",
            {"classname": f"conformance.{r.group}", "name": r.name, "time": f"{r.duration_s:.3f}"},
        )
        message = r.observed + (f" (expected {r.expected})" if r.expected else "")
        if r.status is Status.FAIL:
            el = ET.SubElement(case, "failure", {"message": message, "type": "ConformanceFailure"})
            el.text = r.detail or message
        elif r.status is Status.ERROR:
            el = ET.SubElement(case, "error", {"message": message, "type": "CheckError"})
            el.text = r.detail or message
        elif r.status is Status.SKIP:
            ET.SubElement(case, "skipped", {"message": r.observed})
        out = ET.SubElement(case, "system-out")
        out.text = f"{r.description}\nobserved: {r.observed}\nexpected: {r.expected}\n"
    ET.indent(root)
    return ET.ElementTree(root)


def write_junit(report: ConformanceReport, path: str | os.PathLike[str]) -> Path:
    """Write the JUnit XML of ``report`` to ``path``; returns the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    to_junit(report).write(out, encoding="utf-8", xml_declaration=True)
    return out
