"""What users of the real hand already have: the vendor's flat vector, gestures and strategy files.

**Flat vector** (``hand_joint_control(std::vector<float>)``, vendor-and-peers §2.5 #15/16, the
ROS ``control_joint`` service)::

    [mode, hand_type, palm_j0, palm_j1, left_j0, left_j1, right_j0, right_j1, middle_j0, middle_j1]

``mode`` 0 position (°), 1 current (mA), 2 velocity (°/s), 3 force (vendor unit, grams-force by
default: see :data:`VENDOR_FORCE_UNIT`); ``hand_type`` 0 for the 3F hand (the 5F sample passes 1,
with 16 values, which this SDK has no joint table for); then (joint 0, joint 1) per target in
finger-id order (palm, left, right, middle); **9999 means "no motion"** for that joint. Palm
joint 0 turns the left finger, joint 1 the right (see :mod:`host_sdk.joints`).

*The vendor sample's bug is not reproduced*: its demo gates joint 1 on joint 0 (it reads a
finger's joint-1 target only when the joint-0 target is not 9999), so ``[..., 9999, 30, ...]``
silently drops the joint-1 move. Here every value stands on its own: 9999 on joint 0 and 30 on
joint 1 moves joint 1 only (vendor-and-peers §2.9, gotcha 1).

**Gestures**: of the GUI's 13 gestures only RESET, HOLD, OPEN, CATCH, PITCH, YEAH and POINTER
apply to the 3F hand (vendor-and-peers §2.7). The vendor does not publish their angles; those in
:data:`GESTURES_3F` are this SDK's **plausible choices**, with the sign convention: 0° is a
straight finger, positive finger angles flex it towards the palm, positive palm angles turn the
left/right finger to face the middle one more squarely.

**Strategy files** (the GUI's ``strategy_template.json``): an object of nodes ``state_N``, each
``{control_num, finger_id[], joint_id[], target_type, target_value[], duration_time}`` with
``target_type`` one of position, speed, force, current and ``duration_time`` in ms; run in
order of N. The GUI sorts nodes by name; this parser sorts by the number (so ``state_10`` comes
after ``state_9``, which a plain string sort would get wrong) and refuses any key that is not a
``state_N`` node, so a typo cannot silently drop a step.
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from host_sdk.commands import JointCommand, parse_mode
from host_sdk.errors import StrategyError
from host_sdk.joints import THREE_FINGER, ControlMode, Finger, HandLayout
from protocol.units import gram_force_to_newton, newton_to_gram_force

__all__ = [
    "GESTURES_3F",
    "NO_MOTION",
    "VECTOR_LENGTH_3F",
    "VENDOR_FORCE_UNIT",
    "VENDOR_ONLY_5F_GESTURES",
    "Gesture",
    "Strategy",
    "StrategyStep",
    "dump_strategy",
    "gesture",
    "load_strategy",
    "parse_strategy",
    "parse_vendor_vector",
    "to_vendor_vector",
]

log = logging.getLogger(__name__)

NO_MOTION = 9999.0
"""The vendor's "no motion" sentinel in a flat vector (vendor-and-peers §2.5)."""

VECTOR_LENGTH_3F = 10
"""A 3F flat vector: mode, hand type, then 4 targets × 2 joints."""

HAND_TYPE_3F = 0
"""The second value of a 3F flat vector (the vendor's 3F sample passes 0, the 5F one 1)."""

VENDOR_FORCE_UNIT: Literal["gf", "mN"] = "gf"
"""Unit of force values in vendor vectors and strategy files: grams-force, the vendor GUI's force
unit ("force(g)"; vendor-and-peers §2.5 #14). **Assumption**: the vendor never states the unit of
its library call; pass ``force_unit="mN"`` where a file was written in millinewtons."""

_VECTOR_ORDER = (Finger.PALM, Finger.LEFT, Finger.RIGHT, Finger.MIDDLE)


def _force_to_mn(value: float, unit: Literal["gf", "mN"]) -> float:
    return gram_force_to_newton(value) * 1000.0 if unit == "gf" else value


def _mn_to_force(value_mn: float, unit: Literal["gf", "mN"]) -> float:
    return newton_to_gram_force(value_mn / 1000.0) if unit == "gf" else value_mn


# --------------------------------------------------------------------------- flat vector


def parse_vendor_vector(
    values: Sequence[float],
    *,
    layout: HandLayout = THREE_FINGER,
    force_unit: Literal["gf", "mN"] = VENDOR_FORCE_UNIT,
) -> JointCommand:
    """The vendor's flat vector as a checked :class:`JointCommand` (9999 = no motion).

    :raises StrategyError: (a ``ValueError``) wrong length or hand type, an unknown mode, every
        joint 9999, or a target out of range or in a mode its joint lacks (palm: position only).
    """
    vec = list(values)
    if len(vec) != VECTOR_LENGTH_3F:
        raise StrategyError(
            f"a 3F vendor vector has {VECTOR_LENGTH_3F} values "
            "[mode, hand_type, palm_j0, palm_j1, left_j0, left_j1, right_j0, right_j1, "
            f"middle_j0, middle_j1]; got {len(vec)}"
        )
    try:
        nums = [float(v) for v in vec]
    except (TypeError, ValueError):
        raise StrategyError(f"a vendor vector holds numbers only; got {vec!r}") from None
    if not nums[0].is_integer():
        raise StrategyError(f"vendor vector mode must be 0..3; got {vec[0]!r}")
    try:
        mode = parse_mode(int(nums[0]))
    except ValueError as exc:
        raise StrategyError(f"vendor vector: {exc}") from None
    if nums[1] != HAND_TYPE_3F:
        raise StrategyError(
            f"vendor vector hand type {vec[1]!r} is not the 3F hand's ({HAND_TYPE_3F}); "
            "the 5F vector (hand type 1, 16 values) has no joint table in this SDK"
        )
    targets: dict[str, float] = {}
    for i, finger in enumerate(_VECTOR_ORDER):
        for joint_id in (0, 1):
            value = nums[2 + 2 * i + joint_id]
            if value == NO_MOTION:
                continue  # each joint on its own: the vendor sample's j1-on-j0 gate is a bug
            try:
                spec = layout.by_address(int(finger), joint_id)
            except ValueError as exc:
                raise StrategyError(f"vendor vector: {exc}") from None
            if mode is ControlMode.FORCE:
                value = _force_to_mn(value, force_unit)
            targets[spec.name] = value
    if not targets:
        raise StrategyError("vendor vector moves nothing: every joint target is 9999")
    try:
        return JointCommand.create(mode, targets, layout)
    except ValueError as exc:
        raise StrategyError(f"vendor vector: {exc}") from None


def to_vendor_vector(
    command: JointCommand,
    *,
    layout: HandLayout = THREE_FINGER,
    force_unit: Literal["gf", "mN"] = VENDOR_FORCE_UNIT,
) -> list[float]:
    """The vendor flat vector of a command (joints it leaves out become 9999)."""
    vec = [float(command.mode), float(HAND_TYPE_3F)] + [NO_MOTION] * (VECTOR_LENGTH_3F - 2)
    for name, value in command.targets.items():
        spec = layout.joint(name)
        slot = 2 + 2 * _VECTOR_ORDER.index(spec.finger) + spec.joint_id
        out = _mn_to_force(value, force_unit) if command.mode is ControlMode.FORCE else value
        vec[slot] = float(out)
    return vec


# --------------------------------------------------------------------------- gestures


@dataclass(frozen=True)
class Gesture:
    """A named posture: a position target (°) for every joint of the 3F hand."""

    name: str
    description: str
    positions_deg: Mapping[str, float]

    def command(self, layout: HandLayout = THREE_FINGER) -> JointCommand:
        """The position command that takes the hand to this posture."""
        return JointCommand.create(ControlMode.POSITION, self.positions_deg, layout)


def _g(name: str, description: str, **by_alias: float) -> Gesture:
    return Gesture(name, description, {THREE_FINGER.joint(a).name: v for a, v in by_alias.items()})


_STRAIGHT = {"LP": 0.0, "RP": 0.0}

GESTURES_3F: Mapping[str, Gesture] = {
    g.name: g
    for g in (
        _g("RESET", "every joint to zero (what hand_reset() does)", **_STRAIGHT,
           L0=0, L1=0, R0=0, R1=0, M0=0, M1=0),
        _g("OPEN", "fingers bent back, wide open to approach an object", **_STRAIGHT,
           L0=-30, L1=0, R0=-30, R1=0, M0=-30, M1=0),
        _g("HOLD", "power grasp around a cylinder of about 60 mm", **_STRAIGHT,
           L0=45, L1=45, R0=45, R1=45, M0=45, M1=45),
        _g("CATCH", "claw: knuckles half bent, tips curled, ready to close on an object",
           **_STRAIGHT, L0=30, L1=60, R0=30, R1=60, M0=30, M1=60),
        _g("PITCH", "pinch (the vendor's spelling) between left and middle tips; right turned away",
           LP=0, L0=50, L1=30, RP=90, R0=0, R1=0, M0=50, M1=30),
        _g("YEAH", "V sign: left and right straight, middle curled", **_STRAIGHT,
           L0=0, L1=0, R0=0, R1=0, M0=90, M1=90),
        _g("POINTER", "pointing: left straight, right and middle curled", **_STRAIGHT,
           L0=0, L1=0, R0=90, R1=90, M0=90, M1=90),
    )
}  # fmt: skip
"""The seven vendor gestures valid on the 3F hand; angles are this SDK's plausible choices."""

VENDOR_ONLY_5F_GESTURES = ("GOOD", "OK", "CHECK", "ANGRY", "LOVE", "ROCK")
"""GUI gestures that need five fingers (vendor-and-peers §2.7)."""


def gesture(name: str) -> Gesture:
    """The 3F gesture called ``name`` (case-insensitive).

    :raises ValueError: unknown, or a 5F-only gesture; the message lists the 3F gestures.
    """
    key = str(name).strip().upper()
    if key in GESTURES_3F:
        return GESTURES_3F[key]
    known = ", ".join(GESTURES_3F)
    if key in VENDOR_ONLY_5F_GESTURES:
        raise ValueError(f"{key} needs the 5-finger hand; the 3F hand has {known}")
    raise ValueError(f"unknown gesture {name!r}; the 3F hand has {known}")


# --------------------------------------------------------------------------- strategy files


@dataclass(frozen=True)
class StrategyStep:
    """One node of a strategy: a command, then a wait of ``duration_s`` before the next."""

    name: str
    command: JointCommand
    duration_s: float


@dataclass(frozen=True)
class Strategy:
    """A timed sequence of joint commands from a vendor strategy file."""

    steps: tuple[StrategyStep, ...]
    source: str = ""

    @property
    def duration_s(self) -> float:
        """Total run time of one pass, s."""
        return sum(s.duration_s for s in self.steps)

    def __len__(self) -> int:
        return len(self.steps)


_NODE = re.compile(r"^state_(\d+)$")
_NODE_FIELDS = {
    "control_num",
    "finger_id",
    "joint_id",
    "target_type",
    "target_value",
    "duration_time",
}
_TARGET_TYPES = {"position", "speed", "force", "current"}


def _int(where: str, field: str, value: Any) -> int:
    number = isinstance(value, int | float) and not isinstance(value, bool)
    if not number or not float(value).is_integer():
        raise StrategyError(f"{where}: {field} must be an integer, got {value!r}")
    return int(value)


def _list(where: str, field: str, value: Any, n: int) -> list[Any]:
    if not isinstance(value, list):
        raise StrategyError(f"{where}: {field} must be a list, got {value!r}")
    if len(value) != n:
        raise StrategyError(f"{where}: {field} has {len(value)} entries, control_num says {n}")
    return value


def _step(
    name: str, node: Any, layout: HandLayout, force_unit: Literal["gf", "mN"]
) -> StrategyStep:
    where = f"strategy node {name}"
    if not isinstance(node, Mapping):
        raise StrategyError(f"{where} must be an object, got {type(node).__name__}")
    missing = sorted(_NODE_FIELDS - set(node))
    if missing:
        raise StrategyError(f"{where} lacks {', '.join(missing)}")
    unknown = sorted(set(node) - _NODE_FIELDS)
    if unknown:
        raise StrategyError(
            f"{where} has unknown field(s) {', '.join(unknown)} "
            f"(known: {', '.join(sorted(_NODE_FIELDS))})"
        )
    n = _int(where, "control_num", node["control_num"])
    if n < 1:
        raise StrategyError(f"{where}: control_num must be at least 1, got {n}")
    fingers = _list(where, "finger_id", node["finger_id"], n)
    joints = _list(where, "joint_id", node["joint_id"], n)
    values = _list(where, "target_value", node["target_value"], n)
    kind = node["target_type"]
    if kind not in _TARGET_TYPES:
        raise StrategyError(
            f"{where}: target_type {kind!r} is not one of {', '.join(sorted(_TARGET_TYPES))}"
        )
    mode = parse_mode(str(kind))
    duration_ms = node["duration_time"]
    if isinstance(duration_ms, bool) or not isinstance(duration_ms, int | float):
        raise StrategyError(f"{where}: duration_time must be a number of ms, got {duration_ms!r}")
    if not (math.isfinite(duration_ms) and duration_ms > 0):
        raise StrategyError(f"{where}: duration_time must be positive ms, got {duration_ms!r}")
    targets: list[tuple[str, float]] = []
    for f, j, v in zip(fingers, joints, values, strict=True):
        try:
            spec = layout.by_address(_int(where, "finger_id", f), _int(where, "joint_id", j))
        except ValueError as exc:
            raise StrategyError(f"{where}: {exc}") from None
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise StrategyError(f"{where}: target_value {v!r} is not a number")
        value = _force_to_mn(float(v), force_unit) if mode is ControlMode.FORCE else float(v)
        targets.append((spec.name, value))
    try:
        command = JointCommand.create(mode, targets, layout)
    except ValueError as exc:
        raise StrategyError(f"{where}: {exc}") from None
    return StrategyStep(name, command, float(duration_ms) / 1000.0)


def parse_strategy(
    document: Mapping[str, Any],
    *,
    layout: HandLayout = THREE_FINGER,
    force_unit: Literal["gf", "mN"] = VENDOR_FORCE_UNIT,
    source: str = "",
) -> Strategy:
    """A parsed, validated strategy from the decoded JSON object.

    :raises StrategyError: (a ``ValueError``) a key that is not ``state_N``, a node with a
        missing, unknown or inconsistent field, an unknown joint, or a value out of range.
    """
    if not isinstance(document, Mapping):
        raise StrategyError(f"a strategy is a JSON object of state_N nodes, got {document!r}")
    numbered: list[tuple[int, str]] = []
    for key in document:
        m = _NODE.match(str(key))
        if m is None:
            raise StrategyError(f"strategy key {key!r} is not a node name of the form state_N")
        numbered.append((int(m.group(1)), str(key)))
    numbered.sort()
    for (a, ka), (b, kb) in itertools.pairwise(numbered):
        if a == b:
            raise StrategyError(f"strategy nodes {ka} and {kb} have the same number")
    if not numbered:
        raise StrategyError("the strategy has no state_N nodes")
    steps = tuple(_step(k, document[k], layout, force_unit) for _, k in numbered)
    return Strategy(steps, source)


def load_strategy(
    path: str | Path,
    *,
    layout: HandLayout = THREE_FINGER,
    force_unit: Literal["gf", "mN"] = VENDOR_FORCE_UNIT,
) -> Strategy:
    """Read and validate a vendor strategy file.

    :raises StrategyError: not valid JSON, or not a valid strategy (the message says where).
    :raises OSError: the file cannot be read.
    """
    p = Path(path)
    text = p.read_text(encoding="utf-8")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise StrategyError(f"{p}: not valid JSON ({exc})") from None
    try:
        return parse_strategy(doc, layout=layout, force_unit=force_unit, source=str(p))
    except StrategyError as exc:
        raise StrategyError(f"{p}: {exc}") from None


def dump_strategy(
    strategy: Strategy,
    *,
    layout: HandLayout = THREE_FINGER,
    force_unit: Literal["gf", "mN"] = VENDOR_FORCE_UNIT,
) -> dict[str, Any]:
    """The vendor JSON object of a strategy (nodes renumbered ``state_0`` … in order)."""
    out: dict[str, Any] = {}
    kinds = {
        ControlMode.POSITION: "position",
        ControlMode.VELOCITY: "speed",
        ControlMode.FORCE: "force",
        ControlMode.CURRENT: "current",
    }
    for i, step in enumerate(strategy.steps):
        cmd = step.command
        specs = [layout.joint(n) for n in cmd.targets]
        values = [
            _mn_to_force(v, force_unit) if cmd.mode is ControlMode.FORCE else v
            for v in cmd.targets.values()
        ]
        out[f"state_{i}"] = {
            "control_num": len(specs),
            "finger_id": [int(s.finger) for s in specs],
            "joint_id": [s.joint_id for s in specs],
            "target_type": kinds[cmd.mode],
            "target_value": values,
            "duration_time": round(step.duration_s * 1000.0, 3),
        }
    return out
