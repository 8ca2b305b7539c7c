"""A joint's control modes: the position → velocity → current cascade, and the force loop.

Spec §4 and seed 3.3.3: position, velocity, current and force loops, each an integral-separated
PID (:class:`~firmware_sim.firmware.control.pid.IntegralSeparatedPid`). Vendor mode numbers: 0
position, 1 current, 2 velocity, 3 force.

::

    position ─► [pos PID] ───► v_ref ─┐ (clamped to ± speed limit, and by the soft angle limits)
    force ────► [force PID] ─► v_ref ─┤
    velocity ────────────────► v_ref ─┴► [vel PID] ─► i_ref ─┐ (clamped to ± current limit)
    current ─────────────────────────────────────────► i_ref ─┴► [cur PID] + feed-forward
                                                                              ─► duty (−1…+1)

The force loop is closed on the knuckle module's combined force (eq. 3.3) *over the velocity
loop* (admittance form): the force error asks for a speed. That gives the contact the velocity
loop's damping and friction compensation — a force loop straight onto the current of a geared,
back-EMF-compensated drive pressing a stiff object is an undamped mass-spring — and in free space
the finger approaches the object at a bounded speed until the force builds up.

All quantities are SI: rad, rad/s, A, N, and the duty as a fraction of the bridge supply. The
current loop adds the motor's nominal voltage equation as feed-forward, ``(R·i_ref + k_e·N·ω) /
V_supply``, the usual practice on motor drives: the PI then only corrects what the nominal model
misses (winding heating, tolerances), and the loop follows a moving joint without leaning on its
integral (which integral separation switches off for large errors).

Switching modes is bumpless: the new outer loop takes over tracking the present measurement with
the reference the old one was giving (setpoint tracking), and then sees its target as a step. Soft
angle limits act in every mode: a position target is clamped into them; in the other
modes a reference that pushes the joint further out past a limit is cut (``limit_hits`` counts
the times a limit was reached). The speed limit holds in every mode: in current mode a joint
running faster than it hands over to the velocity loop until it is back under the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from firmware_sim.firmware.control.pid import IntegralSeparatedPid, PidGains

_NO_CLAMP, _SPEED_CLAMP, _LIMIT_BRAKE = 0, 1, 2

POSITION_DEAD_BAND_RAD = math.radians(0.03)
"""In-position window of the position loop, rad (0.03° = 3 Hall counts): inside it the position
loop asks for no speed and empties its integral, so a joint held by static friction this close to
its target is not wound loose into a stick-slip hunt (see :mod:`.pid`). Assumption: well inside
the spec's ±0.1° precision (hand-spec §1), and a few counts above the Hall sensor's noise."""

FORCE_APPROACH_SPEED_RAD_S = math.radians(20.0)
"""Most speed the force loop asks for, rad/s (20 °/s; assumption). In free space the force error
is the whole target and the loop saturates here, so the finger meets the object at this speed
whatever the target (it used to be the force gain × the target: 34 °/s at 5 N, 70 °/s at 10 N),
and the force-error law takes over on contact once ``kp·e`` falls below it."""

FORCE_RATE_FILTER_S = 0.004
"""Time constant of the low-pass on the measured force rate that the force loop's derivative
(on the measurement) damps with, s (assumption: 4 ms, above the film's sample noise and well
inside the contact's force rise)."""


CURRENT_INTEGRAL_LIMIT = 0.25
"""Most duty the current loop's integral may add to its feed-forward (design parameter). The
feed-forward carries the nominal voltage equation; the integral only corrects what it misses (the
winding 35 % above nominal resistance at 90 °C costs about 0.1 duty at the current limit). Clamped
only to the output range (±2 duty), an integral wound up in a transient (an impact on an end stop
at speed) sat at 0.6 duty, and integral separation — which drops the term whenever the error leaves
the 300 mA band — turned it into a self-sustained 3-sample limit cycle of 0.3 A ↔ 1.5 A at stall
(issue 20)."""


class ControlMode(IntEnum):
    """Joint control modes, numbered as in the vendor SDK; ``OFF`` = bridge off (coast)."""

    POSITION = 0
    CURRENT = 1
    VELOCITY = 2
    FORCE = 3
    OFF = 255


@dataclass(slots=True)
class JointLimits:
    """Run-time limits of one joint (SI). ``current_limit_a`` is the one in force (after
    derating)."""

    speed_limit_rad_s: float
    current_limit_a: float
    soft_min_rad: float = -math.pi / 2
    soft_max_rad: float = math.pi / 2


@dataclass(frozen=True)
class CascadeGains:
    """The four loops' gains (SI: position 1/s; velocity A per rad/s; current duty per A; force
    rad/s per N)."""

    position: PidGains
    velocity: PidGains
    current: PidGains
    force: PidGains


class JointCascade:
    """The controller of one joint, sampled every ``dt`` seconds."""

    def __init__(
        self,
        gains: CascadeGains,
        limits: JointLimits,
        *,
        dt: float,
        emf_feedforward_v_per_rad_s: float,
        resistance_feedforward_ohm: float,
        supply_v: float,
        separation: bool = True,
        velocity_filter_s: float = 0.0,
        position_dead_band_rad: float = POSITION_DEAD_BAND_RAD,
        force_approach_speed_rad_s: float = FORCE_APPROACH_SPEED_RAD_S,
    ) -> None:
        self.limits = limits
        self.dt = dt
        self.emf_v_per_rad_s = emf_feedforward_v_per_rad_s
        self.resistance_ohm = resistance_feedforward_ohm
        self.supply_v = supply_v
        self.force_approach_speed_rad_s = force_approach_speed_rad_s
        big = 1e9
        self.position = IntegralSeparatedPid(
            gains.position,
            dt=dt,
            output_limits=(-big, big),
            separation=separation,
            transfer_into_integral=False,
            dead_band=position_dead_band_rad,
            transfer_decay_s=0.01,  # a HOLD brakes at once: the speed handed over is let go fast
        )
        self.velocity = IntegralSeparatedPid(
            gains.velocity,
            dt=dt,
            output_limits=(-big, big),
            separation=separation,
            derivative_filter_s=velocity_filter_s,
        )
        self.current = IntegralSeparatedPid(
            gains.current,
            dt=dt,
            output_limits=(-1.0, 1.0),
            separation=separation,
            integral_limit=CURRENT_INTEGRAL_LIMIT,
        )
        self.force = IntegralSeparatedPid(
            gains.force,
            dt=dt,
            output_limits=(-big, big),
            separation=separation,
            transfer_into_integral=False,
            derivative_filter_s=FORCE_RATE_FILTER_S,
        )
        self.mode = ControlMode.OFF
        self.target = 0.0
        self.velocity_ref = 0.0
        self.current_ref = 0.0
        self.duty = 0.0
        self.limit_hits = 0
        self._at_limit = False
        self._clamp = _NO_CLAMP
        self.current_limited = False

    def set_gains(self, gains: CascadeGains) -> None:
        """New gains for all four loops (bumpless)."""
        self.position.set_gains(gains.position)
        self.velocity.set_gains(gains.velocity)
        self.current.set_gains(gains.current)
        self.force.set_gains(gains.force)

    def set_mode(
        self, mode: ControlMode, target: float, *, angle: float, velocity: float, force: float
    ) -> None:
        """Change mode (and target) without a bump, from the present measurements."""
        if mode is ControlMode.POSITION:
            target = min(max(target, self.limits.soft_min_rad), self.limits.soft_max_rad)
        if mode is not self.mode:
            if mode is ControlMode.POSITION:
                self.position.transfer(self.velocity_ref, angle, angle)
                if self.mode not in (ControlMode.POSITION, ControlMode.VELOCITY):
                    self.velocity.transfer(self.current_ref, self.velocity_ref, velocity)
            elif mode is ControlMode.VELOCITY:
                if self.mode is not ControlMode.POSITION:
                    self.velocity.transfer(self.current_ref, velocity, velocity)
            elif mode is ControlMode.FORCE:
                self.force.transfer(self.velocity_ref, force, force)
                if self.mode is not ControlMode.POSITION:
                    self.velocity.transfer(self.current_ref, velocity, velocity)
            elif mode is ControlMode.OFF:
                self.current.reset()
                self.current_ref = self.velocity_ref = self.duty = 0.0
            if self.mode is ControlMode.OFF and mode is not ControlMode.OFF:
                self.current.reset()
                self.velocity_ref = velocity if mode is ControlMode.POSITION else self.velocity_ref
            self.mode = mode
        self.target = target

    def _clamp_holds(self, i_ref: float, velocity: float) -> bool:
        """While clamped: the joint still runs above half the limit the way the current pushes
        it, and the velocity loop still asks for less than the target (hysteresis: a joint that
        stopped on an object gets its target current back at once)."""
        out = self.velocity.output
        v_half = 0.5 * self.limits.speed_limit_rad_s
        if i_ref > 0.0:
            return velocity > v_half and out < i_ref
        if i_ref < 0.0:
            return velocity < -v_half and out > i_ref
        return False

    def update(self, angle: float, velocity: float, current: float, force: float) -> float:
        """One sample from the filtered measurements (rad, rad/s, A, N); returns the duty."""
        mode = self.mode
        lim = self.limits
        if mode is ControlMode.OFF:
            self.duty = 0.0
            return 0.0
        vmax = lim.speed_limit_rad_s
        imax = lim.current_limit_a
        hi_out = angle >= lim.soft_max_rad
        lo_out = angle <= lim.soft_min_rad
        at_limit = hi_out or lo_out
        if at_limit and not self._at_limit:
            self.limit_hits += 1
        self._at_limit = at_limit
        if mode is ControlMode.CURRENT:
            i_ref = self.target
            vel = self.velocity
            if (hi_out and i_ref > 0.0) or (lo_out and i_ref < 0.0):
                # Past a soft limit: the velocity loop brakes the joint to rest, never pushes on.
                if hi_out:
                    vel.set_output_limits(-imax, 0.0)
                else:
                    vel.set_output_limits(0.0, imax)
                if self._clamp != _LIMIT_BRAKE:
                    vel.reset()
                i_ref = vel.update(0.0, velocity)
                self._clamp = _LIMIT_BRAKE
            elif (
                velocity > vmax
                or velocity < -vmax
                or (self._clamp == _SPEED_CLAMP and self._clamp_holds(i_ref, velocity))
            ):
                # Speed clamp: the velocity loop takes over (and may brake) while the joint runs
                # faster than the limit, and keeps it until its own output has come back up to
                # the current target (leaving as soon as the speed dipped under the limit gave
                # full current again: a 70–78 °/s limit cycle); it never pushes harder than the
                # current target.
                if velocity > 0.0:
                    v_lim = vmax
                    vel.set_output_limits(-imax, max(i_ref, 0.0))
                else:
                    v_lim = -vmax
                    vel.set_output_limits(min(i_ref, 0.0), imax)
                if self._clamp != _SPEED_CLAMP:
                    # Start the velocity loop empty, not at the target current: a joint that
                    # reaches the limit is still accelerating on full voltage, and an integral
                    # started at the target (or at the accelerating current) took about a second
                    # to unwind while the joint ran on to its no-load speed (113 °/s on joint 0,
                    # 81 °/s on joint 1). From zero the loop brakes at once and its integral
                    # learns the friction current within a few tens of ms.
                    vel.transfer(0.0, velocity, velocity)
                i_ref = vel.update(v_lim, velocity)
                self._clamp = _SPEED_CLAMP
            else:
                self._clamp = _NO_CLAMP
            self.velocity_ref = velocity
        else:
            if mode is ControlMode.POSITION:
                pos = self.position
                pos.out_min, pos.out_max = -vmax, vmax
                v_ref = pos.update(self.target, angle)
            elif mode is ControlMode.FORCE:
                f = self.force
                v_f = min(vmax, self.force_approach_speed_rad_s)
                f.out_min, f.out_max = -v_f, v_f
                v_ref = f.update(self.target, force)
            else:
                v_ref = self.target
            v_ref = -vmax if v_ref < -vmax else (vmax if v_ref > vmax else v_ref)
            if mode is not ControlMode.POSITION:
                # Approach a soft limit as the position loop would approach a target there:
                # cutting the speed only once past it let the joint brake to rest 0.7° (joint 0)
                # and 1.5° (joint 1) beyond ±90° (issue 20).
                k = self.position.gains.kp
                v_hi = k * (lim.soft_max_rad - angle)
                v_lo = k * (lim.soft_min_rad - angle)
                if v_ref > v_hi:
                    v_ref = v_hi if v_hi > 0.0 else 0.0
                elif v_ref < v_lo:
                    v_ref = v_lo if v_lo < 0.0 else 0.0
            if (hi_out and v_ref > 0.0) or (lo_out and v_ref < 0.0):
                v_ref = 0.0
            self.velocity_ref = v_ref
            vel = self.velocity
            vel.out_min, vel.out_max = -imax, imax
            i_ref = vel.update(v_ref, velocity)
        limited = False
        if i_ref > imax:
            i_ref, limited = imax, True
        elif i_ref < -imax:
            i_ref, limited = -imax, True
        self.current_limited = limited or self.velocity.saturated
        self.current_ref = i_ref
        cur = self.current
        v = self.supply_v
        ff = (self.emf_v_per_rad_s * velocity + self.resistance_ohm * i_ref) / v
        # The window's back-EMF from the motor's own voltage equation (the last duty and the
        # current it drove), not from the Hall speed: a glitch of the speed (a joint placed by a
        # test fixture reads as hundreds of rad/s) must not open it to full voltage.
        emf = self.duty * v - self.resistance_ohm * current
        # The current limit in every bridge state: the duty stays inside the window whose
        # voltage drives at most ±imax through the winding at the present back-EMF, whatever the
        # PI asks in a transient (it overshot the limit by 7 % on a load step). With the joint
        # back-driven, the window's lower edge is negative: the bridge goes towards the load to
        # hold the current, until the back-EMF exceeds the supply (then no bridge state can).
        r_i = self.resistance_ohm * imax
        d_lo = max(-1.0, (emf - r_i) / v)
        d_hi = min(1.0, (emf + r_i) / v)
        if d_lo > d_hi:
            d_lo = d_hi = -1.0 if emf < 0.0 else 1.0
        cur.out_min, cur.out_max = d_lo - ff, d_hi - ff
        duty = cur.update(i_ref, current) + ff
        self.duty = d_lo if duty < d_lo else (d_hi if duty > d_hi else duty)
        return self.duty
