"""``python -m tools.bench``: run every registered benchmark figure and print a table.

The first line (the ``simulator_build`` key in JSON) says which build of the simulator ran: the
mypyc-compiled one or pure Python (:mod:`dorahand_native`).

Options: ``--json`` prints one object
``{"simulator_build": ..., "figures": {name: {"value", "unit", "baseline", "ratio"}}}``;
``--only NAME`` (repeatable) runs just those figures; ``--list`` names them.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from tools.benchkit import Result, load_all, run_figure

log = logging.getLogger(__name__)


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    if x == 0:
        return "0"
    if abs(x) >= 1000:
        return f"{x:,.0f}"
    if abs(x) >= 10:
        return f"{x:.1f}"
    return f"{x:.3g}"


def format_table(results: list[Result]) -> str:
    """A plain-text table of results: figure, value, unit, baseline, ratio, aim."""
    rows = [("figure", "value", "unit", "baseline", "ratio", "aim")]
    for r in results:
        m = r.measurement
        base = _fmt(m.baseline) + (f" ({m.baseline_label})" if m.baseline_label else "")
        extra = "".join(f"  {k}={_fmt(v)}" for k, v in m.extra.items())
        rows.append(
            (r.figure.name, _fmt(m.value) + extra, r.figure.unit, base, _fmt(r.ratio), r.figure.aim)
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)) for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``python -m tools.bench``."""
    parser = argparse.ArgumentParser(prog="python -m tools.bench", description=__doc__)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--only", action="append", metavar="NAME", help="run only this figure")
    parser.add_argument("--list", action="store_true", help="list the figures and exit")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")

    registry = load_all()
    if args.list:
        for name, fig in registry.items():
            print(f"{name}\t{fig.unit}\t{fig.aim}")
        return 0
    names = args.only or list(registry)
    unknown = [n for n in names if n not in registry]
    if unknown:
        parser.error(f"unknown figure(s) {', '.join(unknown)}; known: {', '.join(registry)}")
    from dorahand_native import native_status

    build = native_status().describe()
    results = []
    for name in names:
        if not args.json:
            print(f"running {name} ...", file=sys.stderr, flush=True)
        results.append(run_figure(registry[name]))
    if args.json:
        figures = {r.figure.name: r.as_json() for r in results}
        print(json.dumps({"simulator_build": build, "figures": figures}, indent=2))
    else:
        print(f"simulator build: {build}")
        print(format_table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
