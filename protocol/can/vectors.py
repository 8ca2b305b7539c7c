"""Golden CAN vectors: ``protocol/vectors/can.json``, generated from the catalogue.

Each vector is ``{"message": NAME, "node": NODE, "id": INT, "data": HEX, "signals": {...}}``
(``node`` is null for a broadcast; signal names are the DBC's). Per message and multiplexer value
there are three: every signal at its minimum, every signal at its maximum, and a seeded random
mix. A third party checks an implementation against them; ``tests/protocol/test_can_vectors.py``
checks ours and cantools (through the DBC) against them, and fails when the file is out of date.

Regenerate with ``python -m protocol.can.vectors`` (writes the file; ``--check`` only compares).
"""

from __future__ import annotations

import random
import struct
import sys
from pathlib import Path
from typing import Any

from protocol import vectorfile
from protocol.can.catalogue import MESSAGES, MessageDef, SignalDef
from protocol.can.codec import decode, encode

__all__ = ["VECTORS_PATH", "generate", "load", "render"]

VECTORS_PATH = vectorfile.VECTORS_DIR / "can.json"
SEED = 2020
"""Seed of the random mix (the hand's TCP port, for want of a better number)."""

Vector = dict[str, Any]


def _f32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


def _value(s: SignalDef, how: str, rng: random.Random) -> float:
    if s.is_float:
        if how == "min":
            return s.minimum
        if how == "max":
            return s.maximum
        return _f32(rng.uniform(-1000.0, 1000.0))
    if s.choices is not None:
        members = sorted(int(c) for c in s.choices)
        lo, hi = members[0], members[-1]
        pick = rng.choice(members)
    else:
        lo, hi = s.raw_minimum, s.raw_maximum
        pick = rng.randint(lo, hi)
    raw = lo if how == "min" else hi if how == "max" else pick
    if s.scale == 1 and s.offset == 0:
        return raw
    return raw * s.scale + s.offset


def _vectors_of(m: MessageDef, rng: random.Random) -> list[Vector]:
    out: list[Vector] = []
    nodes: list[int | None] = [None] if m.broadcast else list(m.nodes)
    muxes: list[int | None] = list(m.mux_values) or [None]
    mux_def = m.multiplexer
    for mux in muxes:
        for how in ("min", "max", "random"):
            node = nodes[0] if how == "min" else nodes[-1] if how == "max" else rng.choice(nodes)
            signals = {s.name: _value(s, how, rng) for s in m.signals_for(mux)}
            if mux_def is not None and mux is not None:
                signals[mux_def.name] = mux
            frame_id, data = encode(m.name, signals, node)
            decoded = decode(frame_id, data)
            out.append(
                {
                    "message": m.name,
                    "node": node,
                    "id": frame_id,
                    "data": data.hex(),
                    "signals": decoded.signals,
                }
            )
    return out


def generate() -> list[Vector]:
    """Every golden vector, in catalogue order."""
    rng = random.Random(SEED)
    return [v for m in MESSAGES for v in _vectors_of(m, rng)]


def render(vectors: list[Vector] | None = None) -> str:
    """The file's text: a JSON list, one vector per line."""
    return vectorfile.render(generate() if vectors is None else vectors)


def load(path: Path = VECTORS_PATH) -> list[Vector]:
    """The committed vectors."""
    return vectorfile.load(path)


def main(argv: list[str] | None = None) -> int:
    """``python -m protocol.can.vectors [--check]``: write (or compare) the vectors file."""
    return vectorfile.main(
        argv, module="protocol.can.vectors", path=VECTORS_PATH, generate=generate
    )


if __name__ == "__main__":
    sys.exit(main())
