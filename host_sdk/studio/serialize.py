"""The studio's wire format to the page: the hand's layout once, then every state as compact JSON.

A state goes to the page as arrays in the layout's canonical joint order (so a 60 Hz stream stays
small): ``pos`` (°), ``vel`` (°/s), ``cur`` (mA), ``force`` (mN, the tactile module over each
joint: see :data:`JOINT_MODULE`), ``mode`` (names), then each tactile module's force and contact
point as a fraction of its span, the fingers present and reporting, and faults. ``null`` stands for
a joint whose finger is absent. ``seq`` and ``t`` (the hand's clock, s) come from the hand; ``rx``
is the wall-clock time (ms since the epoch) at which the SDK received the state, so the page can
measure the stream's latency with its own clock (``Date.now()``; same machine, same clock).

This module needs no web framework: the server and the bench both use it.
"""

from __future__ import annotations

import math
import time
from typing import Any

from host_sdk.joints import ControlMode, Finger, HandLayout, JointSpec
from host_sdk.state import HandState

__all__ = [
    "JOINT_MODULE",
    "KNUCKLE_SPAN_MM",
    "PALM_HALF_SPAN_MM",
    "contact_fraction",
    "joint_force_mn",
    "layout_json",
    "state_json",
]

KNUCKLE_SPAN_MM = 22.0
"""Span of contact positions along a knuckle module, mm: ``x_c`` runs from strut 0 (0 mm) to
strut 1 (hand-spec §3: "±1 mm over 22 mm")."""

PALM_HALF_SPAN_MM = 15.0
"""Half the palm module's strut spacing, mm: ``y_c`` and ``z_c`` lie within ±15 mm
(**assumption**: the emulator's palm calibration of 30 mm struts; the seed gives no figure)."""

JOINT_MODULE = {0: "proximal", 1: "distal"}
"""The tactile module whose force the studio plots for each finger joint: joint 0 (knuckle base)
carries the proximal module, joint 1 the distal one. Palm joints have none (``null``)."""


def contact_fraction(value_mm: float, *, palm: bool) -> float | None:
    """A contact coordinate as a fraction of its module's span, in [0, 1] (the vendor's Touch
    marker position); None where it is not defined (NaN: no force sensed)."""
    if not math.isfinite(value_mm):
        return None
    frac = (
        (value_mm + PALM_HALF_SPAN_MM) / (2 * PALM_HALF_SPAN_MM)
        if palm
        else (value_mm / KNUCKLE_SPAN_MM)
    )
    return min(1.0, max(0.0, frac))


def _module_of(spec: JointSpec) -> str | None:
    if spec.is_palm:
        return None
    return f"{spec.finger.label}_{JOINT_MODULE[spec.joint_id]}"


def joint_force_mn(state: HandState, spec: JointSpec) -> float | None:
    """The force plotted for a joint: its module's combined force, mN (None for palm joints or an
    absent finger)."""
    name = _module_of(spec)
    mod = state.tactile.get(name) if name else None
    return None if mod is None else mod.force_mn


def _num(x: float) -> float | None:
    return x if math.isfinite(x) else None


def layout_json(layout: HandLayout) -> dict[str, Any]:
    """The hand's joints (names, finger, limits per mode) and tactile modules, for the page."""
    joints = []
    for j in layout.joints:
        limits = {}
        for mode in ControlMode:
            if mode in j.modes:
                lo, hi = j.target_range(mode)
                limits[mode.name.lower()] = {"min": lo, "max": hi, "unit": mode.unit}
        joints.append(
            {
                "name": j.name,
                "alias": j.alias,
                "finger": j.finger.label,
                "joint_id": j.joint_id,
                "moves_finger": j.moves_finger.label,
                "limits": limits,
                "module": _module_of(j),
            }
        )
    modules = [
        {
            "name": mod.name,
            "finger": mod.finger.label,
            "channels": mod.channels,
            "range_mn": mod.range_mn,
            "palm": mod.finger is Finger.PALM,
        }
        for mod in layout.tactile_modules
    ]
    return {
        "product": layout.product,
        "fingers": [f.label for f in layout.fingers],
        "joints": joints,
        "modules": modules,
    }


def state_json(state: HandState, index: int, *, now_wall: float | None = None) -> dict[str, Any]:
    """One state as the page receives it; ``index`` is the hub's running count (gaps in it are
    states the hub dropped for this page, gaps in ``seq`` states the hand or the link lost)."""
    layout = state.layout
    by = state.joints
    pos: list[float | None] = []
    vel: list[float | None] = []
    cur: list[float | None] = []
    force: list[float | None] = []
    mode: list[str | None] = []
    for j in layout.joints:
        js = by.get(j.name)
        if js is None:
            pos.append(None)
            vel.append(None)
            cur.append(None)
            mode.append(None)
        else:
            pos.append(_num(js.position_deg))
            vel.append(_num(js.velocity_dps))
            cur.append(_num(js.current_ma))
            mode.append(js.mode.name.lower())
        f = joint_force_mn(state, j)
        force.append(None if f is None else _num(f))
    tactile: dict[str, Any] = {}
    for name, mod in state.tactile.items():
        palm = mod.spec.finger is Finger.PALM
        tactile[name] = {
            "f": _num(mod.force_mn),
            "at": [contact_fraction(c, palm=palm) for c in mod.contact_mm],
        }
    wall = time.time() if now_wall is None else now_wall
    rx_wall = wall - max(0.0, time.monotonic() - state.received_s)
    return {
        "type": "state",
        "n": index,
        "seq": state.seq,
        "t": state.timestamp_s,
        "rx": rx_wall * 1000.0,
        "pos": pos,
        "vel": vel,
        "cur": cur,
        "force": force,
        "mode": mode,
        "tactile": tactile,
        "present": list(state.fingers_present),
        "reporting": list(state.fingers_reporting),
        "faults": {
            where: [b.name or "" for b in type(bits) if b and b in bits]
            for where, bits in state.faults.items()
        },
    }
