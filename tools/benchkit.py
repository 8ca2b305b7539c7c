"""The registry behind ``python -m tools.bench``.

A *figure* is one measured number with a unit, measured in the same run as a *baseline* (another way
of doing the same work, or the figure's target), because the machines this runs on are noisy: only
the ratio of two numbers measured side by side means something.

Each module in :mod:`tools.figures` registers its figures with :func:`figure`::

    @figure("protocol_can_codec", unit="frames/s", higher_is_better=True)
    def can_codec() -> Measurement:
        ...
        return Measurement(value=ours, baseline=theirs, baseline_label="cantools")

``ratio`` is always oriented so that a value above 1 means "better than the baseline":
value/baseline for figures where higher is better, baseline/value where lower is better.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from dorahand_native import PURE_PYTHON_ENV


@dataclass(frozen=True)
class Measurement:
    """What a figure function returns.

    ``value``: the figure in ``unit``. ``baseline``: the same quantity for the baseline (same
    unit), or None where the figure has none. ``extra``: further numbers worth printing (e.g. p50
    beside p99).
    """

    value: float
    baseline: float | None = None
    baseline_label: str = ""
    extra: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Figure:
    """A registered benchmark figure."""

    name: str
    unit: str
    higher_is_better: bool
    run: Callable[[], Measurement]
    aim: str = ""


@dataclass(frozen=True)
class Result:
    """A figure's measured outcome, as printed in the table and the JSON."""

    figure: Figure
    measurement: Measurement
    wall_s: float

    @property
    def ratio(self) -> float | None:
        """Better-than-baseline factor: above 1 means the figure beats its baseline."""
        m = self.measurement
        if m.baseline is None or m.baseline == 0 or m.value == 0:
            return None
        if self.figure.higher_is_better:
            return m.value / m.baseline
        return m.baseline / m.value

    def as_json(self) -> dict[str, object]:
        """The JSON shape of one figure: value, unit, baseline, ratio (plus aim and extras)."""
        m = self.measurement
        out: dict[str, object] = {
            "value": m.value,
            "unit": self.figure.unit,
            "baseline": m.baseline,
            "ratio": self.ratio,
        }
        if m.baseline_label:
            out["baseline_label"] = m.baseline_label
        if self.figure.aim:
            out["aim"] = self.figure.aim
        if m.extra:
            out["extra"] = dict(m.extra)
        return out


_REGISTRY: dict[str, Figure] = {}


def figure(
    name: str, *, unit: str, higher_is_better: bool, aim: str = ""
) -> Callable[[Callable[[], Measurement]], Callable[[], Measurement]]:
    """Register a figure function under ``name`` (names are unique across the project)."""

    def register(fn: Callable[[], Measurement]) -> Callable[[], Measurement]:
        if name in _REGISTRY:
            raise ValueError(f"benchmark figure {name!r} is registered twice")
        _REGISTRY[name] = Figure(name, unit, higher_is_better, fn, aim)
        return fn

    return register


def load_all() -> dict[str, Figure]:
    """Import every module of :mod:`tools.figures` and return the registry, by name."""
    from tools import figures

    for info in sorted(pkgutil.iter_modules(figures.__path__), key=lambda i: i.name):
        importlib.import_module(f"{figures.__name__}.{info.name}")
    return dict(sorted(_REGISTRY.items()))


def run_figure(fig: Figure) -> Result:
    """Run one figure and time it."""
    t0 = time.perf_counter()
    m = fig.run()
    return Result(fig, m, time.perf_counter() - t0)


def pure_python_value(module: str, expression: str, timeout_s: float = 300.0) -> float:
    """Evaluate ``expression`` (a number) among ``module``'s names, in a new process on the
    pure-Python simulator, e.g. ``pure_python_value("tools.figures.finger", "_board_rtf(3.0)")``.

    The simulator's figures give this beside the compiled build's value, measured in the same
    run, so the gain of compiling is a ratio too (:mod:`dorahand_native`).
    """
    script = (
        "import importlib, sys\n"
        f"names = vars(importlib.import_module({module!r}))\n"
        f"print(float(eval({expression!r}, names)))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, PURE_PYTHON_ENV: "1"},
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=True,
    )
    return float(out.stdout.split()[-1])
