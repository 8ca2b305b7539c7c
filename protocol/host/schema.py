"""Field specifications: one declaration per field gives its layout, units, range and docs.

A host message is a frozen dataclass whose fields carry a :class:`Spec` in their metadata
(declared with :func:`wire`). From those specs this module derives, for every record class:

* the ``construct`` layout of its payload (compiled, since construct's byte-aligned Structs
  compile well: about 5× faster than interpreted on this machine);
* validation and quantisation at construction: a value outside its range raises
  :class:`~protocol.errors.RangeError`, and a value between two wire steps is rounded to the
  nearest step, so ``decode(encode(m)) == m`` holds exactly;
* the conversion between user values (degrees, mA, mN, mm, …) and wire integers;
* the rows of the generated protocol document.

Both ends build their messages through the same classes, so both reject the same things.
"""

from __future__ import annotations

import dataclasses
import enum
import ipaddress
import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import construct as cs

from protocol.errors import PayloadError, ProtocolError, RangeError

_INT_FORMATS: dict[str, tuple[cs.Construct, int, int]] = {
    "u8": (cs.Int8ul, 0, 0xFF),
    "i8": (cs.Int8sl, -0x80, 0x7F),
    "u16": (cs.Int16ul, 0, 0xFFFF),
    "i16": (cs.Int16sl, -0x8000, 0x7FFF),
    "u32": (cs.Int32ul, 0, 0xFFFF_FFFF),
    "i32": (cs.Int32sl, -0x8000_0000, 0x7FFF_FFFF),
    "u64": (cs.Int64ul, 0, 0xFFFF_FFFF_FFFF_FFFF),
}


class Spec:
    """How one field travels: its wire layout, its range, its unit and its documentation."""

    doc: str = ""

    def layout(self) -> cs.Construct:
        """The construct layout of the field's wire form."""
        raise NotImplementedError

    def check(self, value: Any, where: str) -> Any:
        """Validate a user value; return its canonical (quantised) form or raise RangeError."""
        raise NotImplementedError

    def to_raw(self, value: Any) -> Any:
        """A canonical user value → what the construct layout builds."""
        return value

    def from_raw(self, raw: Any) -> Any:
        """What the construct layout parsed → the user value (validated later by ``check``)."""
        return raw

    def decode_raw(self, raw: Any) -> Any:
        """A parsed wire value → its canonical user value, validated (RangeError if not)."""
        return self.check(self.from_raw(raw), "value")

    def wire_type(self) -> str:
        """The wire type for the document, e.g. ``i16``."""
        raise NotImplementedError

    def unit(self) -> str:
        """The user-facing unit (with the wire step) for the document."""
        return ""

    def range_text(self) -> str:
        """The allowed range for the document."""
        return ""

    def wire_size(self) -> tuple[int, int]:
        """The smallest and largest encoded size in bytes."""
        raise NotImplementedError


_FLAG_MASKS: dict[type[enum.IntFlag], int] = {}


def _flag_mask(flags: type[enum.IntFlag]) -> int:
    """Every bit defined by ``flags`` (cached)."""
    mask = _FLAG_MASKS.get(flags)
    if mask is None:
        mask = 0
        for member in flags:
            mask |= int(member)
        _FLAG_MASKS[flags] = mask
    return mask


def _num(x: float) -> str:
    if float(x).is_integer():
        return f"{int(x)}"
    return f"{x:g}"


@dataclass(frozen=True)
class Scalar(Spec):
    """An integer on the wire; the user value is ``raw × scale`` in ``unit``.

    ``scale`` None means the user value is the integer itself (counts, ids, flags); otherwise it is
    a float rounded to ``digits`` decimals (the number of decimals of the scale), so the value a
    decoder produces is exactly the one the encoder was given after quantisation. ``lo``/``hi``
    are inclusive bounds in user units; ``enum`` makes the value an :class:`enum.IntEnum` (only its
    members are accepted) or :class:`enum.IntFlag` (only its defined bits are accepted).
    """

    fmt: str
    lo: float
    hi: float
    scale: float | None = None
    unit_name: str = ""
    enum: type[enum.IntEnum] | type[enum.IntFlag] | None = None
    doc: str = ""

    _raw_lo: int = dataclasses.field(init=False, repr=False, compare=False, default=0)
    _raw_hi: int = dataclasses.field(init=False, repr=False, compare=False, default=0)
    digits: int = dataclasses.field(init=False, repr=False, compare=False, default=0)
    """Decimals of the scale (0.01 → 2): canonical values are rounded to this many."""
    _flag_bits: int | None = dataclasses.field(init=False, repr=False, compare=False, default=None)
    """For an IntFlag ``enum``: every bit it defines (None otherwise)."""

    def __post_init__(self) -> None:
        _, wlo, whi = _INT_FORMATS[self.fmt]
        if self.scale is None:
            raw_lo, raw_hi, digits = int(self.lo), int(self.hi), 0
        else:
            raw_lo, raw_hi = round(self.lo / self.scale), round(self.hi / self.scale)
            digits = 0 if self.scale >= 1 else -math.floor(math.log10(self.scale) + 1e-9)
        if raw_lo < wlo or raw_hi > whi:
            raise ValueError(f"range {self.lo}…{self.hi} does not fit {self.fmt}")
        object.__setattr__(self, "_raw_lo", raw_lo)
        object.__setattr__(self, "_raw_hi", raw_hi)
        object.__setattr__(self, "digits", max(0, digits))
        if self.enum is not None and issubclass(self.enum, enum.IntFlag):
            object.__setattr__(self, "_flag_bits", _flag_mask(self.enum))

    def raw_bounds(self) -> tuple[int, int]:
        """The inclusive range in wire counts."""
        return self._raw_lo, self._raw_hi

    def decode_raw(self, raw: Any) -> Any:
        if not self._raw_lo <= raw <= self._raw_hi:
            shown = raw if self.scale is None else round(raw * self.scale, self.digits)
            raise RangeError(f"{shown} is outside {self.range_text()}{self._unit_suffix()}")
        if self.enum is not None:
            return self._enum_value(raw, "value")
        if self.scale is None:
            return raw
        return round(raw * self.scale, self.digits)

    def layout(self) -> cs.Construct:
        return _INT_FORMATS[self.fmt][0]

    def check(self, value: Any, where: str) -> Any:
        # Fast paths for the common exact types (the 60 Hz state report checks ~90 fields per
        # sample): the same results as the general path below, without its isinstance chain.
        # Anything unusual, and every error, goes the general way (same messages).
        kind = type(value)
        if self.scale is not None:
            if (kind is float or kind is int) and math.isfinite(value):
                raw = round(value / self.scale)
                if self._raw_lo <= raw <= self._raw_hi:
                    return round(raw * self.scale, self.digits)
        elif self.enum is None:
            if kind is int and self.lo <= value <= self.hi:
                return value
        elif kind is self.enum and self.lo <= value <= self.hi:
            flag_bits = self._flag_bits
            if flag_bits is None or not int(value) & ~flag_bits:
                return value  # a member: ``enum(value)`` would return this very object
        return self._check_general(value, where)

    def _check_general(self, value: Any, where: str) -> Any:
        if (isinstance(value, bool) or not isinstance(value, int | float)) and (
            self.enum is None or not isinstance(value, self.enum)
        ):
            raise RangeError(f"{where}: expected a number, got {value!r}")
        if self.scale is None:
            if isinstance(value, float):
                if not value.is_integer():
                    raise RangeError(f"{where}: expected an integer, got {value!r}")
                value = int(value)
            if not self.lo <= value <= self.hi:
                raise RangeError(
                    f"{where}: {value} is outside {self.range_text()}{self._unit_suffix()}"
                )
            if self.enum is not None:
                return self._enum_value(value, where)
            return value
        if not math.isfinite(value):
            raise RangeError(f"{where}: {value!r} is not a finite number")
        raw = round(value / self.scale)
        if not self._raw_lo <= raw <= self._raw_hi:
            raise RangeError(
                f"{where}: {value:g} is outside {self.range_text()}{self._unit_suffix()}"
            )
        canonical = round(raw * self.scale, self.digits)
        return canonical

    def _enum_value(self, value: int, where: str) -> Any:
        assert self.enum is not None
        if issubclass(self.enum, enum.IntFlag):
            known = _flag_mask(self.enum)
            if value & ~known:
                raise RangeError(
                    f"{where}: bits {value & ~known:#x} are not defined in {self.enum.__name__}"
                )
            return self.enum(value)
        try:
            return self.enum(value)
        except ValueError:
            names = ", ".join(f"{m.name}={int(m)}" for m in self.enum)
            raise RangeError(f"{where}: {value} is not one of {names}") from None

    def _unit_suffix(self) -> str:
        return f" {self.unit_name}" if self.unit_name else ""

    def to_raw(self, value: Any) -> Any:
        if self.scale is None:
            return int(value)
        return round(value / self.scale)

    def from_raw(self, raw: Any) -> Any:
        if self.scale is None:
            return raw
        return round(raw * self.scale, self.digits)

    def wire_type(self) -> str:
        return self.fmt

    def unit(self) -> str:
        if self.enum is not None:
            return self.enum.__name__
        if self.scale is None:
            return self.unit_name
        return f"{self.unit_name} (step {_num(self.scale)})"

    def range_text(self) -> str:
        if self.enum is not None and not issubclass(self.enum, enum.IntFlag):
            return ", ".join(f"{m.name}={int(m)}" for m in self.enum)
        if self.enum is not None:
            return "bits " + ", ".join(f"{m.name}={int(m):#x}" for m in self.enum)
        return f"{_num(self.lo)}…{_num(self.hi)}"

    def wire_size(self) -> tuple[int, int]:
        n = self.layout().sizeof()
        return n, n


@dataclass(frozen=True)
class Float32(Spec):
    """An IEEE-754 single on the wire; the user value is rounded to the nearest float32."""

    lo: float
    hi: float
    unit_name: str = ""
    doc: str = ""

    def layout(self) -> cs.Construct:
        return cs.Float32l

    def check(self, value: Any, where: str) -> Any:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise RangeError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value) or not self.lo <= value <= self.hi:
            raise RangeError(f"{where}: {value!r} is outside {self.range_text()}")
        return quantise_f32(float(value))

    def wire_type(self) -> str:
        return "f32"

    def unit(self) -> str:
        return self.unit_name

    def range_text(self) -> str:
        return f"{self.lo:g}…{self.hi:g} (finite)"

    def wire_size(self) -> tuple[int, int]:
        return 4, 4


def quantise_f32(value: float) -> float:
    """The float32 nearest ``value`` (RangeError where it overflows)."""
    try:
        out: float = struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        raise RangeError(f"{value!r} does not fit a float32") from None
    return out


@dataclass(frozen=True)
class Boolean(Spec):
    """A flag travelling as one byte, 0 or 1 (any other byte is a RangeError)."""

    doc: str = ""

    def layout(self) -> cs.Construct:
        return cs.Int8ul

    def check(self, value: Any, where: str) -> Any:
        if isinstance(value, bool):
            return value
        if isinstance(value, int) and value in (0, 1):
            return bool(value)
        raise RangeError(f"{where}: expected a bool (0 or 1), got {value!r}")

    def to_raw(self, value: Any) -> Any:
        return 1 if value else 0

    def wire_type(self) -> str:
        return "u8"

    def unit(self) -> str:
        return "bool"

    def range_text(self) -> str:
        return "0, 1"

    def wire_size(self) -> tuple[int, int]:
        return 1, 1


@dataclass(frozen=True)
class Text(Spec):
    """A UTF-8 string with a u8 byte-count prefix, at most ``max_bytes`` bytes."""

    max_bytes: int
    doc: str = ""

    def layout(self) -> cs.Construct:
        # Not Prefixed/PascalString: compiled, those accept a payload shorter than the prefix
        # says (construct 2.10.70 reads without checking); PrefixedArray checks.
        return cs.PrefixedArray(cs.Int8ul, cs.Int8ul)

    def check(self, value: Any, where: str) -> Any:
        if not isinstance(value, str):
            raise RangeError(f"{where}: expected a string, got {value!r}")
        n = len(value.encode("utf-8", "surrogatepass"))
        if n > self.max_bytes:
            raise RangeError(f"{where}: {n} bytes of UTF-8, at most {self.max_bytes} allowed")
        if "\x00" in value:
            raise RangeError(f"{where}: NUL characters are not allowed")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise RangeError(f"{where}: not encodable as UTF-8") from None
        return value

    def to_raw(self, value: Any) -> Any:
        return list(value.encode("utf-8"))

    def from_raw(self, raw: Any) -> Any:
        try:
            return bytes(raw).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise PayloadError(f"string is not valid UTF-8: {exc}") from None

    def wire_type(self) -> str:
        return f"u8 n + n bytes UTF-8 (n ≤ {self.max_bytes})"

    def unit(self) -> str:
        return "text"

    def range_text(self) -> str:
        return f"≤ {self.max_bytes} bytes, no NUL"

    def wire_size(self) -> tuple[int, int]:
        return 1, 1 + self.max_bytes


@dataclass(frozen=True)
class IPv4(Spec):
    """An IPv4 address as a dotted string for the user; 4 bytes, network order, on the wire."""

    doc: str = ""

    def layout(self) -> cs.Construct:
        return cs.Array(4, cs.Int8ul)  # compiled Bytes(4) does not check for a short read

    def check(self, value: Any, where: str) -> Any:
        if isinstance(value, ipaddress.IPv4Address):
            return str(value)
        if not isinstance(value, str):
            raise RangeError(f"{where}: expected a dotted IPv4 address, got {value!r}")
        try:
            return str(ipaddress.IPv4Address(value))
        except ValueError as exc:
            raise RangeError(f"{where}: {exc}") from None

    def to_raw(self, value: Any) -> Any:
        return list(ipaddress.IPv4Address(value).packed)

    def from_raw(self, raw: Any) -> Any:
        return str(ipaddress.IPv4Address(bytes(raw)))

    def wire_type(self) -> str:
        return "4 bytes (network order)"

    def unit(self) -> str:
        return "IPv4"

    def range_text(self) -> str:
        return "dotted quad"

    def wire_size(self) -> tuple[int, int]:
        return 4, 4


R = TypeVar("R", bound="Record")


@dataclass(frozen=True)
class Nested(Spec):
    """A record embedded in place."""

    record: type[Record]
    doc: str = ""

    def layout(self) -> cs.Construct:
        return self.record.layout()

    def check(self, value: Any, where: str) -> Any:
        if not isinstance(value, self.record):
            raise RangeError(f"{where}: expected a {self.record.__name__}, got {value!r}")
        return value

    def to_raw(self, value: Any) -> Any:
        return value.to_raw()

    def from_raw(self, raw: Any) -> Any:
        return self.record.from_raw(raw)

    def decode_raw(self, raw: Any) -> Any:
        return self.record.from_raw(raw)

    def wire_type(self) -> str:
        return self.record.__name__

    def wire_size(self) -> tuple[int, int]:
        return self.record.wire_size()


@dataclass(frozen=True)
class Optional(Spec):
    """A record that may be absent: a presence byte (0 or 1), then the record if 1."""

    record: type[Record]
    doc: str = ""

    def layout(self) -> cs.Construct:
        return cs.Struct(
            "present" / cs.Int8ul,
            "value" / cs.If(cs.this.present == 1, self.record.layout()),
        )

    def check(self, value: Any, where: str) -> Any:
        if value is not None and not isinstance(value, self.record):
            raise RangeError(f"{where}: expected a {self.record.__name__} or None, got {value!r}")
        return value

    def to_raw(self, value: Any) -> Any:
        if value is None:
            return {"present": 0, "value": None}
        return {"present": 1, "value": value.to_raw()}

    def from_raw(self, raw: Any) -> Any:
        if raw["present"] == 0:
            return None
        if raw["present"] != 1:
            raise PayloadError(f"presence byte {raw['present']} is neither 0 nor 1")
        return self.record.from_raw(raw["value"])

    def decode_raw(self, raw: Any) -> Any:
        return self.from_raw(raw)

    def wire_type(self) -> str:
        return f"u8 present + {self.record.__name__} if 1"

    def range_text(self) -> str:
        return "absent or present"

    def wire_size(self) -> tuple[int, int]:
        _, hi = self.record.wire_size()
        return 1, 1 + hi


_ITEM_WHERES: dict[str, tuple[str, ...]] = {}
"""``where`` → its items' error contexts ``where[i]`` (formatted once, not per check)."""


@dataclass(frozen=True)
class Array(Spec):
    """A list of records (or scalars) with a u8 count prefix; ``min_len``…``max_len`` items.

    ``fixed`` makes it a fixed-length array without a prefix (``min_len == max_len``). The user
    value is a tuple, so messages stay hashable and immutable.
    """

    item: Spec
    min_len: int
    max_len: int
    fixed: bool = False
    doc: str = ""

    def layout(self) -> cs.Construct:
        if self.fixed:
            return cs.Array(self.max_len, self.item.layout())
        return cs.PrefixedArray(cs.Int8ul, self.item.layout())

    def check(self, value: Any, where: str) -> Any:
        kind = type(value)  # tuple and list first: the ABC isinstance costs ~2 µs a call
        if (
            kind is not tuple
            and kind is not list
            and (not isinstance(value, Sequence) or isinstance(value, str | bytes))
        ):
            raise RangeError(f"{where}: expected a sequence, got {value!r}")
        if not self.min_len <= len(value) <= self.max_len:
            raise RangeError(f"{where}: {len(value)} items, {self.min_len}…{self.max_len} allowed")
        wheres = _ITEM_WHERES.get(where)
        if wheres is None or len(wheres) < len(value):
            wheres = tuple(f"{where}[{i}]" for i in range(len(value)))
            if len(_ITEM_WHERES) < 4096:  # record fields give a few hundred; callers any
                _ITEM_WHERES[where] = wheres
        check = self.item.check
        return tuple([check(v, w) for v, w in zip(value, wheres, strict=False)])

    def to_raw(self, value: Any) -> Any:
        to_raw = self.item.to_raw
        return [to_raw(v) for v in value]

    def from_raw(self, raw: Any) -> Any:
        if not self.fixed and len(raw) > self.max_len:
            raise RangeError(f"{len(raw)} items, at most {self.max_len} allowed")
        from_raw = self.item.from_raw
        return tuple(from_raw(v) for v in raw)

    def decode_raw(self, raw: Any) -> Any:
        if not self.min_len <= len(raw) <= self.max_len:
            raise RangeError(f"{len(raw)} items, {self.min_len}…{self.max_len} allowed")
        decode_raw = self.item.decode_raw
        return tuple([decode_raw(v) for v in raw])

    def wire_type(self) -> str:
        inner = self.item.wire_type()
        if self.fixed:
            return f"{self.max_len} × {inner}"
        return f"u8 n + n × {inner}"

    def unit(self) -> str:
        return self.item.unit()

    def range_text(self) -> str:
        inner = self.item.range_text()
        count = f"{self.max_len}" if self.fixed else f"n = {self.min_len}…{self.max_len}"
        return f"{count}; each {inner}" if inner else count

    def wire_size(self) -> tuple[int, int]:
        lo, hi = self.item.wire_size()
        prefix = 0 if self.fixed else 1
        return prefix + self.min_len * lo, prefix + self.max_len * hi


def wire(spec: Spec, default: Any = dataclasses.MISSING) -> Any:
    """Declare a dataclass field travelling as ``spec`` (optionally with a default)."""
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata={"wire": spec})
    if isinstance(default, list | dict | set):
        raise TypeError("mutable defaults are not allowed; use a tuple")
    return dataclasses.field(default=default, metadata={"wire": spec})


_FIELD_CHECKS: dict[type, tuple[tuple[str, Callable[[Any, str], Any], str], ...]] = {}
"""Per record class: its fields' checks with their error contexts (see Record.__post_init__)."""

Quantiser = Callable[[Any], Any]
_QUANTISERS: dict[type, tuple[tuple[str, Quantiser | None], ...]] = {}
"""Per record class: what :meth:`Record.trusted` does to each field (None: taken as it is)."""


def _quantiser(spec: Spec, where: str) -> Quantiser | None:
    """The canonical form of an in-range value of ``spec`` (what ``check`` returns for it); a
    value of an unexpected type goes through ``check`` itself."""
    if isinstance(spec, Scalar):
        scale, digits, check = spec.scale, spec.digits, spec.check
        if scale is not None:
            return lambda value: (
                round(round(value / scale) * scale, digits)
                if type(value) is float or type(value) is int
                else check(value, where)
            )
        kind = int if spec.enum is None else spec.enum
        return lambda value: value if type(value) is kind else check(value, where)
    if isinstance(spec, Array):
        item = _quantiser(spec.item, f"{where}[]")
        if item is None:
            return tuple
        return lambda value: tuple([item(v) for v in value])
    return None  # a Nested or Optional record was built (and checked or trusted) already


class Record:
    """Base of every wire record: validated, quantised and frozen at construction.

    Subclasses are ``@dataclass(frozen=True)`` classes whose fields are declared with
    :func:`wire`, then passed through :func:`record` (or ``messages.message``), which derives the
    layout. ``_check`` is a hook for rules that span fields (e.g. a joint target's range depends on
    its mode); it raises :class:`RangeError`.
    """

    __slots__ = ()
    _specs: ClassVar[tuple[tuple[str, Spec], ...]] = ()
    _layout: ClassVar[cs.Construct | None] = None
    _compiled: ClassVar[cs.Construct | None] = None

    def __post_init__(self) -> None:
        cls = type(self)
        # (field, check, "Class.field") per class, built once: formatting the error context of
        # every field of every record constructed cost more than checking it.
        checks = _FIELD_CHECKS.get(cls)
        if checks is None:
            checks = _FIELD_CHECKS[cls] = tuple(
                (field_name, spec.check, f"{cls.__name__}.{field_name}")
                for field_name, spec in cls._specs
            )
        setattr_ = object.__setattr__
        for field_name, check, where in checks:
            value = getattr(self, field_name)
            canonical = check(value, where)
            if canonical is not value:
                setattr_(self, field_name, canonical)
        self._check()

    def _check(self) -> None:
        """Cross-field rules; override where needed."""

    @classmethod
    def trusted(cls: type[R], *values: Any) -> R:
        """A record from values its (firmware) builder already keeps in range, fields in order.

        Like ``CanFrame.trusted``: for records the hand builds itself from state it holds in
        range (the 60 Hz state report: ~20 records a sample). Values are quantised to the wire
        step and enum fields converted exactly as construction does, and cross-field rules still
        run, so the record equals ``cls(*values)``; only the per-field type and range checks are
        skipped (a value out of range would still fail loudly, in ``struct`` at encode). Anything
        that comes from a wire or a user goes through the validating constructor or ``decode``.
        """
        quantisers = _QUANTISERS.get(cls)
        if quantisers is None:
            quantisers = _QUANTISERS[cls] = tuple(
                (name, _quantiser(spec, f"{cls.__name__}.{name}")) for name, spec in cls._specs
            )
        if len(values) != len(quantisers):
            raise TypeError(f"{cls.__name__}.trusted takes {len(quantisers)} values")
        obj = object.__new__(cls)
        setattr_ = object.__setattr__
        for (name, quantise), value in zip(quantisers, values, strict=True):
            setattr_(obj, name, value if quantise is None else quantise(value))
        obj._check()
        return obj

    @classmethod
    def layout(cls) -> cs.Construct:
        """The (uncompiled) construct layout of this record."""
        if cls._layout is None:
            raise TypeError(f"{cls.__name__} was not passed through @record")
        return cls._layout

    @classmethod
    def compiled(cls) -> cs.Construct:
        """The compiled construct layout (built once, on first use)."""
        if cls._compiled is None:
            cls._compiled = cls.layout().compile()
        return cls._compiled

    def to_raw(self) -> dict[str, Any]:
        """The wire-unit dictionary the construct layout builds."""
        return {name: spec.to_raw(getattr(self, name)) for name, spec in type(self)._specs}

    @classmethod
    def from_raw(cls: type[R], raw: Any) -> R:
        """Build a record from a parsed construct container, validating every field.

        The same ranges as construction apply; it skips only the re-quantisation of values that
        came off the wire already on its grid.
        """
        obj = object.__new__(cls)
        setattr_ = object.__setattr__
        for name, spec in cls._specs:
            try:
                setattr_(obj, name, spec.decode_raw(raw[name]))
            except RangeError as exc:
                raise type(exc)(f"{cls.__name__}.{name}: {exc}") from None
        obj._check()
        return obj

    @classmethod
    def wire_size(cls) -> tuple[int, int]:
        """The smallest and largest encoded size of this record in bytes."""
        lo = hi = 0
        for _, spec in cls._specs:
            a, b = spec.wire_size()
            lo += a
            hi += b
        return lo, hi

    @classmethod
    def specs(cls) -> tuple[tuple[str, Spec], ...]:
        """(field name, spec) pairs in wire order."""
        return cls._specs


# ---- fast encoding ----------------------------------------------------------------------------
# construct's compiled build costs ~80 µs for one 3-finger HandState (it makes a Container per
# record); the hand sends one 60 times a second. A record whose fields are all integers on the
# wire (Scalar, fixed or prefixed Arrays, Nested and Optional records of them) is packed instead
# with struct: consecutive integers go through one precompiled ``struct.Struct``. The bytes are
# the construct layout's, by construction and by test (tests/protocol/test_host_messages.py
# compares both for every registered message); anything else still builds through construct.
# Decoding is untouched: it always parses and validates through the layout.

Packer = Callable[[Any, bytearray], None]
"""Appends the wire form of a (validated) record to a bytearray."""

_STRUCT_CODES = {"u8": "B", "i8": "b", "u16": "H", "i16": "h", "u32": "I", "i32": "i", "u64": "Q"}
_PACKERS: dict[type, Packer | None] = {}


def _scalar_raw(spec: Scalar) -> Callable[[Any], int]:
    scale = spec.scale
    if scale is None:
        return int
    return lambda value: round(value / scale)


def _field_packer(spec: Spec) -> Packer | None:
    """A packer for a value travelling as ``spec`` (None: construct must build it)."""
    if isinstance(spec, Scalar):
        one = struct.Struct("<" + _STRUCT_CODES[spec.fmt]).pack
        raw = _scalar_raw(spec)
        return lambda value, out: out.extend(one(raw(value)))
    if isinstance(spec, Nested):
        return record_packer(spec.record)
    if isinstance(spec, Optional):
        inner = record_packer(spec.record)
        if inner is None:
            return None

        def optional(value: Any, out: bytearray, inner: Packer = inner) -> None:
            if value is None:
                out.append(0)
            else:
                out.append(1)
                inner(value, out)

        return optional
    if isinstance(spec, Array):
        item = _field_packer(spec.item)
        if item is None:
            return None
        fixed = spec.fixed

        def array(value: Any, out: bytearray, item: Packer = item) -> None:
            if not fixed:
                out.append(len(value))
            for v in value:
                item(v, out)

        return array
    return None


def _field_step(name: str, packer: Packer) -> Packer:
    def step(obj: Any, out: bytearray) -> None:
        packer(getattr(obj, name), out)

    return step


def record_packer(cls: type[Record]) -> Packer | None:
    """The struct packer of ``cls`` (cached), or None where a field needs construct."""
    if cls in _PACKERS:
        return _PACKERS[cls]
    _PACKERS[cls] = None  # a record nested in itself cannot be packed: construct builds it
    if cls.to_raw is not Record.to_raw or cls.layout.__func__ is not Record.layout.__func__:  # type: ignore[attr-defined]
        return None  # its own wire form (e.g. JointTarget, ParamValue): construct builds it
    steps: list[Packer] = []
    fmt: list[str] = []
    getters: list[tuple[str, Callable[[Any], int], int]] = []  # name, to raw, count (0: one)

    def flush() -> None:
        if not getters:
            return
        pack = struct.Struct("<" + "".join(fmt)).pack
        items = tuple(getters)

        def scalars(obj: Any, out: bytearray) -> None:
            values: list[int] = []
            for name, raw, count in items:
                value = getattr(obj, name)
                if count:
                    values.extend([raw(v) for v in value])
                else:
                    values.append(raw(value))
            out.extend(pack(*values))

        steps.append(scalars)
        fmt.clear()
        getters.clear()

    for name, spec in cls._specs:
        if isinstance(spec, Scalar):
            fmt.append(_STRUCT_CODES[spec.fmt])
            getters.append((name, _scalar_raw(spec), 0))
        elif isinstance(spec, Array) and spec.fixed and isinstance(spec.item, Scalar):
            fmt.append(_STRUCT_CODES[spec.item.fmt] * spec.max_len)
            getters.append((name, _scalar_raw(spec.item), spec.max_len))
        else:
            flush()
            packer = _field_packer(spec)
            if packer is None:
                return None
            steps.append(_field_step(name, packer))
    flush()
    chain = tuple(steps)

    def pack_record(obj: Any, out: bytearray) -> None:
        for step in chain:
            step(obj, out)

    _PACKERS[cls] = pack_record
    return pack_record


def record(cls: type[R]) -> type[R]:
    """Derive the layout of a dataclass record from its fields' specs."""
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls.__name__} must be a dataclass")
    specs = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get("wire")
        if not isinstance(spec, Spec):
            raise TypeError(f"{cls.__name__}.{f.name} has no wire spec")
        specs.append((f.name, spec))
    cls._specs = tuple(specs)
    cls._layout = cs.Struct(*[name / spec.layout() for name, spec in specs])
    cls._compiled = None
    _PACKERS.pop(cls, None)
    return cls


def parse_errors() -> tuple[type[BaseException], ...]:
    """Exceptions a construct parse of untrusted bytes may raise (translated to PayloadError)."""
    return (
        cs.ConstructError,
        struct.error,
        ValueError,
        TypeError,
        IndexError,
        KeyError,
        OverflowError,
        UnicodeDecodeError,
    )


def guard(fn: Callable[[], R], what: str) -> R:
    """Run a parse, translating anything but a ProtocolError into PayloadError."""
    try:
        return fn()
    except ProtocolError:
        raise
    except parse_errors() as exc:
        raise PayloadError(f"{what}: {exc}") from exc
