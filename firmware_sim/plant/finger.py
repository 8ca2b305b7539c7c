"""The finger module's plant: two joints, two knuckle tactile modules, one public force/torque API.

Spec §2–3, seed 3.2. Joint 0 (planetary + bevel, back-drivable) at the knuckle base, joint 1
(worm, self-locking) 55 mm further out (vendor robot model); each with its plunger clutch. Four film
sensor channels: 0 and 1 on the proximal module (joint 0's knuckle), 2 and 3 on the distal module
(joint 1's knuckle and fingertip).

The public fault-injection API, for tests and object models (SI units):

* :meth:`FingerPlant.apply_external_torque` — an outside torque on a joint, held until changed;
* :meth:`FingerPlant.apply_contact` / :meth:`FingerPlant.clear_contacts` — a force on a module;
* :meth:`FingerPlant.add_contact_source` — an object (e.g. :class:`SpringObstacle`) whose contacts
  follow the finger's motion;
* :meth:`FingerPlant.heat_motor`, :meth:`FingerPlant.set_ambient` — thermal faults;
* :meth:`FingerPlant.set_joint_angle` — place a joint (e.g. before a test).

The board drives the motors through :class:`MotorTerminals` (the H-bridges) and reads the plant
through its sensors: :meth:`hall_counts`, :meth:`motor_current_a`, :meth:`winding_temperature_c`,
:meth:`film_voltage`. :meth:`step` advances the physics by ``dt`` seconds (1 ms at the board's
rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from firmware_sim.plant.contact import Contact, ContactSource
from firmware_sim.plant.hall import HallAngleSensor, HallSensorParams
from firmware_sim.plant.joint import JOINT0_AXIS, JOINT1_AXIS, JointAxis, JointAxisParams
from firmware_sim.plant.tactile import (
    DISTAL_MODULE,
    PROXIMAL_MODULE,
    Face,
    FilmSensor,
    FilmSensorParams,
    KnuckleModule,
    KnuckleModuleGeometry,
)

PROXIMAL_LENGTH_M = 0.055
"""Joint 0 to joint 1 (vendor robot model, spec §1)."""
DISTAL_TIP_M = 0.050
"""Joint 1 to the fingertip (spec §1: knuckle length about 50 mm)."""


class MotorTerminals(Protocol):
    """What the plant needs from a motor driver: the averaged terminal voltage and whether it
    drives."""

    @property
    def terminal_voltage_v(self) -> float:
        """Averaged voltage across the motor, V (sign = direction)."""
        ...

    @property
    def driving(self) -> bool:
        """False when the bridge is off (all switches open: the motor coasts)."""
        ...


class FixedVoltage:
    """A bench supply on the motor terminals (for plant-only tests); 0 V and off by default."""

    def __init__(self) -> None:
        self.terminal_voltage_v = 0.0
        self.driving = False


@dataclass(frozen=True)
class FingerPlantParams:
    """All physical parameters of one finger (defaults: docs/finger.md)."""

    joint0: JointAxisParams = JOINT0_AXIS
    joint1: JointAxisParams = JOINT1_AXIS
    hall: HallSensorParams = field(default_factory=HallSensorParams)
    film: FilmSensorParams = field(default_factory=FilmSensorParams)
    proximal_module: KnuckleModuleGeometry = PROXIMAL_MODULE
    distal_module: KnuckleModuleGeometry = DISTAL_MODULE
    proximal_length_m: float = PROXIMAL_LENGTH_M
    ambient_c: float = 25.0


class FingerPlant:
    """Physics of one finger module (see the module docstring)."""

    def __init__(self, params: FingerPlantParams | None = None, seed: int = 0) -> None:
        p = params or FingerPlantParams()
        self.params = p
        self.seed = seed
        self.joints = (JointAxis(p.joint0), JointAxis(p.joint1))
        for j in self.joints:
            j.thermal.ambient_c = j.thermal.temperature_c = p.ambient_c
        self.halls = tuple(HallAngleSensor(p.hall, seed, f"hall{j}") for j in range(2))
        self.films = tuple(FilmSensor(p.film, seed, f"film{ch}") for ch in range(4))
        self.modules = (
            KnuckleModule(p.proximal_module, (self.films[0], self.films[1])),
            KnuckleModule(p.distal_module, (self.films[2], self.films[3])),
        )
        self.drives: list[MotorTerminals] = [FixedVoltage(), FixedVoltage()]
        self.time_s = 0.0
        self._external_torque = [0.0, 0.0]
        self._applied: dict[tuple[int, Face], Contact] = {}
        self._sources: list[ContactSource] = []
        self._contacts: tuple[Contact, ...] = ()
        self._contact_torque = (0.0, 0.0)
        self._dirty = False

    # -- wiring -------------------------------------------------------------------------------
    def connect_drive(self, joint: int, terminals: MotorTerminals) -> None:
        """Connect joint ``joint``'s motor to a driver (the board's H-bridge)."""
        self.drives[self._joint(joint)] = terminals

    def set_motor_voltage(self, joint: int, voltage_v: float) -> None:
        """Bench-supply mode (plant-only tests): hold ``voltage_v`` on a motor."""
        d = FixedVoltage()
        d.terminal_voltage_v = voltage_v
        d.driving = True
        self.drives[self._joint(joint)] = d

    # -- the public force/torque API ---------------------------------------------------------
    def apply_external_torque(self, joint: int, torque_nm: float) -> None:
        """Hold an outside torque (N·m, positive = flexion direction) on ``joint`` until changed."""
        if not math.isfinite(torque_nm):
            raise ValueError(f"torque must be finite, got {torque_nm!r}")
        self._external_torque[self._joint(joint)] = torque_nm

    def apply_contact(
        self, module: int, position_m: float, force_n: float, face: Face = Face.FRONT
    ) -> None:
        """Press ``force_n`` (N) on ``module`` at ``position_m`` (m from strut 0); 0 N removes it.

        The force replaces any earlier one on the same module and face, loads the module's struts
        and the joints behind it, and stays until changed or :meth:`clear_contacts`.
        """
        m = self._module(module)
        if not (math.isfinite(force_n) and force_n >= 0.0):
            raise ValueError(f"contact force must be finite and ≥ 0 N, got {force_n!r}")
        self.modules[m].check_position(position_m, face)
        if force_n == 0.0:
            self._applied.pop((m, face), None)
        else:
            self._applied[(m, face)] = Contact(m, position_m, force_n, face)
        self._dirty = True

    def clear_contacts(self) -> None:
        """Remove every applied contact (sources stay)."""
        self._applied.clear()
        self._dirty = True

    def add_contact_source(self, source: ContactSource) -> None:
        """Add an object whose contacts are evaluated every step."""
        self._sources.append(source)
        self._dirty = True

    def remove_contact_source(self, source: ContactSource) -> None:
        """Remove an object added with :meth:`add_contact_source`."""
        self._sources.remove(source)
        self._dirty = True

    def heat_motor(self, joint: int, watts: float) -> None:
        """Inject extra heat (W) into a motor winding (e.g. a blocked cooling path), held until
        changed."""
        self.joints[self._joint(joint)].thermal.extra_heat_w = watts

    def set_ambient(self, temperature_c: float) -> None:
        """Set the air temperature around both motors, °C."""
        for j in self.joints:
            j.thermal.ambient_c = temperature_c

    def set_joint_angle(self, joint: int, angle_rad: float) -> None:
        """Place a joint at rest at ``angle_rad`` (test set-up)."""
        self.joints[self._joint(joint)].set_angle(angle_rad)

    @property
    def contacts(self) -> tuple[Contact, ...]:
        """The contacts that acted during the last step."""
        return self._contacts

    def lever_arms(self, module: int, position_m: float) -> tuple[float, float]:
        """Lever arms (m) of a normal force at ``position_m`` on ``module`` about joints 0 and 1."""
        g = self.modules[module].geometry
        r = g.joint_to_origin_m + position_m
        if module == 0:
            return r, 0.0
        return r + self.params.proximal_length_m * math.cos(self.joints[1].angle_rad), r

    # -- physics ------------------------------------------------------------------------------
    def _update_contacts(self) -> None:
        contacts = list(self._applied.values())
        for src in self._sources:
            contacts.extend(src.contacts(self))
        shares = [[0.0, 0.0], [0.0, 0.0]]
        t0 = t1 = 0.0
        for c in contacts:
            s0, s1 = self.modules[c.module].strut_shares(c.position_m, c.force_n)
            sh = shares[c.module]
            sh[0] += s0
            sh[1] += s1
            l0, l1 = self.lever_arms(c.module, c.position_m)
            sign = -1.0 if c.face is Face.FRONT else 1.0
            t0 += sign * c.force_n * l0
            t1 += sign * c.force_n * l1
        f = self.films
        f[0].force_n, f[1].force_n = shares[0]
        f[2].force_n, f[3].force_n = shares[1]
        self._contacts = tuple(contacts)
        self._contact_torque = (t0, t1)
        self._dirty = bool(self._sources) or any(c.module == 1 for c in contacts)

    def step(self, dt: float) -> None:
        """Advance the finger by ``dt`` seconds."""
        if self._dirty:
            self._update_contacts()
        j0, j1 = self.joints
        d0, d1 = self.drives
        ext = self._external_torque
        ct = self._contact_torque
        j0.step(dt, d0.terminal_voltage_v, d0.driving, ext[0] + ct[0])
        j1.step(dt, d1.terminal_voltage_v, d1.driving, ext[1] + ct[1])
        for film in self.films:
            film.step(dt)
        self.time_s += dt

    # -- sensor outputs (what the board's peripherals read) -----------------------------------
    def hall_counts(self, joint: int) -> int:
        """Raw Hall encoder count of ``joint`` (0.01° per count, joint zero at the sensor's zero
        count)."""
        return self.halls[joint].read_counts(self.joints[joint].angle_rad)

    def motor_current_a(self, joint: int) -> float:
        """Winding current of ``joint``'s motor, A (what flows through the board's shunt)."""
        return self.joints[joint].motor.current_a

    def winding_temperature_c(self, joint: int) -> float:
        """Winding temperature of ``joint``'s motor, °C."""
        return self.joints[joint].thermal.temperature_c

    def film_voltage(self, channel: int) -> float:
        """Conditioned output of film sensor ``channel`` (0–3), V."""
        return self.films[channel].voltage()

    # -- checks --------------------------------------------------------------------------------
    @staticmethod
    def _joint(joint: int) -> int:
        if joint not in (0, 1):
            raise ValueError(f"a finger has joints 0 and 1, not {joint!r}")
        return joint

    @staticmethod
    def _module(module: int) -> int:
        if module not in (0, 1):
            raise ValueError(f"a finger has tactile modules 0 and 1, not {module!r}")
        return module
