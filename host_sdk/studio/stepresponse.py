"""Step-response metrics of a recorded step test (the vendor CPA tool's figures), in plain Python.

Given samples ``(t, y)`` of the controlled quantity, the step instant ``t0``, the value before the
step ``y0`` and the target, :func:`step_metrics` computes (textbook definitions, e.g. Ogata,
*Modern Control Engineering*, §5-3):

* **rise time**: from the response first reaching 10 % of the step to first reaching 90 %, s;
* **peak time**: from the step to the largest excursion past the target, s (None for a response
  that never overshoots: it has no peak, only its approach);
* **overshoot**: how far that peak goes past the target, % of the step (0 if it never does);
* **settling time**: from the step until the response stays within ``band`` (default 2 %) of the
  step around the target, s; None if the last sample is still outside;
* **static error**: target − the mean of the last :data:`TAIL_FRACTION` of the samples, in the
  quantity's unit.

Crossing times are linearly interpolated between samples (the stream runs at ≤ 60 Hz, so a
sample-aligned answer would be up to 17 ms off). The studio's server calls this on the samples it
recorded; the browser only shows the result.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

__all__ = ["DEFAULT_BAND", "TAIL_FRACTION", "StepMetrics", "step_metrics"]

DEFAULT_BAND = 0.02
"""Settling band, as a fraction of the step (the usual 2 % criterion)."""

TAIL_FRACTION = 0.1
"""Share of the samples at the end averaged for the static error (at least 3 samples)."""


@dataclass(frozen=True)
class StepMetrics:
    """The figures of one step response (times in s from the step, overshoot in % of the step,
    static error and values in the quantity's unit); None where the response never got there."""

    step: float
    rise_time_s: float | None
    peak_time_s: float | None
    peak_value: float | None
    overshoot_pct: float
    settling_time_s: float | None
    static_error: float
    final_value: float
    band: float

    def as_json(self) -> dict[str, Any]:
        """Plain-JSON form."""
        return asdict(self)


def _crossing(t: Sequence[float], r: Sequence[float], level: float, start: int) -> float | None:
    """First time after index ``start`` at which the normalised response ``r`` reaches ``level``
    (interpolated between the two samples around it)."""
    for i in range(max(start, 1), len(r)):
        if r[i] >= level:
            a, b = r[i - 1], r[i]
            if b == a or a >= level:
                return t[i]
            return t[i - 1] + (level - a) / (b - a) * (t[i] - t[i - 1])
    return None


def step_metrics(
    t: Sequence[float],
    y: Sequence[float],
    *,
    t0: float,
    y0: float,
    target: float,
    band: float = DEFAULT_BAND,
) -> StepMetrics:
    """The step response's figures (see the module docstring).

    ``t``: sample times (s, increasing), ``y``: the measured quantity; only samples at or after
    ``t0`` count.

    :raises ValueError: fewer than 3 samples after the step, unequal lengths, or a step of zero.
    """
    if len(t) != len(y):
        raise ValueError(f"{len(t)} times but {len(y)} values")
    if not 0 < band < 1:
        raise ValueError(f"band must be a fraction in (0, 1), got {band!r}")
    pairs = [(ti, yi) for ti, yi in zip(t, y, strict=True) if ti >= t0 and math.isfinite(yi)]
    if len(pairs) < 3:
        raise ValueError(f"only {len(pairs)} samples after the step: record longer")
    step = target - y0
    if step == 0:
        raise ValueError("the step is zero: the target equals the value before the step")
    ts = [p[0] for p in pairs]
    ys = [p[1] for p in pairs]
    r = [(v - y0) / step for v in ys]  # 0 before, 1 at the target, whatever the step's sign
    # The value at t0 is y0 by definition: interpolating from it makes a response that is
    # already at 10 % in its first sample cross no earlier than t0.
    ts_ext = [t0, *ts]
    r_ext = [0.0, *r]
    t10 = _crossing(ts_ext, r_ext, 0.1, 1)
    t90 = _crossing(ts_ext, r_ext, 0.9, 1)
    rise = None if t10 is None or t90 is None else t90 - t10
    k = max(range(len(r)), key=lambda i: r[i])
    peak_time = ts[k] - t0
    peak_value = ys[k]
    overshoot = max(0.0, (r[k] - 1.0) * 100.0)
    settling: float | None = None
    outside = [i for i, v in enumerate(r) if abs(v - 1.0) > band]
    if not outside:
        settling = 0.0
    elif outside[-1] < len(r) - 1:
        settling = ts[outside[-1] + 1] - t0
    n_tail = max(3, math.ceil(TAIL_FRACTION * len(ys)))
    final = sum(ys[-n_tail:]) / len(ys[-n_tail:])
    return StepMetrics(
        step=step,
        rise_time_s=rise,
        peak_time_s=peak_time if r[k] > 1.0 else None,
        peak_value=peak_value if r[k] > 0 else None,
        overshoot_pct=overshoot,
        settling_time_s=settling,
        static_error=target - final,
        final_value=final,
        band=band,
    )
