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

``--screenshots DIR`` takes docs/studio.md's Strategies, Config and Bus screenshots in headless
Chromium (in-process emulator, a port of its own) and exits.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import webbrowser
from pathlib import Path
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


SHOT_STRATEGY = {
    "state_0": {
        "control_num": 2,
        "finger_id": [1, 3],
        "joint_id": [0, 0],
        "target_type": "position",
        "target_value": [40, 40],
        "duration_time": 800,
    },
    "state_1": {
        "control_num": 2,
        "finger_id": [1, 3],
        "joint_id": [1, 1],
        "target_type": "current",
        "target_value": [100, 100],
        "duration_time": 800,
    },
    "state_2": {
        "control_num": 4,
        "finger_id": [1, 1, 3, 3],
        "joint_id": [0, 1, 0, 1],
        "target_type": "position",
        "target_value": [0, 0, 0, 0],
        "duration_time": 800,
    },
}
"""The pinch-and-open strategy of the Strategies screenshot."""


def screenshots(folder: Path) -> None:
    """The Bus, Strategies and Config screenshots of docs/studio.md."""
    from firmware_sim.assembly.hand import VirtualHand
    from host_sdk.studio.browser import headless
    from host_sdk.studio.server import StudioServer

    folder.mkdir(parents=True, exist_ok=True)
    sim = VirtualHand.start("3f", realtime=True, tcp="127.0.0.1:0", pty=False)
    try:
        with (
            StudioServer.connect(sim.urls["tcp"], port=0, bus=_bus_of(sim)) as server,
            headless() as browser,
        ):
            page = browser.new_page()
            page.goto(server.url)
            page.wait_for_function("window.studio.stats.received > 30", timeout=15000)
            page.click("#tabs button[data-tab=bus]")
            time.sleep(2.5)  # two polls of the bus
            page.screenshot(path=str(folder / "studio-bus.png"), full_page=True)
            page.click("#btn-acquire")
            page.wait_for_function("window.studio.controls")
            page.click("#tabs button[data-tab=strategy]")
            page.fill("#strategy-text", json.dumps(SHOT_STRATEGY, indent=1))
            page.click("#btn-strategy-load")
            page.fill("#strategy-repeat", "2")
            page.click("#btn-strategy-run")
            page.wait_for_function("window.studio.strategy.step === 1", timeout=10000)
            page.screenshot(path=str(folder / "studio-strategy.png"), full_page=True)
            page.click("#btn-strategy-stop")
            page.click("#tabs button[data-tab=config]")
            page.click("#btn-config-read")
            page.wait_for_function(
                "document.querySelectorAll('#config-table tbody tr').length > 10", timeout=15000
            )
            cell = "#config-table input[data-param='j0.current.max_current']"
            page.fill(cell, "650")
            page.dispatch_event(cell, "input")
            page.click("#btn-config-diff")
            page.wait_for_function(
                "document.querySelector('#config-diff').textContent.includes('→')"
            )
            page.screenshot(path=str(folder / "studio-config.png"))
    finally:
        sim.stop()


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
    parser.add_argument(
        "--screenshots", type=Path, metavar="DIR", help="take the docs' screenshots and exit"
    )
    parser.add_argument("sim_args", nargs="*", help="options for dorahand-sim (after --)")
    args = parser.parse_args(argv)
    if args.screenshots is not None:
        screenshots(args.screenshots)
        return 0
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
