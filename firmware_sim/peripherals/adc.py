"""The finger board's 10-bit SAR ADC with its input multiplexer (spec §4: 10-bit, 1 kHz).

Like the STM32-class ADCs such boards use: a channel is selected on the multiplexer and converted to
a code ``round(V / V_ref · (2^bits − 1))``, clipped to 0…2^bits − 1; a *scan* converts a regular
sequence of channels in one go (what the firmware triggers from its sampling interrupt, with DMA
collecting the codes). Inputs are analog sources, callables returning volts, connected per channel
by the board assembly. The converter is ideal apart from quantisation (±½ LSB); the noise belongs to
the sensors and front ends that drive it.

A conversion while the board is unpowered raises :class:`PeripheralUnpowered`; a channel with
nothing connected reads a floating input as 0 and logs a warning once (as Renode warns on every
access to something not modelled).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence

from mypy_extensions import mypyc_attr

log = logging.getLogger(__name__)

AnalogSource = Callable[[], float]


@mypyc_attr(native_class=False)
class PeripheralUnpowered(RuntimeError):
    """A peripheral was used while its board has no supply."""


class Adc:
    """A ``bits``-bit ADC with ``channel_count`` multiplexed inputs and reference ``vref_v``."""

    def __init__(self, *, bits: int = 10, vref_v: float = 3.3, channel_count: int = 16) -> None:
        if not 6 <= bits <= 16:
            raise ValueError(f"ADC resolution must be 6…16 bits, got {bits}")
        self.bits = bits
        self.vref_v = vref_v
        self.full_scale = (1 << bits) - 1
        self._scale = self.full_scale / vref_v
        self._sources: list[AnalogSource | None] = [None] * channel_count
        self._warned: set[int] = set()
        self._plans: dict[tuple[int, ...], tuple[AnalogSource, ...]] = {}
        self.powered = False
        self.conversions = 0

    @property
    def channel_count(self) -> int:
        """Number of multiplexer inputs."""
        return len(self._sources)

    def connect(self, channel: int, source: AnalogSource) -> None:
        """Wire an analog source (volts) to input ``channel``."""
        self._check(channel)
        self._sources[channel] = source
        self._plans.clear()

    def volts_per_code(self) -> float:
        """One LSB in volts."""
        return self.vref_v / self.full_scale

    def _check(self, channel: int) -> None:
        if not 0 <= channel < len(self._sources):
            raise ValueError(f"ADC channel {channel} does not exist (0…{len(self._sources) - 1})")

    def convert(self, channel: int) -> int:
        """One conversion of ``channel``: the code 0…2^bits − 1."""
        if not self.powered:
            raise PeripheralUnpowered("ADC conversion started while the board is unpowered")
        src = self._sources[channel] if 0 <= channel < len(self._sources) else None
        if src is None:
            self._check(channel)
            if channel not in self._warned:
                self._warned.add(channel)
                log.warning("ADC channel %d has nothing connected; reads 0", channel)
            return 0
        self.conversions += 1
        code = round(src() * self._scale)
        if code < 0:
            return 0
        return self.full_scale if code > self.full_scale else code

    def scan(self, sequence: Sequence[int]) -> list[int]:
        """Convert a regular sequence of channels in order (one scan, as DMA would collect it)."""
        if not self.powered:
            raise PeripheralUnpowered("ADC scan started while the board is unpowered")
        # The sources of a sequence are looked up once and kept (a board scans the same one or
        # two sequences every millisecond); :meth:`connect` forgets them.
        key = tuple(sequence)
        plan = self._plans.get(key)
        if plan is None:
            sources = self._sources
            if any(not 0 <= ch < len(sources) or sources[ch] is None for ch in key):
                return [self.convert(ch) for ch in key]
            plan = tuple(sources[ch] for ch in key)  # type: ignore[misc]
            self._plans[key] = plan
        scale, full = self._scale, self.full_scale
        out = []
        for src in plan:
            code = int(src() * scale + 0.5)
            out.append(0 if code < 0 else (full if code > full else code))
        self.conversions += len(plan)
        return out
