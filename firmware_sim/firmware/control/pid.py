"""Integral-separated PID (seed 3.3.3; spec §4) with anti-windup, output limits, bumpless transfer.

The board's loops are "integral-separated" PIDs: the integral term works only while the error is
small; far from the target the loop runs as PD (seed 3.3.3: "loop control of position, velocity,
current and force based on the integral-separated PID method"). In the textbook form

    u = Kp·e + β·Ki·Σe·Δt + Kd·de/dt,   β = 1 if |e| < ε else 0,

with ε the integral band (``integral_band``, in the error's unit). Outside the band the integral
is neither applied nor accumulated: it keeps the value it had (a load it learnt holding still is
not lost by a long move) and comes back when the error re-enters the band.

Details a control engineer expects:

* **derivative on the measurement**, not the error (no kick on a setpoint step), through a
  first-order low-pass of time constant ``derivative_filter_s``;
* **anti-windup** by conditional integration (no accumulation while the output is saturated in the
  direction the error pushes) and an integral clamp to the output range;
* **output limits** that may change at run time (a current limit lowered by thermal derating);
* **bumpless transfer**: :meth:`IntegralSeparatedPid.transfer` starts the loop at a given output.
  Inside the band the difference is put into the integral; outside it into a transfer bias that
  decays with ``transfer_decay_s``, so switching control modes never steps the output. A loop
  whose steady output is zero (``transfer_into_integral=False``: the position and force loops,
  whose output is a speed, and a joint at rest has none) always takes the handed-over output as
  the decaying bias and starts with an empty integral: a speed the joint had at the switch is a
  transient, and an integral that learnt it would come back as a standing error each time the
  error re-enters the band (it held a joint exactly one band short of its target);
* an optional **dead band** ``dead_band`` (error units, inside the integral band): while |e| is
  in it the loop gives neither proportional nor integral action and empties its integral (only a
  decaying transfer bias passes). A position loop over a PI velocity loop needs no integral to
  hold a load (the velocity loop's integral holds it at zero speed); what a position integral
  does to a joint stopped by static friction a few hundredths of a degree from its target is
  wind the drive up until the joint breaks free and jumps past it — a stick-slip hunt of about
  ±0.1° every few seconds. Inside the dead band the joint is at its target and is left alone;
* ``separation=False`` gives the plain PID (the integral always acts) with the same limits and
  anti-windup, for comparisons on the same plant and gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PidGains:
    """Gains of one loop, in the loop's own units (output per error unit; ``ki`` per s, ``kd``·s).

    ``integral_band``: |error| below which the integral acts (error units); ``math.inf`` = always.
    """

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    integral_band: float = math.inf


class IntegralSeparatedPid:
    """One PID loop sampled every ``dt`` seconds."""

    __slots__ = (
        "_alpha_bias",
        "_alpha_d",
        "_bias",
        "_d_state",
        "_dt",
        "_integral",
        "_last_measurement",
        "dead_band",
        "gains",
        "in_band",
        "integral_limit",
        "into_integral",
        "out_max",
        "out_min",
        "output",
        "saturated",
        "separation",
    )

    def __init__(
        self,
        gains: PidGains,
        *,
        dt: float,
        output_limits: tuple[float, float],
        derivative_filter_s: float = 0.0,
        transfer_decay_s: float = 0.05,
        separation: bool = True,
        transfer_into_integral: bool = True,
        dead_band: float = 0.0,
        integral_limit: float = math.inf,
    ) -> None:
        if dt <= 0.0:
            raise ValueError(f"sample period must be positive, got {dt}")
        self.gains = gains
        self.separation = separation
        self.into_integral = transfer_into_integral
        self.dead_band = dead_band
        self.integral_limit = integral_limit
        """Most the integral term may contribute (output units), besides the output range."""
        self._dt = dt
        self.out_min, self.out_max = -math.inf, math.inf
        self.set_output_limits(*output_limits)
        self._alpha_d = 1.0 if derivative_filter_s <= 0.0 else dt / (derivative_filter_s + dt)
        self._alpha_bias = math.exp(-dt / transfer_decay_s) if transfer_decay_s > 0.0 else 0.0
        self._integral = 0.0
        self._bias = 0.0
        self._d_state = 0.0
        self._last_measurement: float | None = None
        self.output = 0.0
        self.saturated = False
        self.in_band = False

    @property
    def dt(self) -> float:
        """Sample period, s."""
        return self._dt

    @property
    def integral_term(self) -> float:
        """The integral's contribution ``Ki·Σe·Δt`` when it acts (output units)."""
        return self.gains.ki * self._integral

    def set_gains(self, gains: PidGains) -> None:
        """Change the gains, keeping the integral term's value (no bump)."""
        term = self.integral_term
        self.gains = gains
        self._integral = term / gains.ki if gains.ki > 0.0 else 0.0

    def set_output_limits(self, out_min: float, out_max: float) -> None:
        """Set the output range (it may shrink while running: the integral is clamped to it)."""
        if not out_min <= out_max:
            raise ValueError(f"output limits reversed: {out_min} > {out_max}")
        self.out_min, self.out_max = out_min, out_max

    def reset(self) -> None:
        """Forget the integral, the bias and the derivative history; output 0."""
        self._integral = 0.0
        self._bias = 0.0
        self._d_state = 0.0
        self._last_measurement = None
        self.output = 0.0

    def transfer(self, output: float, setpoint: float, measurement: float) -> None:
        """Bumpless start: make the next :meth:`update` (same setpoint and measurement) give
        ``output``."""
        g = self.gains
        e = setpoint - measurement
        self._last_measurement = measurement
        self._d_state = 0.0
        p = g.kp * e
        if not self.into_integral:
            self._integral = 0.0
            self._bias = output - p
        elif (not self.separation or abs(e) < g.integral_band) and g.ki > 0.0:
            self._integral = (output - p) / g.ki
            self._bias = 0.0
        else:
            self._bias = output - p - (0.0 if self.separation else g.ki * self._integral)
        self.output = output

    def update(self, setpoint: float, measurement: float) -> float:
        """One sample: returns the limited output."""
        g = self.gains
        e = setpoint - measurement
        kd = g.kd
        if kd == 0.0:
            d = 0.0
        else:
            last = self._last_measurement
            if last is None:
                d = 0.0
            else:
                raw = (last - measurement) / self._dt
                self._d_state += (raw - self._d_state) * self._alpha_d
                d = kd * self._d_state
        self._last_measurement = measurement
        db = self.dead_band
        if db > 0.0 and -db < e < db:
            self._integral = 0.0
            u = d
            in_band = False
        else:
            u = g.kp * e + d
            in_band = (not self.separation) or -g.integral_band < e < g.integral_band
        if self._bias:
            self._bias *= self._alpha_bias
            u += self._bias
        lo, hi = self.out_min, self.out_max
        ki = g.ki
        self.in_band = in_band
        if in_band and ki > 0.0:
            integral = self._integral
            u_try = u + ki * integral
            # Conditional integration: accumulate unless saturated and pushed further out.
            if not ((u_try >= hi and e > 0.0) or (u_try <= lo and e < 0.0)):
                integral += e * self._dt
                span = min(hi - lo, self.integral_limit)
                if span < 1e300:  # clamp the integral to the output range
                    i_max = span / ki
                    if integral > i_max:
                        integral = i_max
                    elif integral < -i_max:
                        integral = -i_max
                self._integral = integral
            u += ki * integral
        if u > hi:
            u = hi
            self.saturated = True
        elif u < lo:
            u = lo
            self.saturated = True
        else:
            self.saturated = False
        self.output = u
        return u
