"""The Microchip MCP2515 CAN controller model: registers behind SPI, INT pin, CAN side."""

from firmware_sim.peripherals.mcp2515.assumptions import Mcp2515Assumptions
from firmware_sim.peripherals.mcp2515.bit_timing import Mcp2515BitTiming
from firmware_sim.peripherals.mcp2515.chip import FRAME_LOG_LEVEL, Mcp2515
from firmware_sim.peripherals.mcp2515.registers import (
    REGISTERS,
    CanCtrl,
    Eflg,
    Instruction,
    Int,
    Mode,
    Reg,
    RegisterSpec,
    RxCtrl,
    TxCtrl,
)

__all__ = [
    "FRAME_LOG_LEVEL",
    "REGISTERS",
    "CanCtrl",
    "Eflg",
    "Instruction",
    "Int",
    "Mcp2515",
    "Mcp2515Assumptions",
    "Mcp2515BitTiming",
    "Mode",
    "Reg",
    "RegisterSpec",
    "RxCtrl",
    "TxCtrl",
]
