"""Behaviour the MCP2515 data sheet leaves open, made explicit and switchable.

Every field is a choice the model makes where mcp2515-and-can.md marks a fact **[UNVERIFIED]** (or
where revisions of the data sheet disagree). Change one once real silicon has been observed; tests
that depend on a choice name it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mcp2515Assumptions:
    """Modelling choices for undocumented MCP2515 behaviour (reference §11)."""

    canctrl_reset: int = 0x87
    """CANCTRL after reset: 0x87 per DS rev J (older revisions note REQOP = 111 → 0xE7)."""
    buffer_reset_fill: int = 0x00
    """Content of TX/RX buffers and filters after reset (the data sheet says "unknown")."""
    missing_data_bytes_match: bool = True
    """Data-byte filtering (RXM = 00) of a standard frame with fewer than two data bytes, or a
    remote frame: the absent bytes count as matching."""
    abat_is_level_sensitive: bool = True
    """While CANCTRL.ABAT = 1 a newly requested buffer is aborted at once (ABTF set), so
    firmware must clear ABAT to transmit again."""
    one_shot_failure_sets_abtf: bool = True
    """A failed one-shot attempt clears TXREQ and sets ABTF, without TXnIF."""
    errif_on_leaving_state: bool = True
    """ERRIF is raised when any EFLG error-state bit (5:0) changes — also on leaving a state
    (the data sheet says "error state has changed")."""
    wake_requires_wakie: bool = True
    """Bus activity wakes a sleeping chip only when CANINTE.WAKIE is set."""
    filhit_when_accept_all: int = 0
    """FILHIT reported for a frame accepted with RXM = 11 (filters off): RXF0 for RXB0,
    and ``2 + value`` (RXF2) for RXB1."""
