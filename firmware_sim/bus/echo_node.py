"""A board in its own process on a python-can bus: ``python -m firmware_sim.bus.echo_node``.

The smallest complete board — an MCP2515 model, its driver with INT wired to the service routine,
a real-time clock, and a :class:`~firmware_sim.bus.pycan.PythonCanLink` — running one of two tiny
firmwares:

* ``--role echo`` answers every request frame (``--request-id``) with a reply frame
  (``--reply-id``) carrying the same data, until it has answered ``--count`` requests;
* ``--role ping`` sends ``--count`` requests, the first ``--period`` seconds after start and each
  next one ``--period`` seconds after the reply to the previous (request/response: the order on
  the bus does not depend on how fast either process is), and waits for every reply.

The bus is chosen with python-can's standard options (``-i/--interface``, ``-c/--channel``, …), so
``-i socketcan -c vcan0`` puts two such processes on a Linux vcan interface where ``candump vcan0``
shows their traffic. A line ``ready`` is printed once the node listens; a JSON summary at the end.
Exit status 0 when the exchange completed, 1 on timeout, 2 when the bus could not be opened.
"""

from __future__ import annotations

import argparse
import json
import sys

import can
import can.cli

from firmware_sim.bus.frame import CanFrame
from firmware_sim.bus.pycan import PythonCanLink, _socketcan_error
from firmware_sim.firmware.drivers import Mcp2515Driver
from firmware_sim.peripherals import Mcp2515
from firmware_sim.runtime import RealTimeClock


def _int(text: str) -> int:
    return int(text, 0)


def main(argv: list[str] | None = None) -> int:
    """Run one echo node; see the module docstring."""
    parser = argparse.ArgumentParser(
        prog="python -m firmware_sim.bus.echo_node", description=__doc__
    )
    can.cli.add_bus_arguments(parser)
    parser.add_argument("--role", choices=("ping", "echo"), required=True)
    parser.add_argument("--count", type=int, default=5, help="requests to exchange")
    parser.add_argument("--request-id", type=_int, default=0x100)
    parser.add_argument("--reply-id", type=_int, default=0x180)
    parser.add_argument(
        "--period", type=float, default=0.02, help="seconds from a reply to the next request"
    )
    parser.add_argument("--timeout", type=float, default=20.0, help="give up after (s)")
    args = parser.parse_args(argv)

    try:
        bus = can.cli.create_bus_from_namespace(args)
    except (argparse.ArgumentError, OSError, can.CanError) as exc:
        cause = exc.__cause__ if isinstance(exc, argparse.ArgumentError) else exc
        if isinstance(cause, OSError):
            cause = _socketcan_error(cause, args.channel)
        print(f"error: cannot open the CAN bus: {cause}", file=sys.stderr)
        return 2

    clock = RealTimeClock()
    chip = Mcp2515(clock, name=args.role)
    driver = Mcp2515Driver(chip, int_pin=lambda: chip.int_asserted, name=args.role)
    driver.configure(500_000)
    link = PythonCanLink(clock, chip, bus, own_bus=True)
    received: list[str] = []
    sent: list[str] = []
    outbox: list[CanFrame] = []

    def flush() -> None:
        while outbox and driver.send(outbox[0]):
            sent.append(str(outbox.pop(0)))

    def on_frame(frame: CanFrame) -> None:
        if args.role == "echo" and frame.arbitration_id == args.request_id:
            received.append(str(frame))
            outbox.append(CanFrame(args.reply_id, frame.data))
            flush()
            if len(received) >= args.count:
                clock.call_later(0.05, clock.stop, name="done")  # let the last reply leave
        elif args.role == "ping" and frame.arbitration_id == args.reply_id:
            received.append(str(frame))
            if len(received) >= args.count:
                clock.stop()
            else:
                clock.call_later(args.period, request_next, name="next request")

    driver.on_frame(on_frame)
    chip.on_int(lambda asserted: driver.service() if asserted else None)
    clock.call_every(0.001, flush, name="flush")
    requests = [CanFrame(args.request_id, bytes([k, 0xA5, k ^ 0xFF])) for k in range(args.count)]

    def request_next() -> None:
        outbox.append(requests[len(received)])

    if args.role == "ping":
        clock.call_later(args.period, request_next, name="first request")
    timed_out: list[bool] = []

    def give_up() -> None:
        timed_out.append(True)
        clock.stop()

    clock.call_later(args.timeout, give_up, name="timeout")
    print("ready", flush=True)
    try:
        clock.run_forever()
    finally:
        link.close()
    ok = len(received) >= args.count and not timed_out
    print(json.dumps({"role": args.role, "sent": sent, "received": received, "ok": ok}), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
