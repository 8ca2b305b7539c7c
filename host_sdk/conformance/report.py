"""Results of a conformance run: one :class:`CheckResult` per check, a readable report.

Every result carries what was *observed* (the device's actual answer, rate, code …) next to what
the protocol *expects*, so a failing line says what to fix without rerunning anything::

    PASS  handshake.hello_welcome           Welcome ref_seq=256, v1, HAND_3F, 60 Hz, slots 0,1,2,3
    FAIL  stream.rate_60hz                  57.9 Hz (expected 60 Hz ± 2 %)
    SKIP  lease.second_client_cannot_move   the device accepts one connection only
"""

from __future__ import annotations

import enum
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

__all__ = ["CheckResult", "ConformanceReport", "Status"]


class Status(enum.Enum):
    """A check's outcome."""

    PASS = "pass"
    FAIL = "fail"
    SKIP = "skip"
    ERROR = "error"
    """The check itself could not run to its end (lost link, unexpected exception)."""


@dataclass(frozen=True)
class CheckResult:
    """One check's outcome.

    ``observed``: what the device did, in words and numbers. ``expected``: what the protocol
    requires. ``detail``: more context for a failure (recent frames, counters).
    """

    group: str
    name: str
    description: str
    status: Status
    observed: str = ""
    expected: str = ""
    detail: str = ""
    duration_s: float = 0.0

    @property
    def id(self) -> str:
        """``group.name``."""
        return f"{self.group}.{self.name}"

    @property
    def ok(self) -> bool:
        """True for a pass or a skip."""
        return self.status in (Status.PASS, Status.SKIP)

    def as_json(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "id": self.id,
            "status": self.status.value,
            "description": self.description,
            "observed": self.observed,
            "expected": self.expected,
            "detail": self.detail,
            "duration_s": round(self.duration_s, 4),
        }


@dataclass
class ConformanceReport:
    """Everything a run found. ``device``: what the device said about itself (Welcome)."""

    url: str
    results: list[CheckResult] = field(default_factory=list)
    device: dict[str, str] = field(default_factory=dict)
    duration_s: float = 0.0

    @property
    def passed(self) -> bool:
        """True when no check failed or errored (skips are fine)."""
        return all(r.ok for r in self.results)

    def counts(self) -> dict[Status, int]:
        """How many results of each status."""
        c = Counter(r.status for r in self.results)
        return {s: c.get(s, 0) for s in Status}

    def failures(self) -> list[CheckResult]:
        """The failed and errored results."""
        return [r for r in self.results if not r.ok]

    def render(self, *, verbose: bool = False) -> str:
        """The human report: a header, one line per check, and a summary line."""
        lines = [f"DoraHand protocol conformance: {self.url}"]
        if self.device:
            lines.append("device: " + ", ".join(f"{k} {v}" for k, v in self.device.items()))
        lines.append("")
        width = max((len(r.id) for r in self.results), default=10) + 2
        for r in self.results:
            observed = r.observed or r.description
            if r.status is Status.FAIL or r.status is Status.ERROR:
                observed += f" (expected {r.expected})" if r.expected else ""
            lines.append(f"{r.status.name:<5} {r.id:<{width}} {observed}")
            if r.detail and (verbose or not r.ok):
                lines.extend(f"{'':<6}{'':<{width}} {d}" for d in r.detail.splitlines())
        c = self.counts()
        verdict = "PASSED" if self.passed else "FAILED"
        lines.append("")
        lines.append(
            f"{verdict}: {c[Status.PASS]} passed, {c[Status.FAIL]} failed, "
            f"{c[Status.ERROR]} errors, {c[Status.SKIP]} skipped in {self.duration_s:.1f} s"
        )
        return "\n".join(lines)

    def as_json(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return {
            "url": self.url,
            "device": dict(self.device),
            "passed": self.passed,
            "duration_s": round(self.duration_s, 3),
            "counts": {s.value: n for s, n in self.counts().items()},
            "results": [r.as_json() for r in self.results],
        }
