"""The bit time the MCP2515 derives from CNF1–CNF3 and its oscillator (DS §5, reference §4.1).

* TQ = 2 · (BRP + 1) / Fosc, BRP = CNF1[5:0];
* a bit = SyncSeg (1 TQ) + PropSeg (PRSEG + 1) + PS1 (PHSEG1 + 1) + PS2, where PS2 = PHSEG2 + 1 when
  CNF2.BTLMODE = 1, else max(PS1, IPT = 2 TQ);
* sample point = (1 + PropSeg + PS1) / N_TQ; SJW = CNF1[7:6] + 1.

Data-sheet rules (DS §5.2.5/5.3): PropSeg + PS1 ≥ PS2, PS2 > SJW, PS2 ≥ 2 TQ; and 5…25 TQ per bit
(Linux ``mcp251x`` limits). A setting that breaks them still gives a bit time — the chip runs, out
of spec — and :meth:`Mcp2515BitTiming.violations` names what is wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

CNF1_SJW_SHIFT = 6
CNF1_BRP_MASK = 0x3F
CNF2_BTLMODE = 0x80
CNF2_SAM = 0x40
CNF3_PHSEG2_MASK = 0x07
IPT_TQ = 2
"""Information processing time, in TQ (DS §5.2)."""


@dataclass(frozen=True)
class Mcp2515BitTiming:
    """Bit timing decoded from CNF1–CNF3 for an oscillator of ``oscillator_hz``."""

    oscillator_hz: int
    brp: int
    """BRP register value (0–63); the prescaler is 2 · (brp + 1)."""
    sjw: int
    """Synchronisation jump width in TQ (1–4)."""
    prop_seg: int
    phase_seg1: int
    phase_seg2: int
    triple_sample: bool

    @classmethod
    def from_registers(
        cls, cnf1: int, cnf2: int, cnf3: int, oscillator_hz: int
    ) -> Mcp2515BitTiming:
        """Decode CNF1–CNF3."""
        prop = (cnf2 & 0x07) + 1
        ps1 = ((cnf2 >> 3) & 0x07) + 1
        ps2 = (cnf3 & CNF3_PHSEG2_MASK) + 1 if cnf2 & CNF2_BTLMODE else max(ps1, IPT_TQ)
        return cls(
            oscillator_hz=oscillator_hz,
            brp=cnf1 & CNF1_BRP_MASK,
            sjw=(cnf1 >> CNF1_SJW_SHIFT) + 1,
            prop_seg=prop,
            phase_seg1=ps1,
            phase_seg2=ps2,
            triple_sample=bool(cnf2 & CNF2_SAM),
        )

    @property
    def tq_per_bit(self) -> int:
        """Time quanta per bit: 1 + PropSeg + PS1 + PS2."""
        return 1 + self.prop_seg + self.phase_seg1 + self.phase_seg2

    @property
    def tq_s(self) -> float:
        """One time quantum in seconds: 2 · (BRP + 1) / Fosc."""
        return 2 * (self.brp + 1) / self.oscillator_hz

    @property
    def bit_time_s(self) -> float:
        """Nominal bit time in seconds."""
        return self.tq_per_bit * self.tq_s

    @property
    def bit_time_ns(self) -> int:
        """Nominal bit time in integer nanoseconds (rounded)."""
        return round(2e9 * (self.brp + 1) * self.tq_per_bit / self.oscillator_hz)

    @property
    def bitrate(self) -> float:
        """Bit rate in bit/s: Fosc / (2 · (BRP + 1) · N_TQ)."""
        return self.oscillator_hz / (2 * (self.brp + 1) * self.tq_per_bit)

    @property
    def sample_point(self) -> float:
        """Sample point as a fraction of the bit: (1 + PropSeg + PS1) / N_TQ."""
        return (1 + self.prop_seg + self.phase_seg1) / self.tq_per_bit

    def violations(self) -> list[str]:
        """The data-sheet rules this setting breaks (empty when it is within spec)."""
        out = []
        if self.phase_seg2 < IPT_TQ:
            out.append(f"PS2 = {self.phase_seg2} TQ is below the 2 TQ information processing time")
        if self.prop_seg + self.phase_seg1 < self.phase_seg2:
            out.append(
                f"PropSeg + PS1 = {self.prop_seg + self.phase_seg1} TQ is shorter than "
                f"PS2 = {self.phase_seg2} TQ"
            )
        if self.phase_seg2 <= self.sjw:
            out.append(f"PS2 = {self.phase_seg2} TQ must exceed SJW = {self.sjw} TQ")
        if not 5 <= self.tq_per_bit <= 25:
            out.append(f"{self.tq_per_bit} TQ per bit is outside 5..25")
        return out
