"""A finger board answering with more frames than its MCP2515 has TX buffers (three).

READ_RTKP makes the board answer with one PARAM_RESPONSE per runtime key parameter (17): the
firmware's software TX queue must feed them to the chip only as buffers free up, so every answer
arrives, in the order it was queued — also when bus errors (error frames, retransmissions, the
chip's MERR interrupt) happen in the middle of the burst. Loading a buffer whose TXREQ is still
set overwrites a pending frame (the MCP2515 model warns, the frame is lost): never allowed.
"""

from __future__ import annotations

import logging

import pytest

from protocol import can
from protocol import params as P
from protocol.can import ParamOp
from tests.finger.bench import BenchMaster, make_bench

NODE = 2
RTKP_IDS = [p.id for p in P.RUNTIME_KEY_PARAMETERS]


def _rtkp_answers(master: BenchMaster, since: float) -> list[int]:
    return [
        int(r.frame.signals["param_id"])
        for r in master.of("PARAM_RESPONSE", since)
        if r.frame.signals["op"] == ParamOp.READ_RTKP
    ]


@pytest.mark.parametrize("corrupted", [0, 1, 3])
def test_a_burst_larger_than_the_tx_buffers_arrives_complete_and_in_order(
    corrupted: int, caplog: pytest.LogCaptureFixture
) -> None:
    assert len(RTKP_IDS) > 3  # more answers than TX buffers
    clock, board, master = make_bench(slot=NODE)
    board.power_on()
    master.start_sync(100.0)
    clock.advance(0.05)
    caplog.set_level(logging.WARNING, logger="firmware_sim.peripherals.mcp2515")
    for trial in range(3):
        if corrupted:
            # CRC errors on some of the board's answers: error frames and retransmissions while
            # its other TX buffers are still pending
            master.medium.faults.corrupt(
                can.message_id("PARAM_RESPONSE", NODE), sender=board.name, count=corrupted
            )
        t0 = clock.now
        master.param(NODE, ParamOp.READ_RTKP)
        clock.advance(0.1)
        assert _rtkp_answers(master, t0) == RTKP_IDS, f"trial {trial}"
    assert not [r for r in caplog.records if "TXREQ" in r.getMessage()]
    firmware = board.firmware
    assert firmware is not None and firmware.driver is not None
    stats = firmware.driver.stats
    assert firmware.counters.tx_dropped == 0
    assert stats.tx_done <= stats.tx_queued  # no transmission booked twice
