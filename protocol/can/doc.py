"""The CAN part of ``docs/protocol.md``, made from the catalogue (see :mod:`protocol.docgen`)."""

from __future__ import annotations

import ast
import inspect
import itertools
import textwrap
from enum import IntEnum, IntFlag

from protocol.can import busload
from protocol.can.catalogue import (
    ACTUATOR_NODES,
    FINGER_NODES,
    MESSAGES,
    FaultFlag,
    JointMode,
    MessageDef,
    NodeState,
    ParamOp,
    ParamStatus,
    SignalDef,
    StopAction,
)
from protocol.params import PARAMETERS, RUNTIME_KEY_PARAMETERS, ConfigState, Param, ParamType

__all__ = ["markdown_section"]


def _num(x: float) -> str:
    if isinstance(x, float) and abs(x) >= 1e9:
        return f"{x:.4g}"
    return f"{x:g}" if isinstance(x, float) else str(x)


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    out += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return [*out, ""]


def _ids(m: MessageDef) -> str:
    if m.broadcast:
        return f"`{m.frame_id():#05x}`"
    return f"`{m.frame_id(m.nodes[0]):#05x}`…`{m.frame_id(m.nodes[-1]):#05x}`"


def _type(s: SignalDef) -> str:
    if s.is_float:
        return "float32"
    return f"{'int' if s.signed else 'uint'}{s.length}" if s.length > 1 else "bit"


def _signal_row(s: SignalDef) -> tuple[str, ...]:
    note = s.comment
    if s.choices is not None:
        note = (note + "; " if note else "") + ", ".join(
            f"{v} {n}" for v, n in s.choice_names().items()
        )
    if s.flags is not None:
        note = (note + "; " if note else "") + "bits in FaultFlag"
    if s.is_multiplexer:
        note = "**multiplexer**; " + note
    if s.mux_ids is not None:
        note = f"when {', '.join(str(i) for i in s.mux_ids)}; " + note
    bits = f"{s.start}" if s.length == 1 else f"{s.start}–{s.start + s.length - 1}"
    return (
        f"`{s.name}`",
        bits,
        _type(s),
        _num(s.scale),
        s.unit or "–",
        f"{_num(s.minimum)} … {_num(s.maximum)}",
        note,
    )


def _member_notes(enum: type) -> dict[str, str]:
    """The string literal written under each member of ``enum``'s class body, by member name."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(enum)))
    cls = tree.body[0]
    body = cls.body if isinstance(cls, ast.ClassDef) else []
    notes: dict[str, str] = {}
    for stmt, following in itertools.pairwise(body):
        if (
            isinstance(stmt, ast.Assign)
            and isinstance(stmt.targets[0], ast.Name)
            and isinstance(following, ast.Expr)
            and isinstance(following.value, ast.Constant)
            and isinstance(following.value.value, str)
        ):
            notes[stmt.targets[0].id] = " ".join(following.value.value.split())
    return notes


def _enum_rows(enum: type[IntEnum] | type[IntFlag]) -> list[tuple[str, ...]]:
    notes = _member_notes(enum)
    rows: list[tuple[str, ...]] = []
    for member in enum:
        if isinstance(member, IntFlag) and not member:
            continue
        value = (
            f"bit {int(member).bit_length() - 1}" if isinstance(member, IntFlag) else int(member)
        )
        rows.append((str(value), f"`{member.name}`", notes.get(str(member.name), "")))
    return rows


def _param_rows(params: tuple[Param, ...]) -> list[tuple[str, ...]]:
    """One row per parameter; the 16-slot fit tables are folded into one row per field."""
    rows: list[tuple[str, ...]] = []
    seen: set[str] = set()
    for p in params:
        parts = p.name.split(".")
        name, pid = p.name, f"`{p.id:#06x}`"
        if parts[0] == "mr_fit" and parts[-1].isdigit():
            name = ".".join(parts[:-1]) + ".{0…15}"
            if name in seen:
                continue
            seen.add(name)
            pid = f"`{p.id:#06x}`+k"
        rows.append(
            (
                pid,
                f"`{name}`",
                p.type.name.lower(),
                p.unit,
                f"{_num(p.minimum)} … {_num(p.maximum)}",
                _num(p.default),
                p.access.value,
                p.description + (" *(assumed)*" if p.assumption else ""),
            )
        )
    return rows


def _busload_lines() -> list[str]:
    rate = busload.DEFAULT_TELEMETRY_RATE_HZ
    rows: list[tuple[str, ...]] = []
    for bitrate in busload.BITRATES:
        rows.append(
            (
                f"{bitrate // 1000} kbit/s",
                f"{busload.bus_load(rate, bitrate):.1%}",
                f"{busload.max_telemetry_rate(bitrate):.1f} Hz",
            )
        )
    traffic: list[tuple[str, ...]] = [
        (
            i.message.name,
            str(i.message.dlc),
            str(busload.frame_bits(i.message.dlc)),
            str(i.count),
            "telemetry rate" if i.rate_hz is None else f"{_num(i.rate_hz)} Hz",
        )
        for i in busload.traffic()
    ]
    return [
        "### Bus load",
        "",
        "Worst-case bit stuffing: a frame of n data bytes takes 55 + 10·n bits with the "
        "interframe space (47 + 8·n unstuffed). Periodic traffic of the 3-finger hand:",
        "",
        *_table(("message", "DLC", "bits (worst)", "senders", "rate per sender"), traffic),
        f"At the default telemetry rate of {_num(rate)} Hz (`comm.telemetry_rate_hz`), and the "
        f"highest telemetry rate that keeps the worst-case load under "
        f"{busload.LOAD_CEILING:.0%}:",
        "",
        *_table(("bit rate", f"load at {_num(rate)} Hz", "highest rate under 50 %"), rows),
        f"The internal bus runs at {busload.DEFAULT_BITRATE // 1000} kbit/s by default. Event "
        "traffic (FAULT, LIMITS, PARAM_*, STOP) and error frames use the remaining half.",
        "",
    ]


def markdown_section() -> str:
    """The CAN section of ``docs/protocol.md`` as Markdown."""
    lines = [
        "## Internal CAN bus",
        "",
        "Classic CAN 2.0A (11-bit ids, at most 8 data bytes), Intel byte order. "
        "Generated from `protocol/can/catalogue.py`; `dorahand dbc` writes the same catalogue as "
        "a DBC file, and `protocol/vectors/can.json` holds golden frames of every message.",
        "",
        "### Ids and nodes",
        "",
        "`id = (function << 4) | node`: the function code sets the priority (the lower id wins "
        "arbitration), the low 4 bits name the node. A message the main board sends to one node "
        "carries the destination node; a message a node sends carries its own.",
        "",
        *_table(
            ("node", "who"),
            [
                ("0", "main board (bus master; broadcasts use node bits 0)"),
                (
                    f"{FINGER_NODES[0]}…{FINGER_NODES[-1]}",
                    "finger slots: 1 left, 2 right, 3 middle; 4…6 spare slots",
                ),
                (f"{ACTUATOR_NODES[0]}…{ACTUATOR_NODES[-1]}", "extra actuators on spare ports"),
                ("15", "reserved"),
            ],
        ),
        *_table(
            ("ids", "function", "message", "DLC", "sender", "sent", "purpose"),
            [
                (
                    _ids(m),
                    f"`{m.function:#04x}`",
                    f"[{m.name}](#{m.name.lower()})",
                    str(m.dlc),
                    "main → all"
                    if m.broadcast
                    else ("main → node" if m.sender == "main" else "node → main"),
                    m.rate,
                    m.comment,
                )
                for m in MESSAGES
            ],
        ),
    ]
    lines += ["### Messages", ""]
    for m in MESSAGES:
        lines += [
            f"#### {m.name}",
            "",
            f"{m.comment} Ids {_ids(m)}, DLC {m.dlc}. Sent: {m.rate}.",
            "",
        ]
        lines += _table(
            ("signal", "bits", "type", "scale", "unit", "range", "notes"),
            [_signal_row(s) for s in m.signals],
        )
    lines += ["### Enumerations", ""]
    for enum in (
        JointMode,
        StopAction,
        NodeState,
        ConfigState,
        ParamOp,
        ParamStatus,
        ParamType,
        FaultFlag,
    ):
        lines += [f"**{enum.__name__}**", ""]
        lines += _table(("value", "name", "meaning"), _enum_rows(enum))
    lines += _busload_lines()
    lines += [
        "### Finger parameters",
        "",
        "Read and written one at a time with PARAM_REQUEST / PARAM_RESPONSE (`param_id`, value "
        "typed by `value_type`); `SAVE` writes them to flash. From `protocol/params.py`; "
        "*(assumed)* marks values no source gives.",
        "",
        *_table(
            ("id", "name", "type", "unit", "range", "default", "access", "meaning"),
            _param_rows(PARAMETERS),
        ),
        "### Runtime key parameters",
        "",
        "Read-only; `READ_RTKP` returns them all, `RTKP_RECORD` writes a record, `RTKP_CLEAR` "
        "zeroes them (the vendor's `rt_key_parameter`).",
        "",
        *_table(
            ("id", "name", "type", "unit", "range", "default", "access", "meaning"),
            _param_rows(RUNTIME_KEY_PARAMETERS),
        ),
    ]
    return "\n".join(lines).rstrip() + "\n"
