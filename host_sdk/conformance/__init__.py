"""Protocol conformance: check any device (virtual or real) against the host-link protocol.

::

    from host_sdk.conformance import run_conformance, write_junit

    report = run_conformance("tcp://192.168.1.20")
    print(report.render())                # PASS/FAIL per check, with what was observed
    write_junit(report, "conformance.xml")
    assert report.passed

The checks (:mod:`host_sdk.conformance.checks`) speak raw frames through
:class:`~host_sdk.conformance.link.RawLink` (so they can send what :class:`host_sdk.Hand` would
refuse to): the handshake, the answer to every query and command, the lease and watchdog
semantics, the state stream's rate and contents, and the rejection of every malformed golden
vector in ``protocol/vectors/host.json``. ``dorahand conformance --url URL`` is the command line.
"""

from host_sdk.conformance.junit import to_junit, write_junit
from host_sdk.conformance.link import RawLink
from host_sdk.conformance.registry import CHECKS, GROUPS, Check, CheckFailed, CheckSkipped, Context
from host_sdk.conformance.report import CheckResult, ConformanceReport, Status
from host_sdk.conformance.runner import ConformanceError, run_conformance, selected_checks

__all__ = [
    "CHECKS",
    "GROUPS",
    "Check",
    "CheckFailed",
    "CheckResult",
    "CheckSkipped",
    "ConformanceError",
    "ConformanceReport",
    "Context",
    "RawLink",
    "Status",
    "run_conformance",
    "selected_checks",
    "to_junit",
    "write_junit",
]
