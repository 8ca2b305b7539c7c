"""Joints, fingers and tactile modules of the hand variants, by name.

The 3-finger hand has 8 actuated joints (hand-spec §1): two per finger (joint 0 at the knuckle base,
the vendor's "middle" joint; joint 1 further out, the vendor's "front" joint) and two palm rotation
bases that turn the left and right finger about their long axis (the vendor's "back" joints; the
middle finger's base is fixed). The 2-finger hand (hand-spec §6) keeps the left and right fingers
and both palm bases: 6 joints.

Names a joint accepts (case-insensitive for the short forms):

| vendor name | without suffix | alias | (finger id, joint id) |
| --- | --- | --- | --- |
| ``finger_left_back_joint`` | ``finger_left_back`` | ``LP`` | (0, 0) palm |
| ``finger_right_back_joint`` | ``finger_right_back`` | ``RP`` | (0, 1) palm |
| ``finger_left_middle_joint`` | ``finger_left_middle`` | ``L0`` | (1, 0) |
| ``finger_left_front_joint`` | ``finger_left_front`` | ``L1`` | (1, 1) |
| ``finger_right_middle_joint`` | ``finger_right_middle`` | ``R0`` | (2, 0) |
| ``finger_right_front_joint`` | ``finger_right_front`` | ``R1`` | (2, 1) |
| ``finger_middle_middle_joint`` | ``finger_middle_middle`` | ``M0`` | (3, 0) |
| ``finger_middle_front_joint`` | ``finger_middle_front`` | ``M1`` | (3, 1) |

Finger ids follow the vendor (palm 0, left 1, right 2, middle 3; vendor-and-peers §2.4). Which palm
joint id turns which finger is not given by the vendor: left = joint 0, right = joint 1 is an
**assumption** of this SDK (the emulator uses the same table).

Limits (hand-spec §1, §5; vendor-and-peers §2.5): every joint ±90°; current ≤ 700 mA on joint 0,
≤ 400 mA on joint 1; palm joints take position commands only (no current, velocity or force mode).

The canonical joint order (:attr:`HandLayout.joints`, the column order of ``pos.txt`` written by
:mod:`host_sdk.dataset`) is the vendor robot model's order (``dorahand_3f.csv``): left back, left
middle, left front, right back, right middle, right front, middle middle, middle front.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum

from protocol.host import limits

__all__ = [
    "FORCE_TARGET_MAX_MN",
    "JOINT_RANGE_DEG",
    "SPEED_MAX_DPS",
    "THREE_FINGER",
    "TWO_FINGER",
    "ControlMode",
    "Finger",
    "HandLayout",
    "JointSpec",
    "TactileModuleSpec",
    "layout_for",
]

JOINT_RANGE_DEG = limits.FINGER_ANGLE_LIMIT_DEG
"""Every joint of the 3F/2F hands moves within ±90° (hand-spec §1; the robot model's ±1.5708 rad).
The protocol allows palm targets up to 150° for the 5F's differential palm; this SDK's 3F/2F
tables keep the robot model's ±90° for the palm bases too."""

JOINT0_CURRENT_MAX_MA = float(limits.JOINT_CURRENT_LIMIT_MA[0])
"""Current cap of joint 0 (knuckle base), mA (vendor SDK, hand-spec §2)."""

JOINT1_CURRENT_MAX_MA = float(limits.JOINT_CURRENT_LIMIT_MA[1])
"""Current cap of joint 1 (outer joint), mA (vendor SDK, hand-spec §2)."""

SPEED_MAX_DPS = limits.VELOCITY_LIMIT_DPS
"""Largest speed setting and velocity target, °/s: the vendor manual's factory ``max_speed``
(vendor-and-peers §2.7). The joints themselves reach about 70 °/s (hand-spec §1); faster
settings simply do not limit the motion."""

FORCE_TARGET_MAX_MN = float(limits.FORCE_TARGET_MAX_MN)
"""Largest force-mode target, mN: the vendor demo refuses 3000 or more on the GUI's grams-force
axis, i.e. 29.4 N (protocol.host.limits). Note a knuckle module measures only up to 20 N
(hand-spec §3), so targets above that cannot settle on a single module."""


class Finger(IntEnum):
    """Component ids of the vendor SDK (vendor-and-peers §2.4: palm 0, LF 1, RF 2, MF 3)."""

    PALM = 0
    LEFT = 1
    RIGHT = 2
    MIDDLE = 3

    @property
    def label(self) -> str:
        """Lower-case name: ``palm``, ``left``, ``right``, ``middle``."""
        return self.name.lower()


class ControlMode(IntEnum):
    """Joint control modes, numbered as the vendor's vector command (0 position … 3 force)."""

    POSITION = 0
    CURRENT = 1
    VELOCITY = 2
    FORCE = 3

    @property
    def unit(self) -> str:
        """The unit of a target in this mode."""
        return {0: "°", 1: "mA", 2: "°/s", 3: "mN"}[int(self)]


_FINGER_MODES = frozenset(ControlMode)
_PALM_MODES = frozenset({ControlMode.POSITION})


@dataclass(frozen=True)
class JointSpec:
    """One actuated joint: its names, its address on the hand and its limits.

    ``min_deg``/``max_deg``: position range, °. ``max_current_ma``: the joint's current cap, mA
    (by joint index: 700 for joint 0, 400 for joint 1; it bounds current targets and the max
    current setting). ``modes``: the control modes it accepts (palm joints: position only).
    """

    name: str
    alias: str
    finger: Finger
    joint_id: int
    min_deg: float = -JOINT_RANGE_DEG
    max_deg: float = JOINT_RANGE_DEG
    max_current_ma: float = JOINT0_CURRENT_MAX_MA
    modes: frozenset[ControlMode] = field(default=_FINGER_MODES)

    @property
    def is_palm(self) -> bool:
        """True for the palm rotation bases."""
        return self.finger is Finger.PALM

    @property
    def address(self) -> tuple[int, int]:
        """(finger id, joint id) on the wire."""
        return (int(self.finger), self.joint_id)

    @property
    def moves_finger(self) -> Finger:
        """The finger this joint moves (a palm base turns the left or right finger)."""
        if self.is_palm:
            return Finger.LEFT if self.joint_id == 0 else Finger.RIGHT
        return self.finger

    def target_range(self, mode: ControlMode) -> tuple[float, float]:
        """The allowed (low, high) target in ``mode``, in the mode's unit.

        :raises ValueError: the joint does not support ``mode`` (palm joints: position only).
        """
        if mode not in self.modes:
            allowed = ", ".join(m.name.lower() for m in sorted(self.modes))
            raise ValueError(
                f"{self.name} does not take {mode.name.lower()} commands (allowed: {allowed})"
            )
        if mode is ControlMode.POSITION:
            return (self.min_deg, self.max_deg)
        if mode is ControlMode.CURRENT:
            return (-self.max_current_ma, self.max_current_ma)
        if mode is ControlMode.VELOCITY:
            return (-SPEED_MAX_DPS, SPEED_MAX_DPS)
        return (0.0, FORCE_TARGET_MAX_MN)

    def check_target(self, mode: ControlMode, value: float) -> float:
        """``value`` as a float if it lies in the joint's range for ``mode``.

        :raises ValueError: out of range, not a finite number, or a mode the joint lacks; the
            message names the joint, the value and the allowed range with its unit.
        """
        lo, hi = self.target_range(mode)
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: target {value!r} is not a number") from None
        if not (lo <= v <= hi):  # also catches NaN
            raise ValueError(
                f"{self.name}: {mode.name.lower()} target {v:g} {mode.unit} is out of range "
                f"[{lo:g}, {hi:g}] {mode.unit}"
            )
        return v

    def __str__(self) -> str:
        return self.name


def _finger_joints(finger: Finger) -> tuple[JointSpec, JointSpec]:
    side = finger.label
    letter = side[0].upper()
    return (
        JointSpec(
            f"finger_{side}_middle_joint",
            f"{letter}0",
            finger,
            0,
            max_current_ma=JOINT0_CURRENT_MAX_MA,
        ),
        JointSpec(
            f"finger_{side}_front_joint",
            f"{letter}1",
            finger,
            1,
            max_current_ma=JOINT1_CURRENT_MAX_MA,
        ),
    )


_LEFT_BACK = JointSpec("finger_left_back_joint", "LP", Finger.PALM, 0, modes=_PALM_MODES)
_RIGHT_BACK = JointSpec(
    "finger_right_back_joint",
    "RP",
    Finger.PALM,
    1,
    max_current_ma=JOINT1_CURRENT_MAX_MA,
    modes=_PALM_MODES,
)


@dataclass(frozen=True)
class TactileModuleSpec:
    """A tactile sensor module: a rigid plate over film sensors (hand-spec §3).

    ``columns``: the module's channel indices in the hand's tactile vector (the 16 columns of
    ``tactile.txt`` on the 3F hand). ``range_mn``: the module's force range (20 N knuckle, 40 N
    palm).
    """

    name: str
    finger: Finger
    columns: tuple[int, ...]
    range_mn: float

    @property
    def channels(self) -> int:
        """Number of film sensors under the plate (2 on a knuckle, 4 in the palm)."""
        return len(self.columns)


def _knuckle_modules(finger: Finger, first: int) -> tuple[TactileModuleSpec, TactileModuleSpec]:
    side = finger.label
    return (
        TactileModuleSpec(f"{side}_proximal", finger, (first, first + 1), 20_000.0),
        TactileModuleSpec(f"{side}_distal", finger, (first + 2, first + 3), 20_000.0),
    )


@dataclass(frozen=True)
class HandLayout:
    """The joints and tactile modules of one hand variant, with name lookup.

    Tactile column order (**assumption**; the seed does not give the Eagle Shoal order): per
    finger in id order, proximal module then distal module, two channels each; then the palm
    module's four channels (3F) or the replacing knuckle module's two (2F).
    """

    product: str
    fingers: tuple[Finger, ...]
    joints: tuple[JointSpec, ...]
    tactile_modules: tuple[TactileModuleSpec, ...]
    _lookup: dict[str, JointSpec] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lookup: dict[str, JointSpec] = {}
        for j in self.joints:
            for key in (j.name, j.name.removesuffix("_joint"), j.alias):
                lookup[key.lower()] = j
        object.__setattr__(self, "_lookup", lookup)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Vendor names in canonical order."""
        return tuple(j.name for j in self.joints)

    @property
    def tactile_channels(self) -> int:
        """Total number of film-sensor channels (16 on the 3F hand)."""
        return sum(m.channels for m in self.tactile_modules)

    def joint(self, name: str | JointSpec) -> JointSpec:
        """The joint called ``name`` (vendor name, vendor name without ``_joint``, or alias).

        :raises ValueError: no such joint on this hand; the message lists the accepted names.
        """
        if isinstance(name, JointSpec):
            if name in self.joints:
                return name
            name = name.name
        found = self._lookup.get(str(name).strip().lower())
        if found is None:
            known = ", ".join(f"{j.name} ({j.alias})" for j in self.joints)
            raise ValueError(f"unknown joint {name!r} on the {self.product} hand; known: {known}")
        return found

    def by_address(self, finger: int, joint_id: int) -> JointSpec:
        """The joint at (finger id, joint id).

        :raises ValueError: no such joint on this hand.
        """
        for j in self.joints:
            if j.address == (finger, joint_id):
                return j
        raise ValueError(f"no joint ({finger}, {joint_id}) on the {self.product} hand")

    def joints_of(self, finger: Finger) -> tuple[JointSpec, ...]:
        """The joints of one finger board (or of the palm)."""
        return tuple(j for j in self.joints if j.finger is finger)

    def check_targets(
        self, targets: Mapping[str, float] | Iterable[tuple[str, float]], mode: ControlMode
    ) -> dict[JointSpec, float]:
        """Resolve names and check every value against its joint's range in ``mode``.

        :raises ValueError: an unknown joint, a joint named twice, a mode the joint lacks, or a
            value out of range (nothing is partially accepted).
        """
        items = targets.items() if isinstance(targets, Mapping) else targets
        out: dict[JointSpec, float] = {}
        for name, value in items:
            spec = self.joint(name)
            if spec in out:
                raise ValueError(f"{spec.name} is given twice")
            out[spec] = spec.check_target(mode, value)
        if not out:
            raise ValueError("no joint targets given")
        return out


THREE_FINGER = HandLayout(
    product="3F",
    fingers=(Finger.PALM, Finger.LEFT, Finger.RIGHT, Finger.MIDDLE),
    joints=(
        _LEFT_BACK,
        *_finger_joints(Finger.LEFT),
        _RIGHT_BACK,
        *_finger_joints(Finger.RIGHT),
        *_finger_joints(Finger.MIDDLE),
    ),
    tactile_modules=(
        *_knuckle_modules(Finger.LEFT, 0),
        *_knuckle_modules(Finger.RIGHT, 4),
        *_knuckle_modules(Finger.MIDDLE, 8),
        TactileModuleSpec("palm", Finger.PALM, (12, 13, 14, 15), 40_000.0),
    ),
)
"""The 3-finger DoraHand: 8 joints, 7 tactile modules, 16 channels (hand-spec §1)."""

TWO_FINGER = HandLayout(
    product="2F",
    fingers=(Finger.PALM, Finger.LEFT, Finger.RIGHT),
    joints=(_LEFT_BACK, *_finger_joints(Finger.LEFT), _RIGHT_BACK, *_finger_joints(Finger.RIGHT)),
    tactile_modules=(
        *_knuckle_modules(Finger.LEFT, 0),
        *_knuckle_modules(Finger.RIGHT, 4),
        TactileModuleSpec("palm", Finger.PALM, (8, 9), 20_000.0),
    ),
)
"""The 2-finger variant: left and right fingers, both palm bases; a knuckle module in the palm
(hand-spec §6). Which two finger slots it uses is an **assumption** (left and right)."""

_LAYOUTS = {"3F": THREE_FINGER, "2F": TWO_FINGER}


def layout_for(product: str) -> HandLayout:
    """The layout of a product type (``"3F"`` or ``"2F"``).

    :raises ValueError: a product this SDK has no joint table for (the 5F hand, for now).
    """
    key = str(product).strip().upper()
    if key not in _LAYOUTS:
        raise ValueError(f"no joint table for product {product!r}; known: {', '.join(_LAYOUTS)}")
    return _LAYOUTS[key]
