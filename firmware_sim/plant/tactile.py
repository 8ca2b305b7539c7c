"""Tactile sensing: IMS-C10 film sensors, knuckle modules and the two-faced fingertip.

Seed 3.2.2 and spec §3. **Film sensor** (I-MOTION IMS-C10, piezoresistive, 0.22 mm): range 10 N,
resolution 10 mN, smallest sensed force 100 mN, ±3 % precision, about 1.5 % creep over 10 minutes.
It is read through a conditioning amplifier into the board's 10-bit ADC; the amplifier's gain is set
so that one ADC step is 10 mN (10.23 N at the 3.3 V reference), which *is* the 10 mN resolution.

Model of one film sensor, all in N:

* a fixed per-part gain error drawn from the seed (σ = 1 %, clipped at ±2.5 %: assumption, leaving
  room for noise and creep inside ±3 %);
* creep as a linear viscoelastic element, ``ds/dt = (c·F − s)/τ_c``, output ``F + s``; with
  τ_c = 240 s (assumption) and c chosen so that a constant load reads 1.5 % high after 600 s;
  it relaxes back after unloading;
* white noise σ = 3 mN (assumption, below one step);
* threshold: below 100 mN the film's resistance is too high to read: output 0;
* saturation at the 10 N range.

**Knuckle module** (seed fig. 3.19, eq. 3.3): a rigid force plate on two struts, each over one film
sensor, struts ``strut_positions_m`` apart (22 mm: the spec's span of contact positions). A force at
``x`` on the plate is shared by the lever rule, ``F_s0 = F·(x_s1 − x)/(x_s1 − x_s0)``,
``F_s1 = F − F_s0``; outside the struts the plate tips onto the nearer strut (films only take
compression). Eq. 3.3 then recovers ``F_c = ΣF_si`` and ``x_c = ΣF_si·x_si/F_c``; the edges are
worst because the far strut's share falls below the 100 mN threshold.

**Fingertip** (seed 3.2.3, fig. 3.23): the distal module carries the tip; a split support structure
turns a push on the front face or on the back face into compression of the same struts, so both
faces read (as positive force; the face itself is not distinguishable from the two channels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from firmware_sim.plant.noise import GaussianNoise, rng_for

ADC_REFERENCE_V = 3.3


@dataclass(frozen=True)
class FilmSensorParams:
    """IMS-C10 film sensor (figures: seed 3.2.2 / spec §3; error split and τ_c: assumptions)."""

    range_n: float = 10.0
    resolution_n: float = 0.010
    threshold_n: float = 0.100
    precision: float = 0.03
    creep_fraction: float = 0.015
    creep_window_s: float = 600.0
    creep_time_constant_s: float = 240.0
    gain_error_sigma: float = 0.01
    gain_error_limit: float = 0.025
    noise_sigma_n: float = 0.003
    volts_per_newton: float = ADC_REFERENCE_V / 1023.0 / 0.010

    @property
    def creep_gain(self) -> float:
        """c in ``ds/dt = (c·F − s)/τ_c``, so that a held load reads ``creep_fraction`` high after
        the window."""
        return self.creep_fraction / (
            1.0 - math.exp(-self.creep_window_s / self.creep_time_constant_s)
        )


class FilmSensor:
    """One film sensor channel with its conditioning amplifier: strut force in, volts out."""

    __slots__ = ("_alpha", "_c", "_dt", "_noise", "creep_n", "force_n", "gain", "params")

    def __init__(self, params: FilmSensorParams, seed: int, name: str) -> None:
        self.params = params
        rng = rng_for(seed, name + "/gain")
        err = float(rng.normal(0.0, params.gain_error_sigma))
        lim = params.gain_error_limit
        self.gain = 1.0 + min(max(err, -lim), lim)
        self._noise = GaussianNoise(params.noise_sigma_n, seed, name + "/noise")
        self._c = params.creep_gain
        self._dt = -1.0
        self._alpha = 0.0
        self.force_n = 0.0
        """The true compressive force on the film, in N (set by the module)."""
        self.creep_n = 0.0

    def step(self, dt: float) -> None:
        """Advance the creep state by ``dt`` s (exact for a force held over the step)."""
        if dt != self._dt:
            self._alpha = 1.0 - math.exp(-dt / self.params.creep_time_constant_s)
            self._dt = dt
        self.creep_n += (self._c * self.force_n - self.creep_n) * self._alpha

    def sensed_force(self) -> float:
        """The force the film reports now (N), before the amplifier and ADC."""
        f = (self.force_n + self.creep_n) * self.gain + self._noise.sample()
        p = self.params
        if f < p.threshold_n:
            return 0.0
        return p.range_n if f > p.range_n else f

    def voltage(self) -> float:
        """Amplifier output in V, as the ADC sees it (:meth:`sensed_force` × the amplifier gain)."""
        f = (self.force_n + self.creep_n) * self.gain + self._noise.sample()
        p = self.params
        if f < p.threshold_n:
            return 0.0
        return (p.range_n if f > p.range_n else f) * p.volts_per_newton


class Face(Enum):
    """Which face of a knuckle or fingertip a contact presses on."""

    FRONT = "front"
    """The palm-side (flexion) face: an object there resists flexion."""
    BACK = "back"
    """The back face (fingertip only, seed 3.2.3): an object there resists extension."""


@dataclass(frozen=True)
class KnuckleModuleGeometry:
    """Where a knuckle module sits and where its struts are (seed fig. 3.19; distances:
    assumptions).

    Positions are along the knuckle, from the module's origin (strut 0), in m.
    ``joint_to_origin_m``: distance from the knuckle's own joint axis to the module origin.
    ``plate_extent_m``: the plate's ends; the distal module's plate runs on to the fingertip.
    """

    strut_positions_m: tuple[float, float] = (0.0, 0.022)
    plate_extent_m: tuple[float, float] = (-0.002, 0.024)
    joint_to_origin_m: float = 0.015
    has_back_face: bool = False


PROXIMAL_MODULE = KnuckleModuleGeometry(joint_to_origin_m=0.015)
DISTAL_MODULE = KnuckleModuleGeometry(
    joint_to_origin_m=0.012, plate_extent_m=(-0.002, 0.038), has_back_face=True
)
"""Distal knuckle: struts 12 mm and 34 mm from joint 1; the plate runs to the tip at 50 mm."""


class KnuckleModule:
    """A force plate on two film sensors (eq. 3.3)."""

    def __init__(
        self, geometry: KnuckleModuleGeometry, sensors: tuple[FilmSensor, FilmSensor]
    ) -> None:
        self.geometry = geometry
        self.sensors = sensors

    def strut_shares(self, position_m: float, force_n: float) -> tuple[float, float]:
        """Forces on strut 0 and strut 1 (N) for ``force_n`` at ``position_m`` on the plate."""
        x0, x1 = self.geometry.strut_positions_m
        if position_m <= x0:
            return force_n, 0.0
        if position_m >= x1:
            return 0.0, force_n
        f1 = force_n * (position_m - x0) / (x1 - x0)
        return force_n - f1, f1

    def check_position(self, position_m: float, face: Face) -> None:
        """Raise ``ValueError`` if the plate (or face) does not exist at ``position_m``."""
        lo, hi = self.geometry.plate_extent_m
        if not lo <= position_m <= hi:
            raise ValueError(
                f"contact at {position_m * 1e3:.1f} mm is off the force plate "
                f"({lo * 1e3:.1f}…{hi * 1e3:.1f} mm from the module origin)"
            )
        if face is Face.BACK and not self.geometry.has_back_face:
            raise ValueError("only the distal module (the fingertip) senses on its back face")

    @staticmethod
    def combine(
        forces_n: tuple[float, float], strut_positions_m: tuple[float, float]
    ) -> tuple[float, float]:
        """Eq. 3.3: combined force F_c (N) and contact position x_c (m) from the strut forces.

        ``x_c`` is NaN when no force is sensed.
        """
        fc = forces_n[0] + forces_n[1]
        if fc <= 0.0:
            return 0.0, math.nan
        return fc, (forces_n[0] * strut_positions_m[0] + forces_n[1] * strut_positions_m[1]) / fc
