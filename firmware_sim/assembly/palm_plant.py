"""The palm's plant: two rotation bases and the 4-sensor palm tactile module (seed 3.2.2, 3.3.1).

Spec §1: two of the three finger bases sit on rotation bases in the palm ("limited range", not
given: ±90° like the vendor's robot model); the middle base is fixed. Seed 3.3.1: "each rotation
base is driven by a motor through spur gears". Each base is the same machinery as a finger joint
(:class:`firmware_sim.plant.joint.JointAxis`): motor, reducer, link with hard stops, motor thermal
state, and a Hall angle sensor (spec §1: 0.01° resolution, ±0.1°). Joint 0 is the left base
(vendor ``finger_left_back_joint``), joint 1 the right base (``finger_right_back_joint``).

Assumptions (the seed gives no figures for the palm drives):

* **Gear** (:data:`PALM_GEAR`): a 120:1 planetary gearhead on the motor and a 4:1 spur pair to the
  base, 480:1 in all, back-drivable (spur gears do not self-lock). Efficiency 0.73 × 0.95.
* **Motor**: the finger's joint 0 motor (:data:`firmware_sim.plant.motor.JOINT0_MOTOR`), so a base
  turns at about the 70 °/s of the finger joints; current limit 700 mA like joint 0.
* **Coupling**: the seed names no overload clutch in the rotation bases, so the base is rigidly
  coupled (:data:`RIGID_COUPLING`: a "clutch" that would slip only above 100 N·m, far beyond what
  the drive can give or the gears bear).
* **Link**: the whole finger turning about its long axis, 1e-4 kg·m² (a 180 g module of about
  15 mm radius, plus margin for a bent finger).

Palm tactile module (seed fig. 3.20, eq. 3.4; spec §3: 4 sensors, range 40 N): a rigid square force
plate on four struts, each over one IMS-C10 film sensor (:class:`firmware_sim.plant.tactile.
FilmSensor`). Eq. 3.4 pairs sensors 0 and 2 for ``y`` and 1 and 3 for ``z``, so the struts sit
in a diamond on the module's axes (:class:`PalmTactileGeometry`, an assumption): s0 at (+a, 0),
s2 at (−a, 0), s1 at (0, −b), s3 at (0, +b), with a = b = 30 mm. The plate is the square
|y| ≤ a/2, |z| ≤ b/2 (30 mm × 30 mm) inscribed in that diamond: everywhere on it all four struts
stay in compression (films cannot pull).

Four supports make the plate statically indeterminate; the struts are taken equally stiff and the
plate rigid, so it sinks in a plane and a force ``F`` at ``(y, z)`` loads them

    F_s0 = F·(1/4 + y/(2a)),   F_s2 = F·(1/4 − y/(2a)),
    F_s3 = F·(1/4 + z/(2b)),   F_s1 = F·(1/4 − z/(2b)),

which satisfies ΣF = F and both moment balances. Note F_s0 + F_s2 = F/2 wherever the contact is.

Public fault-injection API (SI units): :meth:`PalmPlant.apply_contact`, :meth:`PalmPlant.
clear_contacts`, :meth:`PalmPlant.apply_external_torque`, :meth:`PalmPlant.heat_motor`,
:meth:`PalmPlant.set_ambient`, :meth:`PalmPlant.set_joint_angle`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from firmware_sim.plant.clutch import PlungerClutchParams
from firmware_sim.plant.finger import FixedVoltage, MotorTerminals
from firmware_sim.plant.gears import PlanetaryBevelGear
from firmware_sim.plant.hall import HallAngleSensor, HallSensorParams
from firmware_sim.plant.joint import JointAxis, JointAxisParams, JointLinkParams
from firmware_sim.plant.motor import JOINT0_MOTOR
from firmware_sim.plant.tactile import FilmSensor, FilmSensorParams
from firmware_sim.plant.thermal import JOINT0_THERMAL

PALM_JOINT_COUNT = 2
PALM_SENSOR_COUNT = 4
PALM_MODULE_RANGE_N = 40.0
"""Range of the palm module (spec §3): four 10 N films sharing a centred load equally."""


@dataclass(frozen=True)
class PlanetarySpurGear(PlanetaryBevelGear):
    """A planetary gearhead followed by a spur pair: the palm rotation base's drive (assumption).

    Back-drivable, like the finger's planetary + bevel train, whose load model it reuses
    (:class:`~firmware_sim.plant.gears.PlanetaryBevelGear`); the bevel stage is absent
    (``bevel_ratio`` 1) and a ``spur_ratio`` stage takes its place. Efficiencies: a three-stage
    planetary 0.73 × a spur pair 0.95 = 0.69 forward; 0.62 backward (assumptions).
    """

    planetary_ratio: float = 120.0
    bevel_ratio: float = 1.0
    spur_ratio: float = 4.0
    forward_efficiency: float = 0.73 * 0.95
    backward_efficiency: float = 0.62

    @property
    def ratio(self) -> float:
        """Total reduction (motor turns per base turn)."""
        return self.planetary_ratio * self.bevel_ratio * self.spur_ratio


PALM_GEAR = PlanetarySpurGear()

RIGID_COUPLING = PlungerClutchParams(
    plunger_force_n=2000.0, coupling_radius_m=0.02, groove_half_angle_rad=math.radians(23.6)
)
"""No clutch in the rotation base (seed names none): T_max ≈ 100 N·m, so it never slips."""

PALM_LINK = JointLinkParams(inertia_kgm2=1.0e-4)
"""A finger module turning about its long axis (assumption, see the module docstring)."""

PALM_AXIS = JointAxisParams(
    "palm base", JOINT0_MOTOR, PALM_GEAR, RIGID_COUPLING, PALM_LINK, JOINT0_THERMAL
)


@dataclass(frozen=True)
class PalmTactileGeometry:
    """Strut positions of the palm module, in m in the module frame (seed fig. 3.20; assumption).

    ``strut_y_m`` = a: sensors 0 (+y) and 2 (−y); ``strut_z_m`` = b: sensors 3 (+z) and 1 (−z).
    The plate covers |y| ≤ a/2, |z| ≤ b/2.
    """

    strut_y_m: float = 0.030
    strut_z_m: float = 0.030

    @property
    def plate_half_y_m(self) -> float:
        """Half width of the plate along y, m."""
        return self.strut_y_m / 2.0

    @property
    def plate_half_z_m(self) -> float:
        """Half width of the plate along z, m."""
        return self.strut_z_m / 2.0


class ContactOffPlate(ValueError):
    """A palm contact was asked for outside the palm module's force plate."""


class PalmTactileModule:
    """A rigid plate on four equally stiff struts over four film sensors (eq. 3.4 layout)."""

    def __init__(
        self,
        geometry: PalmTactileGeometry,
        sensors: tuple[FilmSensor, FilmSensor, FilmSensor, FilmSensor],
    ) -> None:
        self.geometry = geometry
        self.sensors = sensors

    def check_position(self, y_m: float, z_m: float) -> None:
        """Raise :class:`ContactOffPlate` unless ``(y, z)`` lies on the plate."""
        g = self.geometry
        hy, hz = g.plate_half_y_m, g.plate_half_z_m
        if not (math.isfinite(y_m) and math.isfinite(z_m)):
            raise ContactOffPlate(f"palm contact position must be finite, got ({y_m!r}, {z_m!r})")
        if abs(y_m) > hy + 1e-12 or abs(z_m) > hz + 1e-12:
            raise ContactOffPlate(
                f"palm contact at (y {y_m * 1e3:.1f} mm, z {z_m * 1e3:.1f} mm) is off the force "
                f"plate (|y| ≤ {hy * 1e3:.1f} mm, |z| ≤ {hz * 1e3:.1f} mm)"
            )

    def strut_shares(
        self, y_m: float, z_m: float, force_n: float
    ) -> tuple[float, float, float, float]:
        """Forces on struts 0…3 (N) for ``force_n`` at ``(y, z)`` (see the module docstring)."""
        g = self.geometry
        ky = y_m / (2.0 * g.strut_y_m)
        kz = z_m / (2.0 * g.strut_z_m)
        return (
            force_n * (0.25 + ky),
            force_n * (0.25 - kz),
            force_n * (0.25 - ky),
            force_n * (0.25 + kz),
        )


@dataclass(frozen=True)
class PalmContact:
    """``force_n`` (N, ≥ 0) pressing normal to the palm plate at ``(y_m, z_m)`` (m)."""

    y_m: float
    z_m: float
    force_n: float


@dataclass(frozen=True)
class PalmPlantParams:
    """All physical parameters of the palm (defaults: the module docstring's assumptions)."""

    axis: JointAxisParams = PALM_AXIS
    hall: HallSensorParams = field(default_factory=HallSensorParams)
    film: FilmSensorParams = field(default_factory=FilmSensorParams)
    tactile: PalmTactileGeometry = field(default_factory=PalmTactileGeometry)
    ambient_c: float = 25.0


class PalmPlant:
    """Physics of the palm: two rotation bases and the palm tactile module."""

    def __init__(self, params: PalmPlantParams | None = None, seed: int = 0) -> None:
        p = params or PalmPlantParams()
        self.params = p
        self.seed = seed
        self.joints = (JointAxis(p.axis), JointAxis(p.axis))
        for j in self.joints:
            j.thermal.ambient_c = j.thermal.temperature_c = p.ambient_c
        self.halls = tuple(HallAngleSensor(p.hall, seed, f"palm/hall{j}") for j in range(2))
        films = tuple(FilmSensor(p.film, seed, f"palm/film{ch}") for ch in range(4))
        self.films: tuple[FilmSensor, FilmSensor, FilmSensor, FilmSensor] = (
            films[0],
            films[1],
            films[2],
            films[3],
        )
        self.module = PalmTactileModule(p.tactile, self.films)
        self.drives: list[MotorTerminals] = [FixedVoltage(), FixedVoltage()]
        self.time_s = 0.0
        self._external_torque = [0.0, 0.0]
        self._contacts: list[PalmContact] = []

    # -- wiring -------------------------------------------------------------------------------
    def connect_drive(self, joint: int, terminals: MotorTerminals) -> None:
        """Connect base ``joint``'s motor to a driver (the pico board's H-bridge)."""
        self.drives[self._joint(joint)] = terminals

    # -- the public force/torque API ---------------------------------------------------------
    def apply_external_torque(self, joint: int, torque_nm: float) -> None:
        """Hold an outside torque (N·m, positive = increasing angle) on base ``joint``."""
        if not math.isfinite(torque_nm):
            raise ValueError(f"torque must be finite, got {torque_nm!r}")
        self._external_torque[self._joint(joint)] = torque_nm

    def apply_contact(self, y_m: float, z_m: float, force_n: float) -> None:
        """Press ``force_n`` (N) on the palm plate at ``(y_m, z_m)`` (m); it replaces any earlier
        palm contact and stays until changed; 0 N removes it.

        :raises ContactOffPlate: for a point off the plate.
        :raises ValueError: for a negative or non-finite force.
        """
        if not (math.isfinite(force_n) and force_n >= 0.0):
            raise ValueError(f"contact force must be finite and ≥ 0 N, got {force_n!r}")
        self.module.check_position(y_m, z_m)
        self._contacts = [] if force_n == 0.0 else [PalmContact(y_m, z_m, force_n)]
        self._update_films()

    def add_contact(self, y_m: float, z_m: float, force_n: float) -> None:
        """Add one more contact on the plate (several objects at once); same checks."""
        if not (math.isfinite(force_n) and force_n >= 0.0):
            raise ValueError(f"contact force must be finite and ≥ 0 N, got {force_n!r}")
        self.module.check_position(y_m, z_m)
        if force_n > 0.0:
            self._contacts.append(PalmContact(y_m, z_m, force_n))
        self._update_films()

    def clear_contacts(self) -> None:
        """Remove every palm contact."""
        self._contacts.clear()
        self._update_films()

    @property
    def contacts(self) -> tuple[PalmContact, ...]:
        """The contacts acting on the plate."""
        return tuple(self._contacts)

    def heat_motor(self, joint: int, watts: float) -> None:
        """Inject extra heat (W) into a base motor's winding, held until changed."""
        if not math.isfinite(watts):
            raise ValueError(f"heat must be finite, got {watts!r}")
        self.joints[self._joint(joint)].thermal.extra_heat_w = watts

    def set_ambient(self, temperature_c: float) -> None:
        """Set the air temperature around both motors, °C."""
        for j in self.joints:
            j.thermal.ambient_c = temperature_c

    def set_joint_angle(self, joint: int, angle_rad: float) -> None:
        """Place a base at rest at ``angle_rad`` (test set-up)."""
        self.joints[self._joint(joint)].set_angle(angle_rad)

    # -- physics ------------------------------------------------------------------------------
    def _update_films(self) -> None:
        totals = [0.0, 0.0, 0.0, 0.0]
        for c in self._contacts:
            for i, s in enumerate(self.module.strut_shares(c.y_m, c.z_m, c.force_n)):
                totals[i] += s
        for film, f in zip(self.films, totals, strict=True):
            film.force_n = f

    def step(self, dt: float) -> None:
        """Advance the palm by ``dt`` seconds."""
        ext = self._external_torque
        for j, joint in enumerate(self.joints):
            d = self.drives[j]
            joint.step(dt, d.terminal_voltage_v, d.driving, ext[j])
        for film in self.films:
            film.step(dt)
        self.time_s += dt

    # -- sensor outputs (what the board's peripherals read) -----------------------------------
    def hall_counts(self, joint: int) -> int:
        """Raw Hall encoder count of base ``joint`` (0.01° per count)."""
        return self.halls[joint].read_counts(self.joints[joint].angle_rad)

    def motor_current_a(self, joint: int) -> float:
        """Winding current of base ``joint``'s motor, A."""
        return self.joints[joint].motor.current_a

    def winding_temperature_c(self, joint: int) -> float:
        """Winding temperature of base ``joint``'s motor, °C."""
        return self.joints[joint].thermal.temperature_c

    def film_voltage(self, channel: int) -> float:
        """Conditioned output of palm film sensor ``channel`` (0–3), V."""
        return self.films[channel].voltage()

    @staticmethod
    def _joint(joint: int) -> int:
        if joint not in (0, 1):
            raise ValueError(f"the palm has rotation joints 0 (left) and 1 (right), not {joint!r}")
        return joint
