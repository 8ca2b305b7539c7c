"""The virtual hardware: peripheral models, plant physics, board firmware, hand assembly.

The names most scripts need are importable from here (lazily, so importing a submodule such as
:mod:`firmware_sim.runtime` stays cheap)::

    from firmware_sim import VirtualHand, HandConfig

| name | from |
| --- | --- |
| ``VirtualHand`` | :mod:`firmware_sim.assembly.hand` — a whole hand, virtual or real time |
| ``HandConfig`` | :mod:`firmware_sim.assembly.variants` — 3F / 2F variants as plain config |
| ``FaultInjector`` | :mod:`firmware_sim.faults` — ``VirtualHand.faults`` |
| ``PtyServer``, ``TcpServer`` | :mod:`firmware_sim.hostlink` — the host-link servers |

The modules also run compiled by mypyc where ``make setup`` built them (:mod:`dorahand_native`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from dorahand_native import install_guard

install_guard()  # before any submodule: a stale compiled build must not load (dorahand_native)

if TYPE_CHECKING:
    from firmware_sim.assembly.hand import VirtualHand
    from firmware_sim.assembly.variants import HandConfig
    from firmware_sim.faults import FaultInjector
    from firmware_sim.hostlink import PtyServer, TcpServer

_EXPORTS = {
    "VirtualHand": "firmware_sim.assembly.hand",
    "HandConfig": "firmware_sim.assembly.variants",
    "FaultInjector": "firmware_sim.faults",
    "PtyServer": "firmware_sim.hostlink",
    "TcpServer": "firmware_sim.hostlink",
}

__all__ = ["FaultInjector", "HandConfig", "PtyServer", "TcpServer", "VirtualHand"]


def __getattr__(name: str) -> object:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'firmware_sim' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
