"""Figures of the emulated platform: ``can_bus_frames_per_s`` and ``realtime_tick_lateness_p99_ms``.

``can_bus_frames_per_s`` — frames per wall-clock second through the modelled medium
(:class:`~firmware_sim.bus.CanMedium`, 1 Mbit/s, exact stuffing) between four boards, each an
MCP2515 model with its driver and INT wired to the driver's service routine, in virtual time. The
boards take turns: frame *k* (8 data bytes that change every frame) leaves board *k* mod 4 through
LOAD TX BUFFER + RTS and is addressed to board *k* + 1, whose acceptance filter takes it and whose
ISR reads it with READ RX BUFFER; the two other chips drop it in their filters, as finger boards
drop frames for other nodes. Baseline, same run: python-can's bare ``virtual`` bus carrying the same
frames between four bus objects with the same filters (one ``send``, three ``recv``; python-can
filters in software) — no timing, arbitration, registers or SPI. Aim: at least 20 000 frames/s, so
that a saturated 1 Mbit/s bus (about 8 000 frames/s) runs faster than real time. Extras:
``broadcast_*`` — every frame read by all three other boards, against python-can delivering it to
three receivers; ``saturated_*`` — all four boards keep their TX buffers full (arbitration on every
frame) and the real-time factor that gives; ``per_cpu_s`` — the main value per CPU second of this
process (the machine is shared: when other work competes for the cores, wall-clock figures drop
while this one does not); SPI transactions per frame.

``realtime_tick_lateness_p99_ms`` — p99 of how late a 1 kHz task's ticks start on the
:class:`~firmware_sim.runtime.RealTimeClock` (absolute deadlines, sleep then spin the last
0.2 ms). Baseline, same run: a plain loop paced with ``time.sleep`` to absolute deadlines, the way a
hand-written sim loop would be. Aim: under 0.5 ms. Extras: p50, max and missed ticks of both.
"""

from __future__ import annotations

import itertools
import time
from typing import TYPE_CHECKING

from tools.benchkit import Measurement, figure

if TYPE_CHECKING:
    from collections.abc import Callable

    from firmware_sim.bus import CanFrame, CanMedium
    from firmware_sim.firmware.drivers import Mcp2515Driver
    from firmware_sim.peripherals import Mcp2515
    from firmware_sim.runtime import VirtualClock

CAN_FRAMES = 16_000
CAN_BITRATE = 1_000_000
LATENCY_RUN_S = 2.5


def _int_pin(chip: Mcp2515) -> Callable[[], bool]:
    return lambda: chip.int_asserted


def _isr(driver: Mcp2515Driver) -> Callable[[bool], None]:
    def on_int(asserted: bool) -> None:
        if asserted:
            driver.service()

    return on_int


def _boards(
    clock: VirtualClock, medium: CanMedium, *, addressed: bool, n: int = 4
) -> list[Mcp2515Driver]:
    """Four boards on ``medium``; with ``addressed`` each accepts only its own id (hardware
    filter RXF0 = 0x100 + i, mask 0x7FF), as finger boards accept only their node's frames."""
    from firmware_sim.firmware.drivers import AcceptanceFilter, AcceptanceMask, Mcp2515Driver
    from firmware_sim.peripherals import Mcp2515

    drivers = []
    for i in range(n):
        chip = Mcp2515(clock, name=f"board{i}")
        driver = Mcp2515Driver(chip, int_pin=_int_pin(chip), name=f"board{i}")
        chip.on_int(_isr(driver))
        if addressed:
            driver.configure(
                CAN_BITRATE,
                filters=[AcceptanceFilter.standard(0x100 + i)],
                masks=[AcceptanceMask.standard(0x7FF)],
            )
        else:
            driver.configure(CAN_BITRATE)
        medium.attach(chip)
        drivers.append(driver)
    return drivers


def _frames(addressed: bool) -> list[CanFrame]:
    """Frame k from board k mod 4: to board k+1 (addressed) or to everyone (broadcast)."""
    from firmware_sim.bus import CanFrame

    offset = 1 if addressed else 0
    return [
        CanFrame(0x100 + ((k + offset) & 3), k.to_bytes(8, "little")) for k in range(CAN_FRAMES)
    ]


def _medium_turns(frames: list[CanFrame], *, addressed: bool) -> tuple[float, float, int, int]:
    """Boards take turns sending; returns (frames/s wall, frames per CPU second of this process,
    frames read by drivers, SPI transfers)."""
    from firmware_sim.bus import CanMedium
    from firmware_sim.peripherals import Mcp2515
    from firmware_sim.runtime import VirtualClock

    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=CAN_BITRATE)
    drivers = _boards(clock, medium, addressed=addressed)
    step = 140e-6  # a little more than one 8-byte frame at 1 Mbit/s
    received = 0
    t0 = time.perf_counter()
    c0 = time.process_time()
    for k, frame in enumerate(frames):
        drivers[k & 3].send(frame)
        clock.advance(step)
        if k & 63 == 63:
            for d in drivers:
                while d.receive(poll=False) is not None:
                    received += 1
    clock.advance(0.001)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    for d in drivers:
        while d.receive(poll=False) is not None:
            received += 1
    spi = sum(
        n.controller.spi_transfers
        for n in medium.nodes.values()
        if isinstance(n.controller, Mcp2515)
    )
    return medium.stats.frames / wall, medium.stats.frames / cpu, received, spi


def _medium_saturated(n_frames: int) -> tuple[float, float]:
    """Every board keeps its TX buffers full (addressed traffic): (frames/s wall, sim s/wall s)."""
    from firmware_sim.bus import CanFrame, CanMedium
    from firmware_sim.runtime import VirtualClock

    clock = VirtualClock()
    medium = CanMedium(clock, bitrate=CAN_BITRATE)
    drivers = _boards(clock, medium, addressed=True)
    counters = [itertools.count() for _ in drivers]
    t0 = time.perf_counter()
    while medium.stats.frames < n_frames:
        for i, d in enumerate(drivers):
            to = 0x100 + ((i + 1) & 3)
            while d.send(CanFrame(to, next(counters[i]).to_bytes(8, "little"))):
                pass
        clock.advance(0.0004)
        for d in drivers:
            while d.receive(poll=False) is not None:
                pass
    wall = time.perf_counter() - t0
    return medium.stats.frames / wall, clock.now / wall


def _python_can_virtual(frames: list[CanFrame], *, addressed: bool) -> float:
    """The same frames over python-can's virtual bus: one send, three recv per frame (with the
    same acceptance filters, applied by python-can in software, when ``addressed``)."""
    import can

    channel = f"platform-figure-{time.monotonic_ns()}"
    buses = [
        can.Bus(
            interface="virtual",
            channel=channel,
            can_filters=[{"can_id": 0x100 + i, "can_mask": 0x7FF}] if addressed else None,
        )
        for i in range(4)
    ]
    messages = [f.to_message() for f in frames]
    got = 0
    try:
        t0 = time.perf_counter()
        for k, msg in enumerate(messages):
            sender = k & 3
            buses[sender].send(msg)
            for j in range(4):
                if j != sender and buses[j].recv(timeout=0) is not None:
                    got += 1
        wall = time.perf_counter() - t0
    finally:
        for bus in buses:
            bus.shutdown()
    if got != len(messages) * (1 if addressed else 3):
        raise RuntimeError(f"python-can baseline delivered {got} frames")
    return len(messages) / wall


@figure(
    "can_bus_frames_per_s",
    unit="frames/s",
    higher_is_better=True,
    aim=">= 20000 (1 Mbit/s faster than real time)",
)
def can_bus_frames_per_s() -> Measurement:
    """4 boards on the modelled medium vs python-can's bare virtual bus, same frames."""
    addressed = _frames(addressed=True)
    ours, ours_cpu, received, spi = _medium_turns(addressed, addressed=True)
    if received != CAN_FRAMES:
        raise RuntimeError(f"lost frames: {received} of {CAN_FRAMES} reached the addressee")
    baseline = _python_can_virtual(addressed, addressed=True)
    broadcast = _frames(addressed=False)
    ours_bc, _, received_bc, _ = _medium_turns(broadcast, addressed=False)
    if received_bc != 3 * CAN_FRAMES:
        raise RuntimeError(f"lost frames: {received_bc} of {3 * CAN_FRAMES} reached the drivers")
    baseline_bc = _python_can_virtual(broadcast, addressed=False)
    saturated, rtf = _medium_saturated(CAN_FRAMES // 2)
    return Measurement(
        value=ours,
        baseline=baseline,
        baseline_label="python-can virtual, same frames and filters",
        extra={
            "per_cpu_s": ours_cpu,
            "spi_per_frame": spi / CAN_FRAMES,
            "broadcast_frames_per_s": ours_bc,
            "broadcast_python_can_frames_per_s": baseline_bc,
            "saturated_frames_per_s": saturated,
            "saturated_rtf": rtf,
        },
    )


def _sleep_loop_lateness(duration_s: float, period_s: float = 0.001) -> tuple[float, float, float]:
    """A loop paced with time.sleep to absolute deadlines: (p50, p99, max) lateness in s."""
    import numpy as np

    late = []
    start = time.perf_counter()
    k = 0
    while True:
        k += 1
        deadline = start + k * period_s
        if deadline - start > duration_s:
            break
        remaining = deadline - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)
        late.append(max(0.0, time.perf_counter() - deadline))
    arr = np.array(late)
    return float(np.percentile(arr, 50)), float(np.percentile(arr, 99)), float(arr.max())


@figure(
    "realtime_tick_lateness_p99_ms",
    unit="ms",
    higher_is_better=False,
    aim="< 0.5 ms",
)
def realtime_tick_lateness_p99_ms() -> Measurement:
    """A 1 kHz task on the RealTimeClock vs a time.sleep-paced loop, same run."""
    from firmware_sim.runtime import RealTimeClock

    clock = RealTimeClock()
    acc = [0.0]

    def tick() -> None:  # a little work, as a 1 kHz sampling task does
        acc[0] = acc[0] * 0.99 + 0.01 * clock.now

    clock.call_every(0.001, tick, name="sampler-1khz")
    clock.run(LATENCY_RUN_S)
    s = clock.lateness.summary()
    b50, b99, bmax = _sleep_loop_lateness(LATENCY_RUN_S)
    return Measurement(
        value=s.p99 * 1e3,
        baseline=b99 * 1e3,
        baseline_label="time.sleep loop",
        extra={
            "p50_ms": s.p50 * 1e3,
            "max_ms": s.max * 1e3,
            "missed_ticks": float(s.missed_ticks),
            "sleep_loop_p50_ms": b50 * 1e3,
            "sleep_loop_max_ms": bmax * 1e3,
        },
    )
