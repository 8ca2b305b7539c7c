"""Signal conditioning the finger board applies to its samples (what a real board filters, and how).

All run once per 1 kHz sample and cost a few float operations: a moving average for the ADC
channels (the vendor config's ``filter`` fields are window lengths in samples, default 5), and a
tracking (α-β) estimator for joint speed, since differencing a 0.01° encoder at 1 kHz gives 10 °/s
steps of quantisation noise.
"""

from __future__ import annotations

from collections import deque


class MovingAverage:
    """Mean of the last ``length`` samples (``length`` 0 or 1: pass-through)."""

    __slots__ = ("_buf", "_n", "_sum", "value")

    def __init__(self, length: int) -> None:
        self._n = max(int(length), 1)
        self._buf: deque[float] = deque()
        self._sum = 0.0
        self.value = 0.0

    @property
    def length(self) -> int:
        """Window length in samples."""
        return self._n

    def reset(self, value: float | None = None) -> None:
        """Empty the window (or fill it with ``value``)."""
        self._buf.clear()
        self._sum = 0.0
        self.value = 0.0
        if value is not None:
            self._buf.extend([value] * self._n)
            self._sum = value * self._n
            self.value = value

    def update(self, x: float) -> float:
        """Add a sample; returns the mean."""
        buf = self._buf
        buf.append(x)
        self._sum += x
        if len(buf) > self._n:
            self._sum -= buf.popleft()
        self.value = self._sum / len(buf)
        return self.value


class AlphaBetaTracker:
    """Position/velocity tracker for a quantised angle (α-β filter).

    ``alpha`` is the position gain; β follows for critical damping, ``β = α²/(2 − α)`` (Kalata's
    relation). α = 0.4 (assumption) gives a speed estimate with about 1 °/s of noise from 0.01°
    steps at 1 kHz and settles on a speed change in about 10 samples.
    """

    __slots__ = ("_alpha", "_beta", "_dt", "angle", "started", "velocity")

    def __init__(self, dt: float, alpha: float = 0.4) -> None:
        if not 0.0 < alpha < 1.0:
            raise ValueError(f"alpha must be in (0, 1), got {alpha}")
        self._dt = dt
        self._alpha = alpha
        self._beta = alpha * alpha / (2.0 - alpha)
        self.angle = 0.0
        self.velocity = 0.0
        self.started = False

    def reset(self, angle: float) -> None:
        """Start tracking from rest at ``angle``."""
        self.angle = angle
        self.velocity = 0.0
        self.started = True

    def update(self, measured: float) -> float:
        """One sample of the measured angle; returns the velocity estimate (angle units per s)."""
        if not self.started:
            self.reset(measured)
            return 0.0
        dt = self._dt
        pred = self.angle + self.velocity * dt
        r = measured - pred
        self.angle = pred + self._alpha * r
        self.velocity += self._beta / dt * r
        return self.velocity
