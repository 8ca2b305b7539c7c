"""The hand's state as user objects: joints by name, tactile modules, faults, time and sequence.

:func:`state_from_message` turns one :class:`protocol.host.messages.HandState` (the ≤ 60 Hz state
stream) into a :class:`HandState`::

    state.joints["finger_left_middle_joint"].position_deg   # vendor name
    state.joints["L0"].current_ma                           # or alias (host_sdk.joints)
    state.tactile["left_distal"].force_mn                    # combined force F_c (seed eq. 3.3)
    state.tactile["palm"].contact_mm                         # (y_c, z_c) in mm (seed eq. 3.4)
    state.faults                                             # {"left": FaultBits.OVERLOAD_J0}

Units: ° and °/s, mA, mN, mm, °C; ``timestamp_s`` is the hand's clock (s since power-up),
``received_s`` the host's ``time.monotonic()`` when the frame arrived, so ``age_s`` is how old
the sample is now. A joint of a finger that is absent (or still booting) is missing from
``joints``; in the flat vectors (:meth:`HandState.positions_deg`, :meth:`HandState.tactile_mn`)
its entries are NaN.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from host_sdk.joints import Finger, HandLayout, JointSpec, TactileModuleSpec
from protocol.host import FaultBits, JointMode
from protocol.host import messages as m

__all__ = [
    "HandState",
    "JointMap",
    "JointState",
    "TactileModule",
    "slot_name",
    "state_from_message",
]

_SLOT_NAMES = {0: "palm", 1: "left", 2: "right", 3: "middle"}


def slot_name(slot: int) -> str:
    """``palm``, ``left``, ``right``, ``middle`` for slots 0–3 (the 3F/2F hands), else ``slotN``."""
    return _SLOT_NAMES.get(slot, f"slot{slot}")


@dataclass(frozen=True, slots=True)
class JointState:
    """One joint's measured state."""

    spec: JointSpec
    mode: JointMode
    position_deg: float
    velocity_dps: float
    current_ma: float
    temperature_c: float

    @property
    def name(self) -> str:
        """Vendor joint name."""
        return self.spec.name

    @property
    def alias(self) -> str:
        """Short alias (``L0`` …)."""
        return self.spec.alias

    def as_json(self) -> dict[str, Any]:
        """``{position_deg, velocity_dps, current_ma, mode, temperature_c}``."""
        return {
            "position_deg": self.position_deg,
            "velocity_dps": self.velocity_dps,
            "current_ma": self.current_ma,
            "mode": self.mode.name.lower(),
            "temperature_c": self.temperature_c,
        }


@dataclass(frozen=True, slots=True)
class TactileModule:
    """A tactile module: its film-sensor forces and their combination (seed eq. 3.3/3.4).

    ``channels_mn``: each film sensor's force, mN. ``force_mn``: the combined force F_c = Σ F_si.
    ``contact_mm``: the contact point — ``(x_c,)`` along a knuckle, ``(y_c, z_c)`` on the palm —
    meaningful only while ``force_mn`` is above the sensors' 100 mN floor (hand-spec §3).
    """

    spec: TactileModuleSpec
    channels_mn: tuple[float, ...]
    force_mn: float
    contact_mm: tuple[float, ...]

    @property
    def name(self) -> str:
        """Module name (``left_proximal``, …, ``palm``)."""
        return self.spec.name

    def as_json(self) -> dict[str, Any]:
        """``{channels_mn, force_mn, contact_mm}``."""
        return {
            "channels_mn": list(self.channels_mn),
            "force_mn": self.force_mn,
            "contact_mm": list(self.contact_mm),
        }


class JointMap(Mapping[str, JointState]):
    """Joint states keyed by vendor name; lookup also takes aliases and suffix-less names."""

    __slots__ = ("_by_name", "_layout")

    def __init__(self, by_name: dict[str, JointState], layout: HandLayout) -> None:
        self._by_name = by_name
        self._layout = layout

    def __getitem__(self, key: str) -> JointState:
        try:
            return self._by_name[key]
        except KeyError:
            pass
        spec = self._layout.joint(key)  # ValueError for a name no hand has
        try:
            return self._by_name[spec.name]
        except KeyError:
            raise KeyError(
                f"{spec.name} is not in this state (its finger is absent or still booting)"
            ) from None

    def __contains__(self, key: object) -> bool:
        if not isinstance(key, str):
            return False
        try:
            self[key]
        except (KeyError, ValueError):
            return False
        return True

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_name)

    def __len__(self) -> int:
        return len(self._by_name)

    def __repr__(self) -> str:
        return f"JointMap({', '.join(self._by_name)})"


@dataclass(frozen=True)
class HandState:
    """One sample of the whole hand."""

    seq: int
    timestamp_s: float
    received_s: float
    layout: HandLayout
    joints: JointMap
    tactile: Mapping[str, TactileModule]
    fingers_present: tuple[str, ...]
    fingers_reporting: tuple[str, ...]
    faults: Mapping[str, FaultBits] = field(default_factory=dict)

    @property
    def age_s(self) -> float:
        """Seconds since this sample arrived at the host."""
        return time.monotonic() - self.received_s

    def positions_deg(self) -> tuple[float, ...]:
        """Joint positions in the layout's canonical order (NaN for a missing joint)."""
        by = self.joints._by_name
        return tuple(
            by[j.name].position_deg if j.name in by else math.nan for j in self.layout.joints
        )

    def tactile_mn(self) -> tuple[float, ...]:
        """Every film-sensor force in the layout's column order (16 on the 3F; NaN if absent)."""
        out = [math.nan] * self.layout.tactile_channels
        for module in self.tactile.values():
            for col, v in zip(module.spec.columns, module.channels_mn, strict=True):
                out[col] = v
        return tuple(out)

    def as_json(self) -> dict[str, Any]:
        """The ``dorahand state --json`` object: joints keyed by vendor name, tactile, fingers,
        faults (by finger, as flag names), timestamp and seq."""
        return {
            "product": self.layout.product,
            "seq": self.seq,
            "timestamp": self.timestamp_s,
            "fingers_present": list(self.fingers_present),
            "joints": {name: js.as_json() for name, js in self.joints.items()},
            "tactile": {name: mod.as_json() for name, mod in self.tactile.items()},
            "faults": {
                where: [b.name or "" for b in FaultBits if b and b in bits]
                for where, bits in self.faults.items()
            },
        }

    def __str__(self) -> str:
        joints = " ".join(f"{js.alias}={js.position_deg:.1f}" for js in self.joints.values())
        faults = f" faults={dict(self.faults)}" if self.faults else ""
        return f"HandState(seq={self.seq}, t={self.timestamp_s:.3f}s, {joints}{faults})"

    def __repr__(self) -> str:
        """One line: seq, hand time, age, joint positions (°), the largest module force and any
        faults; :meth:`dump` gives everything."""
        joints = " ".join(f"{js.alias}={js.position_deg:.1f}" for js in self.joints.values())
        strongest = max(self.tactile.values(), key=lambda mod: mod.force_mn, default=None)
        force = (
            f" max force {strongest.name}={strongest.force_mn:.0f}mN"
            if strongest is not None and strongest.force_mn > 0
            else ""
        )
        faults = (
            " faults=" + ",".join(f"{k}:{v.name}" for k, v in self.faults.items())
            if self.faults
            else ""
        )
        return (
            f"<HandState {self.layout.product} seq={self.seq} t={self.timestamp_s:.3f}s "
            f"age={self.age_s:.2f}s {joints}{force}{faults}>"
        )

    def dump(self) -> str:
        """Every field, one line per joint and tactile module (what ``repr`` leaves out)."""
        lines = [
            f"HandState {self.layout.product} seq {self.seq}, hand time {self.timestamp_s:.6f} s, "
            f"age {self.age_s:.3f} s",
            f"  present {', '.join(self.fingers_present) or '-'}; "
            f"reporting {', '.join(self.fingers_reporting) or '-'}",
        ]
        for js in self.joints.values():
            lines.append(
                f"  {js.alias:<3} {js.name:<26} {js.mode.name.lower():<8} "
                f"{js.position_deg:8.2f}° {js.velocity_dps:8.1f}°/s {js.current_ma:7.1f} mA "
                f"{js.temperature_c:5.1f} °C"
            )
        for mod in self.tactile.values():
            channels = " ".join(f"{c:.0f}" for c in mod.channels_mn)
            contact = ", ".join(f"{c:.1f}" for c in mod.contact_mm)
            lines.append(
                f"  {mod.name:<15} {mod.force_mn:8.0f} mN at ({contact}) mm; films {channels} mN"
            )
        for where, bits in self.faults.items():
            lines.append(f"  fault {where}: {bits!r}")
        return "\n".join(lines)


# --------------------------------------------------------------------------- conversion


@dataclass(frozen=True)
class _SlotTable:
    joints: tuple[JointSpec, ...]
    modules: tuple[TactileModuleSpec, ...]


def _tables(layout: HandLayout) -> dict[int, _SlotTable]:
    out: dict[int, _SlotTable] = {}
    for finger in layout.fingers:
        joints = tuple(sorted(layout.joints_of(finger), key=lambda j: j.joint_id))
        modules = tuple(mod for mod in layout.tactile_modules if mod.finger is finger)
        out[int(finger)] = _SlotTable(joints, modules)
    return out


_TABLE_CACHE: dict[str, dict[int, _SlotTable]] = {}


def _joint(spec: JointSpec, js: m.JointState) -> JointState:
    return JointState(
        spec, js.mode, js.position_deg, js.velocity_dps, js.current_ma, js.temperature_c
    )


def state_from_message(
    msg: m.HandState, layout: HandLayout, received_s: float | None = None
) -> HandState:
    """The user object for one state-stream message.

    Entries for slots the layout does not have (e.g. a sixth finger slot) are ignored.
    """
    tables = _TABLE_CACHE.get(layout.product)
    if tables is None:
        tables = _TABLE_CACHE[layout.product] = _tables(layout)
    joints: dict[str, JointState] = {}
    tactile: dict[str, TactileModule] = {}
    faults: dict[str, FaultBits] = {}
    reporting: list[str] = []
    palm = msg.palm
    if palm is not None and 0 in tables:
        palm_table = tables[0]
        reporting.append("palm")
        for spec, js in zip(palm_table.joints, palm.joints, strict=False):
            joints[spec.name] = _joint(spec, js)
        if palm_table.modules:
            mod = palm_table.modules[0]
            n = mod.channels
            point = (palm.contact_y_mm, palm.contact_z_mm) if n == 4 else (palm.contact_y_mm,)
            tactile[mod.name] = TactileModule(mod, palm.channels[:n], palm.force_mn, point)
        if palm.faults:
            faults["palm"] = palm.faults
    for finger in msg.fingers:
        t = tables.get(finger.slot)
        if t is None:
            continue
        name = Finger(finger.slot).label
        reporting.append(name)
        for spec, js in zip(t.joints, finger.joints, strict=False):
            joints[spec.name] = _joint(spec, js)
        for i, mod in enumerate(t.modules):
            contact = finger.modules[i]
            tactile[mod.name] = TactileModule(
                mod,
                finger.channels[2 * i : 2 * i + 2],
                contact.force_mn,
                (contact.position_mm,),
            )
        if finger.faults:
            faults[name] = finger.faults
    mask = msg.present_mask
    present = tuple(slot_name(s) for s in range(7) if mask & (1 << s))
    return HandState(
        seq=msg.sample_seq,
        timestamp_s=msg.timestamp_us * 1e-6,
        received_s=time.monotonic() if received_s is None else received_s,
        layout=layout,
        joints=JointMap(joints, layout),
        tactile=tactile,
        fingers_present=present,
        fingers_reporting=tuple(reporting),
        faults=faults,
    )
