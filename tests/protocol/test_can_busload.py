"""The bus-load budget: frame lengths from the CAN spec, and the rates the docs promise."""

import pytest

from protocol.can import busload
from protocol.can.busload import bus_load, frame_bits, max_telemetry_rate


def test_frame_bits_match_the_can_spec_table() -> None:
    # mcp2515-and-can.md §7.2: SFF n=0 47/55, n=8 111/135; EFF n=8 131/160
    assert [frame_bits(n, worst_case=False) for n in (0, 8)] == [47, 111]
    assert [frame_bits(n) for n in (0, 4, 8)] == [55, 95, 135]
    assert (
        frame_bits(8, extended=True) == 160
        and frame_bits(8, extended=True, worst_case=False) == 131
    )
    with pytest.raises(ValueError, match="0…8"):
        frame_bits(9)


def test_three_finger_budget_at_the_default_rate() -> None:
    assert busload.DEFAULT_TELEMETRY_RATE_HZ == 100
    # per period: SYNC (6 bytes) 115 + 9 telemetry frames × 135 = 1330 bits;
    # fixed: COMMAND 3×60×115 + STATUS 3×20×125 + TEMPERATURE 3×5×135 + HEARTBEAT 4×1×135 = 30765
    assert bus_load(100, 1_000_000) == pytest.approx((100 * 1330 + 30765) / 1e6)
    assert bus_load(100, 1_000_000) < 0.5
    assert bus_load(100, 250_000) > 0.5


def test_highest_telemetry_rate_under_half_load() -> None:
    r250, r1m = max_telemetry_rate(250_000), max_telemetry_rate(1_000_000)
    assert r250 == pytest.approx((125_000 - 30765) / 1330)
    assert r1m == pytest.approx((500_000 - 30765) / 1330)
    assert bus_load(r1m, 1_000_000) == pytest.approx(0.5)
    assert r250 >= 60, "250 kbit/s must still carry the host's 60 Hz"
    assert max_telemetry_rate(1_000_000, fingers=5) < r1m


def test_doc_states_the_budget() -> None:
    from protocol.can.doc import markdown_section

    text = markdown_section()
    assert f"{max_telemetry_rate(250_000):.1f} Hz" in text
    assert f"{max_telemetry_rate(1_000_000):.1f} Hz" in text
