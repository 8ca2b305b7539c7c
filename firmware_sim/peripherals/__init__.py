"""Chip models with the interface real firmware sees (registers behind a bus, pins)."""

from firmware_sim.peripherals.mcp2515 import Mcp2515

__all__ = ["Mcp2515"]
