"""One finger joint: motor, reducer, plunger clutch, link with hard stops, motor thermal state.

Coordinates are joint-side: angles in rad (positive = flexion), torques in N·m at the joint axis.
The
*drive* is motor + reducer (its angle is the motor angle divided by the ratio); the *link* is
the knuckle the Hall sensor sees. While the clutch is engaged the two move together, with the
joint at ``drive + offset``; while it slips they move separately (seed 3.2.1).

Integration per step ``dt`` (1 ms at the board's rate): the motor current is exact for a held
speed; the back-EMF and viscous damping are implicit in the new speed; Coulomb friction (and, for
the
self-locking worm, the load-dependent worm friction) is applied as a velocity-capped impulse, so a
stuck drive stays exactly still; the hard stops are inelastic. Gravity on the light links (tens of
grams, < 10 mN·m) is neglected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_sim.plant.clutch import (
    JOINT0_CLUTCH,
    JOINT1_CLUTCH,
    PlungerClutch,
    PlungerClutchParams,
)
from firmware_sim.plant.gears import JOINT0_GEAR, JOINT1_GEAR, PlanetaryBevelGear, WormGear
from firmware_sim.plant.motor import (
    COPPER_TEMPERATURE_COEFFICIENT,
    JOINT0_MOTOR,
    JOINT1_MOTOR,
    DcMotor,
    DcMotorParams,
)
from firmware_sim.plant.thermal import (
    JOINT0_THERMAL,
    JOINT1_THERMAL,
    MotorThermal,
    MotorThermalParams,
)

HARD_STOP_RAD = math.radians(93.0)
"""Mechanical end stops, just beyond the ±90° range (spec §1; the 3° margin is an assumption)."""
SEAT_MARGIN_RAD = math.radians(1.0)
"""The plunger re-seats only in a groove that puts the link at least this far inside its end stops
(assumption: the stop's rubber and the groove's flank push a link resting on its stop off it into
the next groove inside), so a re-seated joint is never found resting on a stop."""


@dataclass(frozen=True)
class JointLinkParams:
    """The knuckle (joint side of the clutch). Inertia and damping are assumptions.

    Joint 0 carries the whole finger beyond it (≈100 g at ≈50 mm); joint 1 the distal knuckle
    (≈40 g at ≈25 mm): see docs/finger.md.
    """

    inertia_kgm2: float
    damping_nm_s: float = 0.02
    stop_min_rad: float = -HARD_STOP_RAD
    stop_max_rad: float = HARD_STOP_RAD


JOINT0_LINK = JointLinkParams(inertia_kgm2=3.0e-4)
JOINT1_LINK = JointLinkParams(inertia_kgm2=4.0e-5)


@dataclass(frozen=True)
class JointAxisParams:
    """Everything that defines one joint axis."""

    name: str
    motor: DcMotorParams
    gear: PlanetaryBevelGear | WormGear
    clutch: PlungerClutchParams
    link: JointLinkParams
    thermal: MotorThermalParams

    def stall_torque_nm(self, current_a: float) -> float:
        """Output torque at ``current_a`` (motoring, after friction), in N·m."""
        k = self.motor.torque_constant_nm_per_a
        net = max(k * current_a - self.motor.coulomb_friction_nm, 0.0)
        return net * self.gear.ratio * self.gear.forward_efficiency

    def speed_at_voltage(self, voltage_v: float, load_nm: float = 0.0) -> float:
        """Steady joint speed (rad/s) at a terminal voltage against ``load_nm`` at the joint."""
        m, g = self.motor, self.gear
        k, n = m.torque_constant_nm_per_a, g.ratio
        tau_motor = m.coulomb_friction_nm + load_nm / (n * g.forward_efficiency)
        # V = R·i + k·ω_m,  k·i = τ + b·ω_m
        r, b = m.resistance_ohm, m.viscous_friction_nm_s
        omega_m = (voltage_v - r * tau_motor / k) / (k + r * b / k)
        return omega_m / n


JOINT0_AXIS = JointAxisParams(
    "joint 0", JOINT0_MOTOR, JOINT0_GEAR, JOINT0_CLUTCH, JOINT0_LINK, JOINT0_THERMAL
)
JOINT1_AXIS = JointAxisParams(
    "joint 1", JOINT1_MOTOR, JOINT1_GEAR, JOINT1_CLUTCH, JOINT1_LINK, JOINT1_THERMAL
)


class JointAxis:
    """State and integrator of one joint (see the module docstring)."""

    def __init__(self, params: JointAxisParams, angle_rad: float = 0.0) -> None:
        self.params = params
        self.motor = DcMotor(params.motor)
        self.clutch = PlungerClutch(params.clutch)
        self.thermal = MotorThermal(params.thermal)
        self.angle_rad = angle_rad
        self.velocity_rad_s = 0.0
        self.drive_angle_rad = angle_rad
        self.drive_velocity_rad_s = 0.0
        self.coupling_torque_nm = 0.0
        self.at_stop = 0
        """-1 or +1 while the link rests on a hard stop, else 0."""
        gear, motor, link = params.gear, params.motor, params.link
        n = gear.ratio
        self._worm = isinstance(gear, WormGear)
        self._n = n
        self._kt = motor.torque_constant_nm_per_a
        self._r_ref = motor.resistance_ohm
        self._t_ref = motor.reference_temperature_c
        self._eta_f = gear.forward_efficiency
        self._inv_eta_b = 1.0 if self._worm else 1.0 / gear.backward_efficiency  # type: ignore[union-attr]
        self._j_drive = motor.rotor_inertia_kgm2 * n * n
        self._b_drive = motor.viscous_friction_nm_s * n * n
        self._fric_drive = motor.coulomb_friction_nm * n
        self._j_link = link.inertia_kgm2
        self._b_link = link.damping_nm_s
        self._qmin = link.stop_min_rad
        self._qmax = link.stop_max_rad
        self._t_max = params.clutch.max_torque_nm
        self._drag = params.clutch.slip_drag_nm
        self._breakaway = params.clutch.breakaway_impulse_s * self._t_max
        self._excess = 0.0
        self._overhaul = (
            gear.overhauling_factor * gear.forward_efficiency if isinstance(gear, WormGear) else 0.0
        )

    # -- the drive side --------------------------------------------------------------------
    def _drive_velocity(
        self, dt: float, w: float, a_out: float, b_out: float, *, load: float, j: float, b: float
    ) -> float:
        """New drive speed given the motor's output torque ``a_out − b_out·w_new`` and a load.

        ``j``, ``b``: the inertia and viscous damping moved (drive plus link while engaged, the
        drive alone while the clutch slips), lumped at the output.
        """
        if self._worm:
            eta = self._eta_f
            drive = eta * a_out
            if w > 0.0:
                s = 1.0
            elif w < 0.0:
                s = -1.0
            elif drive > 0.0:
                s = 1.0
            elif drive < 0.0:
                s = -1.0
            else:
                return 0.0
            along = load * s
            res = (-along if along <= 0.0 else along * self._overhaul) + self._fric_drive * eta
            if w == 0.0 and abs(drive) <= res:
                return 0.0  # self-locked: the worm cannot be turned by the load
            w_new = (j / dt * w + drive - s * res) / (j / dt + eta * b_out + b)
            return 0.0 if w_new * s < 0.0 else w_new
        # The gear's efficiency follows the power flow through it: the sign of the motor-side
        # torque (electromagnetic minus friction) times the *new* speed. Motor driving the load:
        # the output gets η_f·T_in; the load back-driving the motor: it needs T_in/η_b (textbook
        # lossy-gear model; seed 3.2.1 gives the gear types only). The motor command does not
        # decide it: a motor braking at its current limit while the load pushes it back is being
        # back-driven whatever the bridge does (choosing by the command's sign ran joint 0 away
        # under 55 % of T_max, issue 20). The net torque is monotone in the new speed, so at most
        # one of the four (direction, flow) cases is consistent; none means the drive sticks:
        # the torques lie inside the gear's static band (above the forward stall torque, below
        # the back-drive torque).
        jdt = j / dt
        fric = self._fric_drive
        for s in (1.0, -1.0):
            t_in0 = a_out - s * fric
            for m, motoring in ((self._eta_f, True), (self._inv_eta_b, False)):
                w_new = (jdt * w + m * t_in0 + load) / (jdt + m * b_out + b)
                if w_new * s <= 0.0:
                    continue
                t_in = t_in0 - b_out * w_new
                if (t_in * s >= 0.0) is motoring:
                    return w_new
        return 0.0

    def _static_drive_torque(self, a_out: float) -> float:
        """Torque the stalled drive pushes with (output side, after efficiency and friction)."""
        t = self._eta_f * a_out
        f = self._fric_drive * self._eta_f
        if t > f:
            return t - f
        if t < -f:
            return t + f
        return 0.0

    # -- one step ----------------------------------------------------------------------------
    def step(self, dt: float, voltage_v: float, driven: bool, external_torque_nm: float) -> None:
        """Advance by ``dt`` s with ``voltage_v`` on the motor (``driven`` False: bridge off)."""
        motor = self.motor
        temp = self.thermal.temperature_c
        r = self._r_ref * (1.0 + COPPER_TEMPERATURE_COEFFICIENT * (temp - self._t_ref))
        n = self._n
        ai, bi = motor.average_current_coefficients(dt, voltage_v, r, driven)
        kn = self._kt * n
        a_out = kn * ai
        b_out = kn * bi * n
        q, w = self.angle_rad, self.velocity_rad_s
        qmin, qmax = self._qmin, self._qmax
        clutch = self.clutch
        if clutch.engaged:
            wd = self._drive_velocity(
                dt,
                w,
                a_out,
                b_out,
                load=external_torque_nm,
                j=self._j_drive + self._j_link,
                b=self._b_drive + self._b_link,
            )
            q_new = q + wd * dt
            stop = 0
            if q_new >= qmax and wd >= 0.0:
                q_new, wd, stop = qmax, 0.0, 1
            elif q_new <= qmin and wd <= 0.0:
                q_new, wd, stop = qmin, 0.0, -1
            if stop:
                t_drive = self._static_drive_torque(a_out)
                coupling = t_drive if t_drive * stop > 0.0 else -external_torque_nm
            else:
                coupling = self._j_link * (wd - w) / dt + self._b_link * wd - external_torque_nm
            self.drive_angle_rad += q_new - q
            self.angle_rad, self.velocity_rad_s = q_new, wd
            self.drive_velocity_rad_s = wd
            self.at_stop = stop
            self.coupling_torque_nm = coupling
            excess = abs(coupling) - self._t_max
            if excess > 0.0:
                self._excess += excess * dt
                if self._excess >= self._breakaway:
                    self._excess = 0.0
                    clutch.release()
            elif self._excess:
                self._excess = 0.0
        else:
            self._step_slipping(dt, a_out, b_out, external_torque_nm)
        i = motor.step_current(dt, voltage_v, r, n * self.drive_velocity_rad_s, driven)
        self.thermal.step(dt, i * i * r)

    def _step_slipping(self, dt: float, a_out: float, b_out: float, tau_ext: float) -> None:
        q, w = self.angle_rad, self.velocity_rad_s
        qd, wd = self.drive_angle_rad, self.drive_velocity_rad_s
        t_max = self._t_max
        # Would the plunger hold if it dropped in now?
        held = abs(tau_ext)
        if self.at_stop:
            t_drive = self._static_drive_torque(a_out)
            if t_drive * self.at_stop > 0.0:
                held = max(held, abs(t_drive))
        if held < t_max and self._try_seat(q, qd, wd):
            self.coupling_torque_nm = -tau_ext
            return
        # Link: free under the outside load, dragged by the plunger riding over the ring.
        jl, bl = self._j_link, self._b_link
        d = jl / dt + bl
        w_free = (jl / dt * w + tau_ext) / d
        fr = self._drag / d
        if w_free - wd > fr:
            w_new = w_free - fr
        elif w_free - wd < -fr:
            w_new = w_free + fr
        else:
            w_new = wd
        q_new = q + w_new * dt
        stop = 0
        if q_new >= self._qmax and w_new >= 0.0:
            q_new, w_new, stop = self._qmax, 0.0, 1
        elif q_new <= self._qmin and w_new <= 0.0:
            q_new, w_new, stop = self._qmin, 0.0, -1
        rel = w_new - wd
        reaction = self._drag if rel > 0.0 else (-self._drag if rel < 0.0 else 0.0)
        wd_new = self._drive_velocity(
            dt, wd, a_out, b_out, load=reaction, j=self._j_drive, b=self._b_drive
        )
        self.angle_rad, self.velocity_rad_s, self.at_stop = q_new, w_new, stop
        self.drive_angle_rad = qd + wd_new * dt
        self.drive_velocity_rad_s = wd_new
        self.coupling_torque_nm = reaction

    def _try_seat(self, q: float, qd: float, wd: float) -> bool:
        """Drop the plunger into the nearest groove the link can reach; False if none."""
        pitch = self.clutch.params.groove_pitch_rad
        rel = q - qd
        k = round(rel / pitch)
        lo, hi = self._qmin + SEAT_MARGIN_RAD, self._qmax - SEAT_MARGIN_RAD
        for kk in (k, k - 1, k + 1):
            q_seat = qd + kk * pitch
            if lo <= q_seat <= hi:
                self.clutch.seat(kk * pitch)
                self.angle_rad = q_seat
                self.velocity_rad_s = wd
                self.at_stop = 0
                return True
        return False

    # -- fault injection ------------------------------------------------------------------------
    def set_angle(self, angle_rad: float) -> None:
        """Place the joint (and its drive, keeping the clutch offset) at rest at ``angle_rad``."""
        angle_rad = min(max(angle_rad, self._qmin), self._qmax)
        self.drive_angle_rad = angle_rad - self.clutch.offset_rad
        self.angle_rad = angle_rad
        self.velocity_rad_s = self.drive_velocity_rad_s = 0.0
