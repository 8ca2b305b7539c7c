"""Fuzz the host link through the real servers (TCP and the pty of the emulated USB device).

A bounded, seeded stream of mutated frames (:mod:`hil_tests.fuzz`) goes to the emulator's server;
each input is followed by a probe that must be answered. Afterwards

* the emulator's error counters for that connection (its session's frame decoder) equal those of
  a reference decoder fed exactly the bytes sent: every bad CRC, truncated frame, oversized
  header, foreign version and unknown type was seen and counted, nothing more;
* every Reject the hand counted reached the host;
* a normal SDK session on the same transport still works.

The number of inputs tried is in the summary (``fuzz inputs``).
"""

from __future__ import annotations

import pytest

from hil_tests.fuzz import fuzz_link
from host_sdk.conformance.link import RawLink
from host_sdk.hand import Hand
from protocol.host import messages as m

INPUTS = 4000
"""Inputs per transport (bounded: a few seconds each on the emulator)."""

TIME_BUDGET_S = 15.0
SEEDS = {"tcp": 1, "pty": 2}
COUNTERS = ("frames_ok", "crc_errors", "truncated", "too_large", "bad_version", "unknown_type")


def _session_of(emulated_hand, name: str):
    for s in emulated_hand.sessions():
        if s.client_name == name and not s.closed:
            return s
    raise AssertionError(f"no session named {name!r} on the emulator")


@pytest.mark.parametrize("transport", ["tcp", "pty"])
def test_fuzz_host_link(emulated_hand, sim, transport, hil_metric) -> None:
    url = emulated_hand.url if transport == "tcp" else emulated_hand.serial_url
    if url is None:
        pytest.skip("the emulator serves no pty")
    name = f"hil-fuzz-{transport}"
    with RawLink.open(url, name=name) as link:
        assert isinstance(link.hello(), m.Welcome)
        session = _session_of(emulated_hand, name)
        before = emulated_hand.call(lambda: dict(session.decoder.counters.as_dict()))
        rejects_before = emulated_hand.call(lambda: session.rejects_sent)
        received_before = link.received["Reject"]
        result = fuzz_link(link, seed=SEEDS[transport], inputs=INPUTS, time_budget_s=TIME_BUDGET_S)
        after = emulated_hand.call(lambda: dict(session.decoder.counters.as_dict()))
        rejects_sent = emulated_hand.call(lambda: session.rejects_sent) - rejects_before
        assert link.lost is None, f"the link broke during the fuzz: {link.lost}"
    hil_metric(f"fuzz inputs ({transport})", result.inputs)
    hil_metric(f"fuzz bytes ({transport})", result.bytes_sent, "B")
    hil_metric(f"rejects ({transport})", rejects_sent)
    hil_metric(f"probes swallowed by a cut frame ({transport})", result.probes_lost_by_decoder)
    print(f"fuzz {transport}: {result.summary()}")
    assert result.inputs >= 200, f"only {result.inputs} inputs in {TIME_BUDGET_S:g} s"
    assert result.probes_unanswered == 0
    device = {k: after[k] - before[k] for k in COUNTERS}
    reference = {k: getattr(result.reference, k) for k in COUNTERS}
    assert device == reference, f"emulator counted {device}, the reference decoder {reference}"
    assert link.received["Reject"] - received_before == rejects_sent
    with Hand.connect(url, client_name=f"after-fuzz-{transport}", control="take_over") as hand:
        assert 1 <= hand.report_rate() <= 60  # a fuzzed SetReportRate may have changed it
        hand.set_report_rate(60)
        assert hand.versions().main
        hand.state()
        # The fuzz's valid ConfigWrites with commit legitimately change a finger's stored
        # configuration (a position slope of 1.25 once, which then reads joint 0 off its drive
        # and latches OVERLOAD_J0): restore every finger's factory image, as a user would with
        # `dorahand config reset`, so the tests after this one start from the factory state.
        for finger in hand.fingers_present:
            if finger != "palm":  # the palm board keeps no finger configuration
                hand.config_reset(finger)
        hand.reset()
