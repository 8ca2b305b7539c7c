"""``make studio``: an emulated hand and DoraHand Studio over it, for a first look.

Starts ``dorahand-sim`` in its own process on a free loopback port (as ``make demo`` does), then
serves the studio on http://127.0.0.1:8020/ through ``host_sdk`` like any host program. Ctrl-C
stops both. ``--open`` opens the page in a browser; ``--port`` picks another port; other
``dorahand-sim`` options go after ``--`` (e.g. ``-- --object cylinder:62``).
"""

from __future__ import annotations

import argparse
import sys
import webbrowser

from tools.demo import start_emulator, stop_emulator


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m tools.studio``."""
    parser = argparse.ArgumentParser(prog="python -m tools.studio", description=__doc__)
    parser.add_argument("--port", type=int, default=8020, help="the studio's port (default 8020)")
    parser.add_argument("--open", action="store_true", help="open the page in a browser")
    parser.add_argument("sim_args", nargs="*", help="options for dorahand-sim (after --)")
    args = parser.parse_args(argv)
    from host_sdk.studio.server import StudioServer

    proc, url = start_emulator(["--no-pty", *args.sim_args])
    try:
        server = StudioServer.connect(url, port=args.port)
        print(f"DoraHand Studio for the emulated hand at {url}: {server.url}", flush=True)
        print("Ctrl-C stops the studio and the emulator.", flush=True)
        if args.open:
            webbrowser.open(server.url)
        try:
            server.serve_forever()
        finally:
            server.hand.close()
    except KeyboardInterrupt:
        pass
    finally:
        stop_emulator(proc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
