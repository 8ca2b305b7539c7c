"""The bus-load budget of the internal CAN bus, from frame bit lengths with worst-case stuffing.

A classic (11-bit id) data frame with ``n`` data bytes is 47 + 8n bits including the 3-bit
interframe space; bit stuffing covers the 34 + 8n bits from SOF to the end of the CRC and adds at
most ⌊(34 + 8n − 1) / 4⌋ bits, so the worst case is 55 + 10n bits (mcp2515-and-can.md §7.1,
can-utils ``canframelen.h``). Bus load = Σ frames/s × bits / bit rate.

The periodic traffic of an ``n``-finger hand (:func:`traffic`): per telemetry period one SYNC
from the main board and, per finger, one TELEMETRY_POS, TELEMETRY_CUR and TACTILE; at fixed rates
per finger a COMMAND at the host rate (60 Hz, seed 3.3.3: the host link runs at 60 Hz, so the main
board forwards at most that), STATUS, TEMPERATURE and HEARTBEAT at their parameter defaults.
Event traffic (FAULT, LIMITS, PARAM_*, STOP) and error frames are not periodic: the 50 % ceiling
is what leaves room for them and for retransmissions.
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.can.catalogue import MESSAGES, MessageDef
from protocol.params import factory_defaults

__all__ = [
    "BITRATES",
    "DEFAULT_BITRATE",
    "DEFAULT_FINGERS",
    "HOST_COMMAND_RATE_HZ",
    "LOAD_CEILING",
    "TrafficItem",
    "bus_load",
    "frame_bits",
    "max_telemetry_rate",
    "traffic",
]

DEFAULT_BITRATE = 1_000_000
"""Internal bus bit rate, bit/s. Assumption: the seed gives none; the MCP2515 and the VP231 both
run 1 Mbit/s, and 250 kbit/s (the vendor's host-side ``can_baud``) cannot carry 100 Hz telemetry
of three fingers under 50 % (see :func:`max_telemetry_rate`)."""

BITRATES = (250_000, 1_000_000)
"""The bit rates the budget is stated for."""

DEFAULT_FINGERS = 3
LOAD_CEILING = 0.5
"""Highest planned bus load: the rest is for event traffic and error recovery."""

HOST_COMMAND_RATE_HZ = 60.0
"""COMMAND frames per finger per second at most (the host link's 60 Hz, hand-spec §5)."""

_DEFAULTS = factory_defaults()
DEFAULT_TELEMETRY_RATE_HZ = float(_DEFAULTS["comm.telemetry_rate_hz"])


def frame_bits(dlc: int, *, worst_case: bool = True, extended: bool = False) -> int:
    """Bits a data frame with ``dlc`` bytes occupies on the bus, interframe space included."""
    if not 0 <= dlc <= 8:
        raise ValueError(f"a classic CAN frame carries 0…8 data bytes, not {dlc}")
    if extended:
        return 80 + 10 * dlc if worst_case else 67 + 8 * dlc
    return 55 + 10 * dlc if worst_case else 47 + 8 * dlc


@dataclass(frozen=True)
class TrafficItem:
    """``count`` senders of ``message``, each at ``rate_hz`` (or at the telemetry rate)."""

    message: MessageDef
    count: int
    rate_hz: float | None
    """Frames per second per sender; None = once per telemetry period."""

    def frames_per_s(self, telemetry_rate_hz: float) -> float:
        """Frames per second of all senders together."""
        rate = telemetry_rate_hz if self.rate_hz is None else self.rate_hz
        return self.count * rate


def traffic(fingers: int = DEFAULT_FINGERS) -> tuple[TrafficItem, ...]:
    """The periodic traffic of a hand with ``fingers`` finger boards (see the module docstring)."""
    by_name = {m.name: m for m in MESSAGES}
    heartbeat_hz = 1000.0 / float(_DEFAULTS["comm.heartbeat_period_ms"])
    return (
        TrafficItem(by_name["SYNC"], 1, None),
        TrafficItem(by_name["TELEMETRY_POS"], fingers, None),
        TrafficItem(by_name["TELEMETRY_CUR"], fingers, None),
        TrafficItem(by_name["TACTILE"], fingers, None),
        TrafficItem(by_name["COMMAND"], fingers, HOST_COMMAND_RATE_HZ),
        TrafficItem(by_name["STATUS"], fingers, float(_DEFAULTS["comm.status_rate_hz"])),
        TrafficItem(by_name["TEMPERATURE"], fingers, float(_DEFAULTS["comm.temperature_rate_hz"])),
        TrafficItem(by_name["HEARTBEAT"], fingers + 1, heartbeat_hz),
    )


def _bits_per_s(items: tuple[TrafficItem, ...], telemetry_rate_hz: float) -> float:
    return sum(i.frames_per_s(telemetry_rate_hz) * frame_bits(i.message.dlc) for i in items)


def bus_load(
    telemetry_rate_hz: float = DEFAULT_TELEMETRY_RATE_HZ,
    bitrate: int = DEFAULT_BITRATE,
    fingers: int = DEFAULT_FINGERS,
) -> float:
    """Worst-case bus load (0…1, may exceed 1) of the periodic traffic."""
    return _bits_per_s(traffic(fingers), telemetry_rate_hz) / bitrate


def max_telemetry_rate(
    bitrate: int = DEFAULT_BITRATE,
    fingers: int = DEFAULT_FINGERS,
    ceiling: float = LOAD_CEILING,
) -> float:
    """The highest telemetry rate (Hz) that keeps the worst-case load at or under ``ceiling``."""
    items = traffic(fingers)
    fixed = _bits_per_s(items, 0.0)
    per_period = _bits_per_s(items, 1.0) - fixed
    return max(0.0, (ceiling * bitrate - fixed) / per_period)
