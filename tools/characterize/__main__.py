"""``python -m tools.characterize``: measure the emulator's figures, write docs/characterization.md.

Options: ``--check`` (exit 1 if the file on disk is not what the code would write: the fingerprint
of the sources the figures depend on differs), ``--no-plots``, ``--out FILE``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tools.characterize.report import DOC, IMG_DIR, fingerprint, measure, render, stored_fingerprint


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.characterize", description=__doc__)
    ap.add_argument("--out", type=Path, default=DOC, help=f"the report (default {DOC})")
    ap.add_argument("--no-plots", action="store_true", help="do not write docs/img/char_*.png")
    ap.add_argument("--check", action="store_true", help="only check that the report is current")
    args = ap.parse_args(argv)
    if args.check:
        have = stored_fingerprint(args.out.read_text(encoding="utf-8"))
        if have != fingerprint():
            print(f"{args.out} is out of date: run python -m tools.characterize", file=sys.stderr)
            return 1
        print(f"{args.out} is current")
        return 0
    results = measure(progress=lambda name: print(f"  {name}", file=sys.stderr))
    if not args.no_plots:
        from tools.characterize.plots import write_plots

        write_plots(results, IMG_DIR)
    args.out.write_text(render(results), encoding="utf-8")
    failed = [f.name for f in results.figures if f.passed is False]
    n = len(results.figures)
    print(f"wrote {args.out}: {n} figures, {len(failed)} failing", file=sys.stderr)
    for name in failed:
        print(f"  FAIL {name}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
