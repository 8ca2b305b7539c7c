"""Hand variants as plain configuration: the 3-finger hand (default) and the 2-finger hand.

A :class:`HandConfig` is plain data (a dataclass that round-trips through a dict or JSON), so a test
or a user's file can describe a hand without code::

    HandConfig.variant("2f")
    HandConfig.from_dict({"variant": "3f", "plugged": [1, 3], "report_rate_hz": 30})
    HandConfig.from_json(Path("myhand.json").read_text())

Variants (seed ch. 3 and 4.3.1, hand-spec §1 and §6):

* **3f** — three finger modules in slots 1 (left), 2 (right), 3 (middle / thumb), the pico board
  with both palm rotation bases and the 4-sensor palm module; product type ``HAND_3F``.
* **2f** — two finger modules in slots 1 and 2 on the same electronics, both palm rotation bases
  kept, a knuckle module in place of the palm module (seed 4.3.1); product type ``HAND_2F``.

The 5-finger hand (two pico boards, 14 motors) is not modelled.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from protocol.host import ProductType
from protocol.host.limits import REPORT_RATE_MAX_HZ, REPORT_RATE_MIN_HZ

VARIANTS: dict[str, dict[str, Any]] = {
    "3f": {"product": "HAND_3F", "finger_slots": (1, 2, 3), "palm_module": "palm"},
    "2f": {"product": "HAND_2F", "finger_slots": (1, 2), "palm_module": "knuckle"},
}
"""Variant name → what differs between variants."""

WATCHDOG_BEHAVIOURS = ("hold", "stop")


class ConfigError(ValueError):
    """A hand configuration that cannot be built (the message names the field and the fix)."""


@dataclass(frozen=True)
class HandConfig:
    """Everything that describes one virtual hand.

    :param variant: ``"3f"`` or ``"2f"``.
    :param plugged: finger slots with a finger in them at power-up (default: every slot).
    :param report_rate_hz: state stream rate at power-up, 1…60 Hz.
    :param watchdog_timeout_s: host watchdog timeout at power-up (None: off until a host
        configures it).
    :param watchdog_behaviour: ``"hold"`` or ``"stop"``.
    :param can_bitrate: the internal CAN bus's bit rate (bit/s).
    :param supply_v: input voltage (24 V nominal).
    """

    variant: str = "3f"
    plugged: tuple[int, ...] | None = None
    report_rate_hz: int = REPORT_RATE_MAX_HZ
    watchdog_timeout_s: float | None = 1.0
    watchdog_behaviour: str = "hold"
    can_bitrate: int = 1_000_000
    supply_v: float = 24.0
    extra: dict[str, Any] = field(default_factory=dict)
    """Free-form settings passed on to the boards (ignored by the assembly itself)."""

    def __post_init__(self) -> None:
        variant = self.variant.lower()
        if variant not in VARIANTS:
            raise ConfigError(
                f"unknown hand variant {self.variant!r}; choose one of {sorted(VARIANTS)}"
            )
        object.__setattr__(self, "variant", variant)
        if self.plugged is not None:
            plugged = tuple(int(s) for s in self.plugged)
            bad = [s for s in plugged if s not in self.finger_slots]
            if bad:
                raise ConfigError(
                    f"plugged: slot(s) {bad} do not exist on the {variant} hand "
                    f"(finger slots {list(self.finger_slots)})"
                )
            object.__setattr__(self, "plugged", plugged)
        if not REPORT_RATE_MIN_HZ <= self.report_rate_hz <= REPORT_RATE_MAX_HZ:
            raise ConfigError(
                f"report_rate_hz: {self.report_rate_hz} is outside "
                f"{REPORT_RATE_MIN_HZ}…{REPORT_RATE_MAX_HZ} Hz (the hand never reports faster "
                "than 60 Hz)"
            )
        if self.watchdog_timeout_s is not None and not self.watchdog_timeout_s > 0:
            raise ConfigError("watchdog_timeout_s must be > 0 s, or None for off")
        if self.watchdog_behaviour not in WATCHDOG_BEHAVIOURS:
            raise ConfigError(f"watchdog_behaviour must be one of {WATCHDOG_BEHAVIOURS}")
        if self.can_bitrate <= 0:
            raise ConfigError("can_bitrate must be positive")

    # ---- derived ----

    @property
    def product(self) -> ProductType:
        """The product type the main board reports."""
        return ProductType[VARIANTS[self.variant]["product"]]

    @property
    def finger_slots(self) -> tuple[int, ...]:
        """The finger slots this variant has connectors for."""
        slots: tuple[int, ...] = VARIANTS[self.variant]["finger_slots"]
        return slots

    @property
    def palm_module(self) -> str:
        """``"palm"`` (4-sensor palm module) or ``"knuckle"`` (the 2F's knuckle module)."""
        module: str = VARIANTS[self.variant]["palm_module"]
        return module

    @property
    def plugged_slots(self) -> tuple[int, ...]:
        """Slots with a finger at power-up."""
        return self.finger_slots if self.plugged is None else self.plugged

    # ---- plain data ----

    @classmethod
    def variant_named(cls, name: str, **overrides: Any) -> HandConfig:
        """The named variant's defaults, with keyword overrides."""
        return cls(variant=name, **overrides)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HandConfig:
        """Build from a plain mapping (unknown keys are an error naming the known ones)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown hand config key(s) {unknown}; known: {sorted(known)}")
        kwargs = dict(data)
        if kwargs.get("plugged") is not None:
            kwargs["plugged"] = tuple(kwargs["plugged"])
        return cls(**kwargs)

    @classmethod
    def from_json(cls, text: str) -> HandConfig:
        """Build from a JSON object."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ConfigError(f"hand config is not valid JSON: {exc}") from exc
        if not isinstance(data, dict):
            raise ConfigError("hand config JSON must be an object")
        return cls.from_dict(data)

    def to_dict(self) -> dict[str, Any]:
        """The plain mapping (JSON-ready)."""
        out = asdict(self)
        if out["plugged"] is not None:
            out["plugged"] = list(out["plugged"])
        return out

    def to_json(self) -> str:
        """The JSON text."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def with_(self, **changes: Any) -> HandConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)


def as_config(config: HandConfig | str | dict[str, Any] | None) -> HandConfig:
    """Accept a config, a variant name or a mapping (None: the default 3F)."""
    if config is None:
        return HandConfig()
    if isinstance(config, HandConfig):
        return config
    if isinstance(config, str):
        return HandConfig(variant=config)
    if isinstance(config, dict):
        return HandConfig.from_dict(config)
    raise ConfigError(f"a hand config is a HandConfig, a variant name or a dict, not {config!r}")
