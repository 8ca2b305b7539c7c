"""The host-link part of ``docs/protocol.md``, generated from the definitions (see docgen)."""

from __future__ import annotations

import ast
import enum
import inspect
import itertools
import textwrap

from protocol.host import framing, limits
from protocol.host import messages as m
from protocol.host.codes import RejectCode
from protocol.host.enums import (
    CanErrorState,
    FaultBits,
    JointMode,
    LeaseRole,
    Posture,
    ProductType,
    WatchdogBehaviour,
)
from protocol.host.schema import Nested, Optional, Record
from protocol.params import ConfigState

__all__ = ["markdown_section"]


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in rows]
    return [*out, ""]


def _first_paragraph(obj: object) -> str:
    doc = inspect.getdoc(obj) or ""
    return " ".join(doc.split("\n\n")[0].split())


def _member_notes(cls: type) -> dict[str, str]:
    """Docstrings written under enum members (``NAME = 1`` then a string literal)."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):
        return {}
    body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
    notes: dict[str, str] = {}
    for prev, node in itertools.pairwise(body):
        if (
            isinstance(prev, ast.Assign)
            and isinstance(prev.targets[0], ast.Name)
            and isinstance(node, ast.Expr)
            and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str)
        ):
            notes[prev.targets[0].id] = " ".join(node.value.value.split())
    return notes


def _enum_rows(cls: type[enum.IntEnum] | type[enum.IntFlag]) -> list[tuple[str, ...]]:
    notes = _member_notes(cls)
    rows: list[tuple[str, ...]] = []
    for member in cls:
        value = f"`{int(member):#06x}`" if issubclass(cls, enum.IntFlag) else str(int(member))
        note = getattr(member, "description", "") or notes.get(member.name or "", "")
        rows.append((value, f"`{member.name}`", note))
    return rows


def _field_rows(cls: type[Record]) -> list[tuple[str, ...]]:
    rows: list[tuple[str, ...]] = []
    for name, spec in cls.specs():
        lo, hi = spec.wire_size()
        size = f"{lo}" if lo == hi else f"{lo}…{hi}"
        rows.append((f"`{name}`", spec.wire_type(), size, spec.unit(), spec.range_text(), spec.doc))
    return rows


_FIELD_HEADER = ("field", "wire type", "bytes", "unit", "range", "meaning")


def _size(cls: type[Record]) -> str:
    lo, hi = cls.wire_size()
    return f"{lo}" if lo == hi else f"{lo}…{hi}"


def _records() -> list[type[Record]]:
    """Nested records in order of first use."""
    seen: list[type[Record]] = []

    def visit(cls: type[Record]) -> None:
        for _, spec in cls.specs():
            inner = getattr(spec, "item", spec)
            if isinstance(inner, Nested | Optional) and inner.record not in seen:
                seen.append(inner.record)
                visit(inner.record)

    for cls in sorted(m.REGISTRY.values(), key=lambda c: c.TYPE):
        visit(cls)
    return seen


def _target_rows() -> list[tuple[str, ...]]:
    rows: list[tuple[str, ...]] = []
    for mode in (JointMode.POSITION, JointMode.CURRENT, JointMode.VELOCITY, JointMode.FORCE):
        for palm, where in ((False, "finger"), (True, "palm")):
            if palm and mode is not JointMode.POSITION:
                rows.append((mode.name, where, "—", "—", "not supported (MODE_NOT_SUPPORTED)"))
                continue
            for joint in (0, 1):
                spec = m.JointTarget.value_spec(1 if not palm else 0, joint, mode)
                step = f"{spec.scale:g}"
                rows.append(
                    (mode.name, f"{where} joint {joint}", spec.unit_name, step, spec.range_text())
                )
    return rows


def _limit_rows() -> list[tuple[str, ...]]:
    rows: list[tuple[str, ...]] = []
    for name, value in vars(limits).items():
        if name.isupper():
            rows.append((f"`{name}`", str(value)))
    return rows


def markdown_section() -> str:
    """The host-link section of ``docs/protocol.md`` as Markdown."""
    lines = [
        "## Host link",
        "",
        "One framing for byte streams, used over USB (CDC serial at 2 Mbaud; a pty in the "
        "emulator) and Ethernet (TCP port 2020). Generated from `protocol/host/`; "
        "`protocol/vectors/host.json` holds golden frames of every message and malformed frames "
        "with the error each must produce.",
        "",
        "### Frame",
        "",
        f"Protocol version {framing.PROTOCOL_VERSION}. Little-endian. At most "
        f"{framing.MAX_PAYLOAD} payload bytes ({framing.MAX_FRAME} bytes per frame).",
        "",
        *_table(
            ("offset", "bytes", "field", "meaning"),
            [
                ("0", "2", "magic", f"`{framing.MAGIC.hex(' ')}`: start of frame"),
                ("2", "1", "version", f"protocol version ({framing.PROTOCOL_VERSION})"),
                ("3", "1", "type", "message type code (below)"),
                ("4", "2", "seq", "sender's sequence number: +1 per frame, wraps at 65536"),
                ("6", "2", "length", f"payload length n, 0…{framing.MAX_PAYLOAD}"),
                ("8", "2", "header_crc", "CRC-16 of bytes 0…7"),
                ("10", "n", "payload", "the message (below)"),
                ("10+n", "2", "crc", "CRC-16 of bytes 0…9+n"),
            ],
        ),
        "CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final "
        "XOR (check value 0x29B1 for the ASCII bytes `123456789`), stored little-endian. Its "
        "Hamming distance is 4 up to 4095-byte frames, so every error of up to three bits in a "
        "frame is caught; the separate header CRC means a corrupted length is caught at once and "
        "never makes a receiver wait for, or skip, bytes it cannot trust. The header layout is "
        "the same in every protocol version, so a receiver can skip a frame of another version.",
        "",
        "**Receiving a stream.** A receiver hunts for the magic, checks the header CRC (a "
        "failure there means: not a frame; move on by one byte), the length (above "
        f"{framing.MAX_PAYLOAD}: counted *too large*, skip the header), then the frame CRC. A "
        "bad frame CRC with the start of a valid frame inside it means the frame was cut short "
        "(*truncated*; resume at that frame); otherwise the frame is dropped (*CRC error*). An "
        "incomplete frame inside which a complete valid frame already lies is also *truncated*. "
        "Frames of another version or an unknown type are dropped and answered with a Reject "
        "(BAD_VERSION, UNKNOWN_MESSAGE). No more than one maximum frame is ever buffered.",
        "",
        "**Replies.** Every request is answered: by its reply message where it has one, else by "
        "an `Ack`; or by a `Reject` with a code and a reason. Replies carry `ref_seq`, the "
        "request's frame sequence number. Only the control-lease holder may send motion and "
        "settings commands; others get NOT_LEASE_HOLDER, but may query and watch the stream.",
        "",
        "### Messages",
        "",
        *_table(
            ("type", "message", "direction", "reply", "payload bytes", "purpose"),
            [
                (
                    f"`{cls.TYPE:#04x}`",
                    f"[{cls.__name__}](#{cls.TYPE:#04x}-{cls.__name__.lower()})",
                    cls.DIRECTION.value,
                    cls.REPLY or ("Ack / Reject" if cls.DIRECTION is m.Direction.TO_HAND else "—"),
                    _size(cls),
                    _first_paragraph(cls),
                )
                for cls in sorted(m.REGISTRY.values(), key=lambda c: c.TYPE)
            ],
        ),
    ]
    for cls in sorted(m.REGISTRY.values(), key=lambda c: c.TYPE):
        lines += [f"#### {cls.TYPE:#04x} {cls.__name__}", "", _first_paragraph(cls), ""]
        if cls.specs():
            lines += _table(_FIELD_HEADER, _field_rows(cls))
        else:
            lines += ["No payload.", ""]
    lines += ["### Records", "", "Structures nested inside messages.", ""]
    for rec in _records():
        lines += [f"#### {rec.__name__}", "", f"{_first_paragraph(rec)} {_size(rec)} bytes.", ""]
        if rec is m.ParamValue:
            lines += _table(
                _FIELD_HEADER,
                [
                    ("`param_id`", "u16", "2", "", "an id of protocol/params.py", "parameter"),
                    (
                        "`type`",
                        "u8",
                        "1",
                        "ParamType",
                        "UINT32=0, INT32=1, FLOAT32=2",
                        "must match the catalogue",
                    ),
                    (
                        "`value`",
                        "u32 / i32 / f32",
                        "4",
                        "the parameter's",
                        "the parameter's range",
                        "value",
                    ),
                ],
            )
        else:
            lines += _table(_FIELD_HEADER, _field_rows(rec))
    lines += [
        "#### Joint target values by mode",
        "",
        "`JointTarget.value` is an i16 whose unit and step follow its mode:",
        "",
        *_table(("mode", "joint", "unit", "step", "range"), _target_rows()),
    ]
    lines += ["### Enumerations", ""]
    enums: tuple[type[enum.IntEnum] | type[enum.IntFlag], ...] = (
        JointMode,
        ProductType,
        Posture,
        WatchdogBehaviour,
        LeaseRole,
        CanErrorState,
        ConfigState,
        FaultBits,
    )
    for e in enums:
        lines += [f"**{e.__name__}** — {_first_paragraph(e)}", ""]
        lines += _table(("value", "name", "meaning"), _enum_rows(e))
    lines += [
        "### Reject codes",
        "",
        _first_paragraph(RejectCode),
        "",
        *_table(("code", "name", "meaning"), _enum_rows(RejectCode)),
        "### Limits",
        "",
        "Part of the definition: both ends reject values outside them (`protocol/host/limits.py`"
        ", where each figure names its source).",
        "",
        *_table(("name", "value"), _limit_rows()),
    ]
    return "\n".join(lines).rstrip() + "\n"
