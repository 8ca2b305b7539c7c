"""The SPI part of ``docs/protocol.md``, generated from :mod:`protocol.spi.frames`."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

from protocol.host.doc import _enum_rows, _field_rows, _first_paragraph, _table
from protocol.spi import frames as f

__all__ = ["markdown_section"]

# Read from the source: a module compiled by mypyc keeps no docstring (dorahand_native).
_CRC_DOC = ast.get_docstring(ast.parse((Path(__file__).parent / "crc8.py").read_text())) or ""

_HEADER = ("field", "wire type", "bytes", "unit", "range", "meaning")


def _offset_rows(cls: type[f.SpiFrame]) -> list[tuple[str, ...]]:
    rows: list[tuple[str, ...]] = []
    offset = 0
    for name, spec, size, unit, rng, doc in (
        (n, s.wire_type(), s.wire_size()[0], s.unit(), s.range_text(), s.doc)
        for n, s in cls.specs()
    ):
        span = f"{offset}" if size == 1 else f"{offset}…{offset + size - 1}"
        rows.append((span, f"`{name}`", spec, unit, rng, doc))
        offset += size
    if cls.PADDING:
        rows.append(
            (f"{offset}…{offset + cls.PADDING - 1}", "reserved", "zeros", "", "0", "must be 0")
        )
        offset += cls.PADDING
    rows.append((f"{offset}", "`crc8`", "u8", "", "", "CRC-8/SAE-J1850 of bytes 0…29"))
    return rows


def markdown_section() -> str:
    """The SPI section of ``docs/protocol.md`` as Markdown."""
    module_doc = inspect.getdoc(f) or ""
    intro = " ".join(module_doc.split("\n\n")[0].split())
    lines = [
        "## SPI link: main board ↔ pico (palm)",
        "",
        intro,
        "",
        f"Every transfer is {f.TRANSFER_SIZE} bytes in both directions. "
        + " ".join(_CRC_DOC.split("\n\n")[0].split()),
        "",
        "The status of transfer k describes the pico after command k−1 (full duplex: the pico "
        "shifts out what it prepared before the transfer). A transfer of the wrong length is a "
        "FrameError, a bad CRC a CrcError (the pico counts it in `crc_errors` and keeps its last "
        "command), non-zero reserved bytes a PayloadError, an out-of-range value a RangeError. "
        "`protocol/vectors/spi.json` holds golden transfers and malformed ones.",
        "",
        "Assumptions: one transfer per 1 kHz control tick at an 8 MHz clock (the seed gives no "
        "SPI figures); a palm joint's current limit is at most "
        f"{f.PALM_CURRENT_LIMIT_MA} mA.",
        "",
    ]
    for cls in (f.PicoCommand, f.PicoStatus):
        lines += [f"### {cls.__name__}", "", _first_paragraph(cls), ""]
        lines += _table(
            ("bytes", "field", "wire type", "unit", "range", "meaning"), _offset_rows(cls)
        )
    for rec in (f.PalmJointCommand, f.PalmJointStatus):
        lines += [f"#### {rec.__name__}", "", _first_paragraph(rec), ""]
        lines += _table(_HEADER, _field_rows(rec))
    for e in (f.CommandFlags, f.PicoState):
        lines += [f"**{e.__name__}** — {_first_paragraph(e)}", ""]
        lines += _table(("value", "name", "meaning"), _enum_rows(e))
    return "\n".join(lines).rstrip() + "\n"
