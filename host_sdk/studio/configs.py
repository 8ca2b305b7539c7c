"""The Config page's server side: a finger's configuration through the SDK's config API.

Read (``hand.config_read``), diff an edited set against what the finger holds and against the
factory defaults (``FingerConfig.diff``), write (``hand.config_write``, which checks every value
before anything is sent; ``save`` stores it in flash), and load a saved JSON file — checked by
``FingerConfig.load``, the SDK's own reader, so a file the CLI would refuse is refused here too.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from typing import Any

from host_sdk.hand import CONFIG_FILE_FORMAT, FingerConfig, Hand
from protocol import params as catalogue

__all__ = ["config_document", "diff_against", "param_table", "parse_config_document", "read"]


def param_table(names: list[str]) -> dict[str, dict[str, Any]]:
    """Unit, range, access, default and description of each named parameter."""
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        p = catalogue.param_by_name(name)
        out[name] = {
            "unit": p.unit,
            "min": p.minimum,
            "max": p.maximum,
            "default": p.default,
            "access": str(p.access),
            "description": p.description,
        }
    return out


def _diff_json(cfg: FingerConfig, against: Mapping[str, float] | None) -> list[dict[str, Any]]:
    return [
        {"name": d.name, "unit": d.unit, "was": d.factory, "value": d.value}
        for d in cfg.diff(against)
    ]


def read(hand: Hand, finger: str) -> dict[str, Any]:
    """A finger's configuration, its parameters' table, and its difference from the factory."""
    cfg = hand.config_read(finger)
    return {
        "finger": cfg.finger,
        "values": dict(cfg.values),
        "params": param_table(list(cfg.values)),
        "factory_diff": _diff_json(cfg, None),
    }


def parse_config_document(document: Any, finger: str = "") -> FingerConfig:
    """A saved configuration document checked by :meth:`FingerConfig.load` (the SDK's reader).

    :raises ValueError: not a configuration, an unknown or read-only parameter, a value out of
        range (the SDK's message).
    """
    if not isinstance(document, Mapping):
        raise ValueError("a configuration file is a JSON object with a 'values' object")
    fd, path = tempfile.mkstemp(suffix=".json", prefix="studio-config-")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(document, f)
        try:
            cfg = FingerConfig.load(path)
        except ValueError as exc:
            raise ValueError(str(exc).replace(path, "configuration")) from None
    finally:
        os.unlink(path)
    return FingerConfig(cfg.finger or finger, cfg.values)


def diff_against(hand: Hand, finger: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """What writing ``values`` would change on the finger: each differing parameter, held → new."""
    edited = parse_config_document({"values": dict(values)}, finger)
    held = hand.config_read(finger)
    return {"finger": held.finger, "changes": _diff_json(edited, held.values)}


def config_document(finger: str, values: Mapping[str, float]) -> dict[str, Any]:
    """The JSON document ``FingerConfig.save`` writes (for the page's Save button)."""
    cfg = parse_config_document({"values": dict(values)}, finger)
    return {"format": CONFIG_FILE_FORMAT, "finger": cfg.finger, "values": dict(cfg.values)}
