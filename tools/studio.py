"""``make studio``: an emulated hand and DoraHand Studio over it, for a first look.

Starts ``dorahand-sim`` in its own process on a free loopback port (as ``make demo`` does), then
serves the studio on http://127.0.0.1:8020/ through ``host_sdk`` like any host program. Ctrl-C
stops both. ``--open`` opens the page in a browser; ``--port`` picks another port; other
``dorahand-sim`` options go after ``--`` (e.g. ``-- --object cylinder:62``).

``--in-process`` runs the emulator in this process instead (a real-time
:class:`~firmware_sim.assembly.hand.VirtualHand` served over TCP), which lets the studio's Bus
page show the internal CAN bus: every frame, decoded with the project's DBC, the load per message
kind and each node's error state (TEC, REC). The studio still drives the hand over TCP through
``host_sdk``; only the bus view looks inside the emulator.
"""

from __future__ import annotations

import argparse
import sys
import webbrowser
from typing import Any

from tools.demo import start_emulator, stop_emulator


def _bus_of(sim: Any) -> Any:
    """A BusMonitor fed by the in-process emulator's CAN medium."""
    from host_sdk.studio.bus import BusMonitor

    medium = sim.medium

    def nodes() -> list[dict[str, Any]]:
        def read() -> list[dict[str, Any]]:
            out = []
            for name, node in medium.nodes.items():
                conf = node.controller.confinement
                out.append(
                    {"name": name, "state": conf.state.value, "tec": conf.tec, "rec": conf.rec}
                )
            return out

        return list(sim.call(read))

    monitor = BusMonitor(medium.bitrate, nodes=nodes, source=f"in-process emulator ({medium.name})")
    sim.call(lambda: medium.add_listener(monitor.on_message, error_frames=True))
    return monitor


def _serve(url: str, port: int, open_page: bool, bus: Any = None) -> None:
    from host_sdk.studio.server import StudioServer

    server = StudioServer.connect(url, port=port, bus=bus)
    print(f"DoraHand Studio for the emulated hand at {url}: {server.url}", flush=True)
    print("Ctrl-C stops the studio and the emulator.", flush=True)
    if open_page:
        webbrowser.open(server.url)
    try:
        server.serve_forever()
    finally:
        server.hand.close()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m tools.studio``."""
    parser = argparse.ArgumentParser(prog="python -m tools.studio", description=__doc__)
    parser.add_argument("--port", type=int, default=8020, help="the studio's port (default 8020)")
    parser.add_argument("--open", action="store_true", help="open the page in a browser")
    parser.add_argument(
        "--in-process",
        action="store_true",
        help="run the emulator in this process, so the Bus page can show its CAN bus",
    )
    parser.add_argument("sim_args", nargs="*", help="options for dorahand-sim (after --)")
    args = parser.parse_args(argv)
    if args.in_process:
        if args.sim_args:
            parser.error("dorahand-sim options need the emulator in its own process")
        from firmware_sim.assembly.hand import VirtualHand

        sim = VirtualHand.start("3f", realtime=True, tcp="127.0.0.1:0", pty=False)
        try:
            _serve(sim.urls["tcp"], args.port, args.open, _bus_of(sim))
        except KeyboardInterrupt:
            pass
        finally:
            sim.stop()
        return 0
    proc, url = start_emulator(["--no-pty", *args.sim_args])
    try:
        _serve(url, args.port, args.open)
    except KeyboardInterrupt:
        pass
    finally:
        stop_emulator(proc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
