"""Joint commands as plain values: a control mode and a target per joint, checked on creation.

A :class:`JointCommand` is what :meth:`host_sdk.hand.Hand.send` sends, what a
:class:`~host_sdk.control_loop.ControlLoop` function returns, and what the vendor's flat vector
and strategy files turn into (:mod:`host_sdk.vendor`). Joints left out do not move ("no motion",
the vendor's 9999).

Units: position °, current mA, velocity °/s, force mN (hand-spec §5; grams-force only at the
vendor-file edge).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

from host_sdk.joints import THREE_FINGER, ControlMode, HandLayout

__all__ = ["JointCommand", "parse_mode"]


@dataclass(frozen=True)
class JointCommand:
    """A target per joint in one control mode.

    ``targets`` maps vendor joint names (canonical, whatever name was given) to values in the
    mode's unit; it is read-only. Build one with :meth:`create`, which checks every name and value.
    """

    mode: ControlMode
    targets: Mapping[str, float]

    @classmethod
    def create(
        cls,
        mode: ControlMode | int | str,
        targets: Mapping[str, float] | Iterable[tuple[str, float]],
        layout: HandLayout = THREE_FINGER,
    ) -> JointCommand:
        """A checked command: names resolved (aliases allowed), values range-checked.

        ``mode``: a :class:`ControlMode`, its number (0 position, 1 current, 2 velocity,
        3 force) or its name.

        :raises ValueError: unknown mode or joint, a joint the mode does not apply to (palm
            joints take position only), or a value out of range; the message gives the range.
        """
        m = parse_mode(mode)
        checked = layout.check_targets(targets, m)
        ordered = {j.name: checked[j] for j in layout.joints if j in checked}
        return cls(m, MappingProxyType(ordered))

    def __str__(self) -> str:
        body = ", ".join(f"{k}={v:g}" for k, v in self.targets.items())
        return f"{self.mode.name.lower()}({body}) [{self.mode.unit}]"


def parse_mode(mode: ControlMode | int | str) -> ControlMode:
    """A :class:`ControlMode` from itself, its number or its (case-insensitive) name.

    ``"speed"`` is accepted for velocity (the vendor's strategy files call it so).

    :raises ValueError: anything else; the message lists the modes.
    """
    if isinstance(mode, ControlMode):
        return mode
    if isinstance(mode, str):
        key = mode.strip().upper()
        if key == "SPEED":
            return ControlMode.VELOCITY
        if key in ControlMode.__members__:
            return ControlMode[key]
        if key.isdigit():
            mode = int(key)
    if isinstance(mode, int) and not isinstance(mode, bool):
        try:
            return ControlMode(mode)
        except ValueError:
            pass
    known = ", ".join(f"{m.value} {m.name.lower()}" for m in ControlMode)
    raise ValueError(f"unknown control mode {mode!r}; known: {known}")
