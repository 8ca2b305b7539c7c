"""The catalogue as a DBC database, built with cantools (so any DBC tool decodes the bus).

A per-node message appears once per node, named ``<MESSAGE>_<node>`` (``TELEMETRY_POS_3`` is
finger slot 3's telemetry, id 0x083); a broadcast keeps its name. Senders are the DBC nodes
``MAIN``, ``FINGER_1``…``FINGER_6`` and ``ACTUATOR_7``…``ACTUATOR_14``. Enumerated signals carry
their value tables; bit-field signals (the fault flags) list their bits in the comment.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from cantools.database import Database
from cantools.database.can import Message, Node, Signal
from cantools.database.conversion import BaseConversion

from protocol.can.catalogue import ALL_NODES, MESSAGES, MessageDef, SignalDef, node_name

__all__ = ["build_database", "dbc_message_name", "dbc_string"]


def dbc_message_name(m: MessageDef, node: int | None) -> str:
    """The DBC name of message ``m`` for ``node`` (``TELEMETRY_POS_3``; a broadcast's own name)."""
    return m.name if node is None else f"{m.name}_{node}"


def _comment(s: SignalDef) -> str | None:
    parts = [s.comment] if s.comment else []
    if s.flags is not None:
        bits = ", ".join(f"bit {int(f).bit_length() - 1} {f.name}" for f in s.flags if f)
        parts.append(f"bits: {bits}")
    return "; ".join(parts) or None


def _signal(m: MessageDef, s: SignalDef, receivers: list[str]) -> Signal:
    choices: Any = OrderedDict(s.choice_names()) or None
    mux = m.multiplexer
    return Signal(
        name=s.name,
        start=s.start,
        length=s.length,
        byte_order="little_endian",
        is_signed=s.signed,
        conversion=BaseConversion.factory(
            scale=s.scale, offset=s.offset, choices=choices, is_float=s.is_float
        ),
        minimum=s.minimum,
        maximum=s.maximum,
        unit=s.unit or None,
        comment=_comment(s),
        receivers=receivers,
        is_multiplexer=s.is_multiplexer,
        multiplexer_ids=list(s.mux_ids) if s.mux_ids is not None else None,
        multiplexer_signal=mux.name if s.mux_ids is not None and mux is not None else None,
    )


def build_database() -> Database:
    """A cantools database with every frame of the catalogue."""
    nodes = [Node(node_name(n), comment=None) for n in ALL_NODES]
    messages = []
    for m in MESSAGES:
        targets: tuple[int | None, ...] = (None,) if m.broadcast else m.nodes
        for node in targets:
            if m.sender == "main":
                senders = [node_name(0)]
                receivers = (
                    [node_name(n) for n in ALL_NODES[1:]] if node is None else [node_name(node)]
                )
            else:
                senders = [node_name(node if node is not None else 0)]
                receivers = [node_name(0)]
            messages.append(
                Message(
                    frame_id=m.frame_id(node),
                    name=dbc_message_name(m, node),
                    length=m.dlc,
                    signals=[_signal(m, s, receivers) for s in m.signals],
                    comment=f"{m.comment} Sent: {m.rate}.",
                    senders=senders,
                    is_extended_frame=False,
                    strict=True,
                )
            )
    return Database(messages=messages, nodes=nodes, version="", strict=True)


def dbc_string() -> str:
    """The DBC file's text."""
    return str(build_database().as_dbc_string())
