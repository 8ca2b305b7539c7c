"""The code blocks of a Markdown guide, in order, for the tests that run them (docs/*.md)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

DOCS = Path(__file__).resolve().parents[2] / "docs"

_FENCE = re.compile(r"^```(\w+)\n(.*?)^```", re.S | re.M)


@dataclass(frozen=True)
class Snippet:
    """One fenced block: its language (``python``, ``sh``), text and line in the guide."""

    lang: str
    code: str
    line: int

    def where(self, guide: str) -> str:
        """``docs/NAME.md:LINE``, for compile() and failure messages."""
        return f"docs/{guide}:{self.line}"


def snippets(guide: str, lang: str | None = None) -> list[Snippet]:
    """The fenced blocks of ``docs/<guide>`` (only ``lang``'s when given), in order."""
    text = (DOCS / guide).read_text(encoding="utf-8")
    out = []
    for found in _FENCE.finditer(text):
        if lang is None or found.group(1) == lang:
            line = text.count("\n", 0, found.start()) + 1
            out.append(Snippet(found.group(1), found.group(2), line))
    return out
