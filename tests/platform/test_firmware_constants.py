"""Firmware reaches the world only through peripherals: its build constants are its own copies
of the hardware's figures, and they must equal the plant's."""

from __future__ import annotations

import ast
from pathlib import Path

import firmware_sim
from firmware_sim.firmware.main import node_image
from firmware_sim.firmware.pico import firmware as pico_firmware
from firmware_sim.plant import hall, tactile


def test_the_main_boards_knuckle_geometry_is_the_plants() -> None:
    plant = tuple(
        (g.strut_positions_m[0] * 1e3, g.strut_positions_m[1] * 1e3)
        for g in (tactile.PROXIMAL_MODULE, tactile.DISTAL_MODULE)
    )
    assert plant == node_image.MODULE_STRUTS_MM


def test_the_pico_encoder_resolution_is_the_plants() -> None:
    assert pico_firmware.COUNTS_PER_TURN == hall.COUNTS_PER_TURN
    assert pico_firmware.RAD_PER_COUNT == hall.RAD_PER_COUNT


def test_main_and_pico_firmware_import_nothing_from_the_plant() -> None:
    root = Path(firmware_sim.__file__).parent / "firmware"
    offenders = []
    for board in ("main", "pico"):
        for path in sorted((root / board).glob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                    "firmware_sim.plant"
                ):
                    offenders.append(f"{path.name}: from {node.module}")
    assert not offenders
