"""Encode and decode the hand's CAN frames, with code generated from the catalogue.

At import, each message of :mod:`protocol.can.catalogue` gets a pair of Python functions written
for its exact layout (straight-line shifts and masks over one ``int.from_bytes`` word, the range
checks inlined as constants) and compiled once. Physical values follow DBC semantics exactly:
decode gives ``raw * scale + offset`` (an ``int`` where scale is 1 and offset 0), encode gives
``round((value - offset) / scale)``, so cantools reading our DBC agrees to the bit.

Why generated code and not ``construct`` (the project's default for layouts) or cantools:
measured on this machine (2 vCPUs, Python 3.11, construct 2.10.70, cantools 45.1) by the
``protocol_can_codec`` figure, encode + decode of the 66 golden vectors, median of 5 rounds,
all in one run:

| codec | frames/s (all 66) | frames/s (the 42 without multiplexer) |
| --- | --- | --- |
| this module: generated shifts, range-checked both ways | 480 k | 514 k |
| cantools 45.1 through our DBC (strict encode, ``decode_choices=False``) | 100 k | — |
| construct ``ByteSwapped(BitStruct)`` (:mod:`protocol.can.layouts`), no range checks | — | 29 k |

So the generated code is about 4.8× cantools and 18× construct (python-can-notes.md found the
same order: BitStruct about 5× slower than cantools, shifts about 6× faster); construct stays as
the executable second reading in :mod:`protocol.can.layouts`.

Errors: unknown names or ids raise :class:`~protocol.errors.UnknownMessage`, a payload of the wrong
length or an undefined multiplexer value :class:`~protocol.errors.PayloadError`, a value outside a
signal's range :class:`~protocol.errors.RangeError` naming the signal and its range. Decoding
checks ranges too (a receiving board must not act on a target outside the catalogue); pass
``strict=False`` to read whatever a frame holds (bus monitors).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable, Mapping
from typing import NamedTuple, NoReturn

from protocol.can.catalogue import MESSAGES, NODE_BITS, MessageDef, SignalDef
from protocol.errors import PayloadError, RangeError, UnknownMessage

__all__ = [
    "DecodedFrame",
    "decode",
    "encode",
    "message_def",
    "message_for_id",
    "message_id",
]

Signals = Mapping[str, float]
EncodeFn = Callable[[Signals], bytes]
DecodeFn = Callable[[bytes], dict[str, float]]


class DecodedFrame(NamedTuple):
    """A decoded frame: the message name, its node (None for a broadcast) and physical signals."""

    name: str
    node: int | None
    signals: dict[str, float]


_F32 = struct.Struct("<f")


def _f32_bits(value: float) -> int:
    return int.from_bytes(_F32.pack(value), "little")


def _bits_f32(raw: int) -> float:
    return float(_F32.unpack(raw.to_bytes(4, "little"))[0])


def _range_text(s: SignalDef) -> str:
    if s.choices is not None:
        return "the values " + ", ".join(f"{v} {n}" for v, n in s.choice_names().items())
    unit = f" {s.unit}" if s.unit else ""
    return f"[{s.minimum:g}, {s.maximum:g}]{unit}"


def _out_of_range(message: str, s: SignalDef, value: object) -> NoReturn:
    raise RangeError(f"{message}.{s.name} = {value!r} is outside {_range_text(s)}")


def _raw_out_of_range(message: str, s: SignalDef, raw: int) -> NoReturn:
    value = raw * s.scale + s.offset
    raise RangeError(f"{message}.{s.name} = {value:g} in the frame is outside {_range_text(s)}")


def _explain_encode(m: MessageDef, signals: object, exc: BaseException | None) -> NoReturn:
    """Slow path after a fast-path failure: say exactly what is wrong with ``signals``."""
    if not isinstance(signals, Mapping):
        raise PayloadError(f"{m.name}: signals must be a mapping, got {type(signals).__name__}")
    mux_def = m.multiplexer
    mux: int | None = None
    if mux_def is not None:
        if mux_def.name not in signals:
            raise PayloadError(f"{m.name}: missing signal {mux_def.name!r}")
        value = signals[mux_def.name]
        if value not in m.mux_values or isinstance(value, bool):
            names = ", ".join(f"{v} {n}" for v, n in mux_def.choice_names().items())
            raise RangeError(f"{m.name}.{mux_def.name} = {value!r} is not one of: {names}")
        mux = int(value)
    wanted = {s.name: s for s in m.signals_for(mux)}
    missing = [n for n in wanted if n not in signals]
    if missing:
        raise PayloadError(f"{m.name}: missing signal(s) {', '.join(missing)}")
    extra = [str(n) for n in signals if n not in wanted]
    if extra:
        raise PayloadError(
            f"{m.name}: no signal(s) {', '.join(extra)} here; expected {', '.join(wanted)}"
        )
    for name, s in wanted.items():
        value = signals[name]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise PayloadError(f"{m.name}.{name} must be a number, got {value!r}")
        if s.is_float or not math.isfinite(value):
            if not s.minimum <= value <= s.maximum:
                _out_of_range(m.name, s, value)
        elif not s.raw_minimum <= round((value - s.offset) / s.scale) <= s.raw_maximum:
            _out_of_range(m.name, s, value)
    raise PayloadError(f"{m.name}: cannot encode {dict(signals)!r}: {exc}")


def _encode_lines(m: MessageDef, s: SignalDef, indent: str) -> list[str]:
    v = f"v_{s.name}"
    r = f"r_{s.name}"
    lines = [f"{v} = sig[{s.name!r}]"]
    mask = (1 << s.length) - 1
    if s.is_float:
        # physical check on the float itself (also rejects NaN and infinities)
        lines.append(
            f"if not ({s.minimum!r} <= {v} <= {s.maximum!r}): _oor({m.name!r}, S[{s.name!r}], {v})"
        )
        lines.append(f"{r} = _f32_bits({v})")
    else:
        # range check on the rounded raw value, so every value decode returns encodes again
        if s.scale == 1 and s.offset == 0:
            lines.append(f"{r} = round({v})")
        elif s.offset == 0:
            lines.append(f"{r} = round({v} / {s.scale!r})")
        else:
            lines.append(f"{r} = round(({v} - {s.offset!r}) / {s.scale!r})")
        lines.append(
            f"if not ({s.raw_minimum} <= {r} <= {s.raw_maximum}): "
            f"_oor({m.name!r}, S[{s.name!r}], {v})"
        )
        if s.signed:
            r = f"({r} & {mask:#x})"
    lines.append(f"w |= {r} << {s.start}" if s.start else f"w |= {r}")
    return [indent + line for line in lines]


def _decode_lines(m: MessageDef, s: SignalDef, indent: str, strict: bool) -> list[str]:
    r = f"r_{s.name}"
    mask = (1 << s.length) - 1
    shifted = f"(w >> {s.start})" if s.start else "w"
    lines: list[str] = []
    if s.is_float:
        lines.append(f"{r} = _bits_f32({shifted} & {mask:#x})")
        if strict:
            lines.append(
                f"if not ({s.minimum!r} <= {r} <= {s.maximum!r}): "
                f"_oor({m.name!r}, S[{s.name!r}], {r})"
            )
        return [indent + line for line in lines]
    if s.signed:
        sign = 1 << (s.length - 1)
        lines.append(f"{r} = (({shifted} & {mask:#x}) ^ {sign:#x}) - {sign:#x}")
        full = (-sign, sign - 1)
    else:
        lines.append(f"{r} = {shifted} & {mask:#x}")
        full = (0, mask)
    if strict and (s.raw_minimum, s.raw_maximum) != full:
        lo, hi = s.raw_minimum, s.raw_maximum
        cond = f"{r} > {hi}" if lo == full[0] else f"not ({lo} <= {r} <= {hi})"
        lines.append(f"if {cond}: _roor({m.name!r}, S[{s.name!r}], {r})")
    return [indent + line for line in lines]


def _value_expr(s: SignalDef) -> str:
    r = f"r_{s.name}"
    if s.is_float or (s.scale == 1 and s.offset == 0):
        return r
    if s.offset == 0:
        return f"{r} * {s.scale!r}"
    return f"{r} * {s.scale!r} + {s.offset!r}"


def _generate(m: MessageDef) -> tuple[EncodeFn, DecodeFn, DecodeFn]:
    """Compile the encoder and the strict and lenient decoders of ``m``."""
    mux = m.multiplexer
    common = [s for s in m.signals if s.mux_ids is None]
    enc = ["def encode(sig):", "    w = 0"]
    for s in common:
        enc += _encode_lines(m, s, "    ")
    if mux is None:
        enc.insert(1, f"    if len(sig) != {len(common)}: raise _Bad")
    else:
        first = True
        for value in m.mux_values:
            extra = [s for s in m.signals if s.mux_ids is not None and value in s.mux_ids]
            kw = "if" if first else "elif"
            first = False
            enc.append(f"    {kw} v_{mux.name} == {value}:")
            enc.append(f"        if len(sig) != {len(common) + len(extra)}: raise _Bad")
            for s in extra:
                enc += _encode_lines(m, s, "        ")
        enc.append("    else: raise _Bad")
    enc.append(f"    return w.to_bytes({m.dlc}, 'little')")

    def decoder(strict: bool) -> list[str]:
        lines = [
            "def decode(data):",
            f"    if len(data) != {m.dlc}: _badlen(data)",
            "    w = int.from_bytes(data, 'little')",
        ]
        for s in common:
            lines += _decode_lines(m, s, "    ", strict)
        values = ", ".join(f"{s.name!r}: {_value_expr(s)}" for s in common)
        if mux is None:
            lines.append(f"    return {{{values}}}")
            return lines
        first = True
        for value in m.mux_values:
            extra = [s for s in m.signals if s.mux_ids is not None and value in s.mux_ids]
            kw = "if" if first else "elif"
            first = False
            lines.append(f"    {kw} r_{mux.name} == {value}:")
            for s in extra:
                lines += _decode_lines(m, s, "        ", strict)
            more = "".join(f", {s.name!r}: {_value_expr(s)}" for s in extra)
            lines.append(f"        return {{{values}{more}}}")
        lines.append(f"    _badmux(r_{mux.name})")
        return lines

    def badlen(data: bytes) -> NoReturn:
        raise PayloadError(f"{m.name} carries {m.dlc} data bytes, got {len(data)}")

    def badmux(value: int) -> NoReturn:
        assert mux is not None
        raise PayloadError(f"{m.name}: {mux.name} = {value} is not defined")

    namespace: dict[str, object] = {
        "S": {s.name: s for s in m.signals},
        "_oor": _out_of_range,
        "_roor": _raw_out_of_range,
        "_badlen": badlen,
        "_badmux": badmux,
        "_f32_bits": _f32_bits,
        "_bits_f32": _bits_f32,
        "_Bad": _BadSignals,
    }
    functions = []
    for tag, lines in (
        ("encode", enc),
        ("decode", decoder(True)),
        ("decode_lenient", decoder(False)),
    ):
        code = compile("\n".join(lines) + "\n", f"<protocol.can.codec {m.name} {tag}>", "exec")
        exec(code, namespace)  # generated from the catalogue only: no outside input
        functions.append(namespace.pop("decode" if tag != "encode" else "encode"))
    encode_fn, decode_fn, lenient_fn = functions
    return encode_fn, decode_fn, lenient_fn  # type: ignore[return-value]


class _BadSignals(Exception):
    """Internal: the fast path saw the wrong set of signals; the slow path explains."""


class _Codec(NamedTuple):
    definition: MessageDef
    encode: EncodeFn
    decode: DecodeFn
    decode_lenient: DecodeFn
    ids: dict[int | None, int]


def _build() -> tuple[dict[str, _Codec], dict[int, tuple[str, int | None, _Codec]]]:
    by_name: dict[str, _Codec] = {}
    by_id: dict[int, tuple[str, int | None, _Codec]] = {}
    for m in MESSAGES:
        enc, dec, lenient = _generate(m)
        nodes: tuple[int | None, ...] = (None,) if m.broadcast else m.nodes
        codec = _Codec(m, enc, dec, lenient, {n: m.frame_id(n) for n in nodes})
        by_name[m.name] = codec
        for node, frame_id in codec.ids.items():
            by_id[frame_id] = (m.name, node, codec)
    return by_name, by_id


_BY_NAME, _BY_ID = _build()


def message_def(name: str) -> MessageDef:
    """The definition of message ``name``; :class:`UnknownMessage` if the catalogue has none."""
    try:
        return _BY_NAME[name].definition
    except (KeyError, TypeError):
        raise UnknownMessage(f"no CAN message named {name!r}") from None


def message_for_id(arbitration_id: int) -> tuple[MessageDef, int | None]:
    """The definition and node (None for a broadcast) of an arbitration id."""
    try:
        _, node, codec = _BY_ID[arbitration_id]
    except (KeyError, TypeError):
        raise UnknownMessage(_unknown_id_text(arbitration_id)) from None
    return codec.definition, node


def _unknown_id_text(arbitration_id: object) -> str:
    if not isinstance(arbitration_id, int) or not 0 <= arbitration_id <= 0x7FF:
        return f"CAN id {arbitration_id!r} is not an 11-bit id"
    function, node = arbitration_id >> NODE_BITS, arbitration_id & ((1 << NODE_BITS) - 1)
    for m in MESSAGES:
        if m.function == function:
            where = "broadcast" if m.broadcast else f"nodes {m.nodes[0]}…{m.nodes[-1]}"
            return f"CAN id {arbitration_id:#05x}: {m.name} has no node {node} ({where})"
    return f"CAN id {arbitration_id:#05x}: no message has function code {function:#04x}"


def message_id(name: str, node: int | None = None) -> int:
    """The arbitration id of message ``name`` for ``node`` (None for a broadcast)."""
    try:
        codec = _BY_NAME[name]
    except (KeyError, TypeError):
        raise UnknownMessage(f"no CAN message named {name!r}") from None
    try:
        return codec.ids[node]
    except (KeyError, TypeError):
        raise RangeError(_bad_node_text(codec.definition, node)) from None


def _bad_node_text(m: MessageDef, node: object) -> str:
    if m.broadcast:
        return f"{m.name} is a broadcast: node must be None, got {node!r}"
    return f"{m.name}: node {node!r} is outside {m.nodes[0]}…{m.nodes[-1]}"


def encode(name: str, signals: Signals, node: int | None = None) -> tuple[int, bytes]:
    """Encode message ``name`` for ``node``: returns (arbitration id, data bytes).

    ``signals`` maps every signal of the message (for a multiplexed message: the multiplexer,
    the common signals and those its value selects) to a physical value.
    """
    try:
        codec = _BY_NAME[name]
    except (KeyError, TypeError):
        raise UnknownMessage(f"no CAN message named {name!r}") from None
    try:
        frame_id = codec.ids[node]
    except (KeyError, TypeError):
        raise RangeError(_bad_node_text(codec.definition, node)) from None
    try:
        return frame_id, codec.encode(signals)
    except (_BadSignals, KeyError, TypeError, AttributeError, ValueError, OverflowError) as exc:
        if isinstance(exc, RangeError):
            raise
        _explain_encode(codec.definition, signals, exc)


def decode(arbitration_id: int, data: bytes, *, strict: bool = True) -> DecodedFrame:
    """Decode one frame into physical signals.

    ``strict`` (default) rejects values outside the catalogue's ranges with
    :class:`RangeError`; ``strict=False`` returns them as they are (for monitors).
    """
    try:
        name, node, codec = _BY_ID[arbitration_id]
    except (KeyError, TypeError):
        raise UnknownMessage(_unknown_id_text(arbitration_id)) from None
    try:
        values = codec.decode(data) if strict else codec.decode_lenient(data)
    except TypeError:
        raise PayloadError(f"{name}: data must be bytes, got {type(data).__name__}") from None
    return DecodedFrame(name, node, values)
