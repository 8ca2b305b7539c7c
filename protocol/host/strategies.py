"""Hypothesis strategies for every host message, derived from the field specs.

For property tests of both ends (and fuzzing a device through its host link)::

    from hypothesis import given
    from protocol.host.strategies import messages

    @given(messages())
    def test_round_trip(msg): ...

Needs ``hypothesis`` (the ``dev`` extra); nothing in the runtime packages imports this module.
Every strategy yields only valid messages: each range and cross-field rule is honoured, so
``decode(encode(m)) == m`` must hold for every example.
"""

from __future__ import annotations

import enum
import ipaddress
from collections.abc import Callable
from typing import Any

from hypothesis import strategies as st

from protocol import params as catalogue
from protocol.errors import RangeError
from protocol.host import limits
from protocol.host import messages as m
from protocol.host.enums import ALL, PALM_SLOT, SLOT_COUNT, JointMode
from protocol.host.schema import (
    Array,
    Boolean,
    Float32,
    IPv4,
    Nested,
    Optional,
    Record,
    Scalar,
    Spec,
    Text,
)

_TEXT_ALPHABET = st.characters(exclude_categories=["Cs"], exclude_characters="\x00")


def text(max_bytes: int) -> st.SearchStrategy[str]:
    """UTF-8 strings of at most ``max_bytes`` bytes without NUL."""
    return st.text(_TEXT_ALPHABET, max_size=max_bytes).filter(
        lambda s: len(s.encode("utf-8")) <= max_bytes
    )


def for_spec(spec: Spec) -> st.SearchStrategy[Any]:
    """A strategy of valid user values for one field spec."""
    if isinstance(spec, Scalar):
        lo, hi = spec.raw_bounds()
        if spec.enum is not None and issubclass(spec.enum, enum.IntFlag):
            flags = spec.enum
            mask = 0
            for member in flags:
                mask |= int(member)
            return st.integers(0, mask).map(spec.decode_raw)
        if spec.enum is not None:
            return st.sampled_from([e for e in spec.enum if lo <= int(e) <= hi])
        return st.integers(lo, hi).map(spec.decode_raw)
    if isinstance(spec, Float32):
        return st.floats(spec.lo, spec.hi, width=32, allow_nan=False, allow_infinity=False)
    if isinstance(spec, Boolean):
        return st.booleans()
    if isinstance(spec, Text):
        return text(spec.max_bytes)
    if isinstance(spec, IPv4):
        return st.ip_addresses(v=4).map(str)
    if isinstance(spec, Nested):
        return records(spec.record)
    if isinstance(spec, Optional):
        return st.none() | records(spec.record)
    if isinstance(spec, Array):
        return st.lists(for_spec(spec.item), min_size=spec.min_len, max_size=spec.max_len).map(
            tuple
        )
    raise TypeError(f"no strategy for {spec!r}")


@st.composite
def _generic(draw: st.DrawFn, cls: type[Record]) -> Record:
    kwargs = {name: draw(for_spec(spec)) for name, spec in cls.specs()}
    try:
        return cls(**kwargs)
    except RangeError:
        from hypothesis import reject

        reject()


@st.composite
def joint_targets(draw: st.DrawFn, slot: int | None = None) -> m.JointTarget:
    """Valid joint targets (palm: position only; each mode within its joint's range)."""
    s = draw(st.integers(0, SLOT_COUNT - 1)) if slot is None else slot
    joint = draw(st.integers(0, 1))
    modes = [JointMode.POSITION] if s == PALM_SLOT else [JointMode(i) for i in range(4)]
    mode = draw(st.sampled_from(modes))
    spec = m.JointTarget.value_spec(s, joint, mode)
    lo, hi = spec.raw_bounds()
    value = spec.decode_raw(draw(st.integers(lo, hi)))
    return m.JointTarget(s, joint, mode, value)


def _unique_joint_list(item: st.SearchStrategy[Any]) -> st.SearchStrategy[tuple[Any, ...]]:
    return st.lists(
        item, min_size=1, max_size=SLOT_COUNT * 2, unique_by=lambda t: (t.slot, t.joint)
    ).map(tuple)


@st.composite
def param_values(
    draw: st.DrawFn, params: tuple[catalogue.Param, ...] = catalogue.PARAMETERS
) -> m.ParamValue:
    """Valid values of parameters drawn from ``params``."""
    p = draw(st.sampled_from(params))
    if p.type is catalogue.ParamType.FLOAT32:
        value: float = draw(
            st.floats(p.minimum, p.maximum, width=32, allow_nan=False, allow_infinity=False)
        )
    else:
        value = draw(st.integers(int(p.minimum), int(p.maximum)))
    return m.ParamValue(p.id, value)


def _param_list(params: tuple[catalogue.Param, ...]) -> st.SearchStrategy[tuple[Any, ...]]:
    return st.lists(
        param_values(params),
        max_size=min(limits.PARAMS_PER_PAGE, len(params)),
        unique_by=lambda p: p.param_id,
    ).map(tuple)


_RW_PARAMS = tuple(p for p in catalogue.PARAMETERS if p.access is catalogue.Access.RW)


@st.composite
def hand_states(draw: st.DrawFn) -> m.HandState:
    """Valid state samples: any set of present slots, any subset of them reporting."""
    present = draw(st.integers(0, 0x7F))
    finger_slots = [s for s in range(1, SLOT_COUNT) if present & (1 << s)]
    reporting = [s for s in finger_slots if draw(st.booleans())]
    fingers = []
    for s in reporting:
        kw = {name: draw(for_spec(spec)) for name, spec in m.FingerState.specs() if name != "slot"}
        fingers.append(m.FingerState(slot=s, **kw))
    palm = draw(records(m.PalmState)) if present & 1 and draw(st.booleans()) else None
    return m.HandState(
        timestamp_us=draw(st.integers(0, 2**64 - 1)),
        sample_seq=draw(st.integers(0, 2**32 - 1)),
        present_mask=present,
        palm=palm,
        fingers=tuple(fingers),
    )


@st.composite
def _networks(draw: st.DrawFn, cls: type[m.SetNetwork] | type[m.NetworkSettings]) -> Any:
    prefix = draw(st.integers(1, 30))
    base = draw(st.ip_addresses(v=4))
    net = ipaddress.IPv4Network(f"{base}/{prefix}", strict=False)
    size = net.num_addresses
    ip = net.network_address + draw(st.integers(1, size - 2))
    gw_index = draw(st.integers(0, size - 2))
    gateway = "0.0.0.0" if gw_index == 0 else str(net.network_address + gw_index)
    kwargs: dict[str, Any] = {"ip": str(ip), "netmask": str(net.netmask), "gateway": gateway}
    if cls is m.NetworkSettings:
        kwargs["ref_seq"] = draw(st.integers(0, 0xFFFF))
    try:
        return cls(**kwargs)
    except RangeError:
        from hypothesis import reject

        reject()


@st.composite
def _config_pages(draw: st.DrawFn) -> m.ConfigPage:
    count = draw(st.integers(1, 255))
    return m.ConfigPage(
        ref_seq=draw(st.integers(0, 0xFFFF)),
        slot=draw(st.integers(0, SLOT_COUNT - 1)),
        page=draw(st.integers(0, count - 1)),
        page_count=count,
        params=draw(_param_list(catalogue.PARAMETERS)),
    )


_CUSTOM: dict[type[Record], Callable[[], st.SearchStrategy[Any]]] = {
    m.JointTarget: joint_targets,
    m.ParamValue: param_values,
    m.HandState: hand_states,
    m.JointControl: lambda: _unique_joint_list(joint_targets()).map(m.JointControl),
    m.SetMaxCurrent: lambda: _unique_joint_list(records(m.JointCurrentLimit)).map(m.SetMaxCurrent),
    m.SetSpeed: lambda: _unique_joint_list(records(m.JointSpeed)).map(m.SetSpeed),
    m.Stop: lambda: st.builds(
        m.Stop,
        st.sampled_from([*range(SLOT_COUNT), ALL]),
        st.sampled_from([0, 1, ALL]),
    ),
    m.SetNetwork: lambda: _networks(m.SetNetwork),
    m.NetworkSettings: lambda: _networks(m.NetworkSettings),
    m.ConfigPage: _config_pages,
    m.ConfigWrite: lambda: st.builds(
        m.ConfigWrite,
        st.integers(0, SLOT_COUNT - 1),
        _param_list(_RW_PARAMS),
        st.booleans(),
    ),
    m.RtkpReport: lambda: st.builds(
        m.RtkpReport,
        st.integers(0, 0xFFFF),
        st.integers(0, SLOT_COUNT - 1),
        _param_list(catalogue.RUNTIME_KEY_PARAMETERS),
    ),
}


def records(cls: type[Record]) -> st.SearchStrategy[Any]:
    """Valid instances of a record or message class."""
    custom = _CUSTOM.get(cls)
    if custom is not None:
        return custom()
    return _generic(cls)


def messages(classes: tuple[type[m.Message], ...] | None = None) -> st.SearchStrategy[Any]:
    """Valid messages of any registered type (or of ``classes``)."""
    chosen = classes if classes is not None else tuple(m.REGISTRY.values())
    return st.sampled_from(chosen).flatmap(records)
