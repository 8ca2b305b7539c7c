"""``docs/protocol.md`` is generated from the catalogues: this module assembles it.

Each part of the protocol contributes a Markdown section generated from its own catalogue
(``protocol.can.doc.markdown_section`` and ``protocol.host.doc.markdown_section``); a test fails
when the committed document differs from :func:`render`. Regenerate with
``python -m protocol.docgen > docs/protocol.md``.
"""

from __future__ import annotations

import importlib
import sys

SECTIONS = ("protocol.can.doc", "protocol.host.doc", "protocol.spi.doc")
"""Modules contributing a section, in document order; a module not yet present is left out."""

HEADER = """# DoraHand wire protocol

Generated from the catalogues in `protocol/` by `python -m protocol.docgen`; do not edit by hand
(a test checks that this file is up to date).
"""


def render() -> str:
    """The whole document as Markdown."""
    parts = [HEADER]
    for name in SECTIONS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name is not None and name.startswith(exc.name):
                continue
            raise
        parts.append(module.markdown_section())
    return "\n".join(part.rstrip() + "\n" for part in parts)


if __name__ == "__main__":
    sys.stdout.write(render())
