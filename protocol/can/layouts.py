"""The catalogue's payloads as ``construct`` layouts: what the codec was measured against.

``construct`` is the project's default for layouts, and it is what the host link uses (byte-aligned
``Struct``s, which compile well). For the bit-packed CAN payloads an Intel layout needs
``ByteSwapped(BitStruct(...fields from the top bit down...))``, which builds and parses about 20×
slower than the generated shifts of :mod:`protocol.can.codec` (numbers in that module's
docstring; re-measured by the ``protocol_can_codec`` figure). So the codec does not use these;
they stay as an executable second reading of the catalogue (a test checks both give the same
bytes) and as the benchmark's construct baseline.

Only messages without a multiplexer are covered; scaling is done in Python around the raw layout,
without range checks.
"""

from __future__ import annotations

from collections.abc import Mapping

import construct as c

from protocol.can.catalogue import MESSAGES, MessageDef

__all__ = ["ConstructCodec", "construct_codecs"]


class ConstructCodec:
    """Encode / decode one non-multiplexed message through a construct layout."""

    def __init__(self, message: MessageDef) -> None:
        if message.multiplexer is not None:
            raise ValueError(f"{message.name} is multiplexed: no construct layout")
        self.message = message
        fields: list[c.Construct] = []
        top = 8 * message.dlc
        for s in sorted(message.signals, key=lambda s: s.start, reverse=True):
            end = s.start + s.length
            if end < top:
                fields.append(c.Padding(top - end))
            fields.append(s.name / c.BitsInteger(s.length, signed=s.signed))
            top = s.start
        if top:
            fields.append(c.Padding(top))
        self.layout = c.ByteSwapped(c.BitStruct(*fields))
        self._scales = [(s.name, s.scale, s.offset) for s in message.signals]

    def encode(self, signals: Mapping[str, float]) -> bytes:
        """Payload bytes of ``signals`` (physical values)."""
        raw = {n: round((signals[n] - off) / sc) for n, sc, off in self._scales}
        return bytes(self.layout.build(raw))

    def decode(self, data: bytes) -> dict[str, float]:
        """Physical values of a payload."""
        parsed = self.layout.parse(data)
        return {
            n: parsed[n] if sc == 1 and off == 0 else parsed[n] * sc + off
            for n, sc, off in self._scales
        }


def construct_codecs() -> dict[str, ConstructCodec]:
    """A construct codec for every message without a multiplexer, by name."""
    return {m.name: ConstructCodec(m) for m in MESSAGES if m.multiplexer is None}
