"""The palm module's combined force and contact point (seed eq. 3.4), as the pico computes it.

Eq. 3.4 (seed 3.2.2; spec §3), with the four film forces ``F_s0…F_s3`` in N::

    F_c = Σ F_si
    y_c = (F_s0·y_s0 − F_s2·y_s2) / (F_s0 + F_s2)
    z_c = (F_s3·z_s3 − F_s1·z_s1) / (F_s1 + F_s3)

``y_s0, y_s2, z_s1, z_s3`` are the module's calibration constants (seed 3.3.3: "each module has
been calibrated"), held by the firmware in :class:`PalmCalibration`. For the palm module's plate
on four equally stiff struts in a diamond at distance a (:mod:`firmware_sim.assembly.palm_plant`),
the pair in eq. 3.4's denominator carries half the load wherever the contact is
(``F_s0 + F_s2 = F_c/2``), so the coordinates calibration finds are half the strut distances,
``y_s = a/2`` and ``z_s = b/2`` (15 mm for the default 30 mm struts): with them eq. 3.4 is exact
for the plant's load sharing. The contact point is undefined (NaN) while a pair reads nothing.

The range is 40 N (four 10 N films sharing a centred load); :attr:`PalmContactEstimate.saturated`
tells when any film is at its range, and the figures are then a lower bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PalmCalibration:
    """Eq. 3.4's strut coordinates, m (the module's calibration; defaults for 30 mm struts)."""

    y_s0_m: float = 0.015
    y_s2_m: float = 0.015
    z_s1_m: float = 0.015
    z_s3_m: float = 0.015
    film_range_n: float = 10.0


@dataclass(frozen=True)
class PalmContactEstimate:
    """Eq. 3.4's result: combined force (N) and contact point (m; NaN when not defined)."""

    force_n: float
    y_m: float
    z_m: float
    saturated: bool


def combine_palm(
    forces_n: tuple[float, float, float, float], cal: PalmCalibration
) -> PalmContactEstimate:
    """Eq. 3.4 from the four film forces ``(F_s0, F_s1, F_s2, F_s3)`` in N."""
    f0, f1, f2, f3 = forces_n
    fc = f0 + f1 + f2 + f3
    fy = f0 + f2
    fz = f1 + f3
    y = (f0 * cal.y_s0_m - f2 * cal.y_s2_m) / fy if fy > 0.0 else math.nan
    z = (f3 * cal.z_s3_m - f1 * cal.z_s1_m) / fz if fz > 0.0 else math.nan
    sat = max(forces_n) >= cal.film_range_n
    return PalmContactEstimate(fc, y, z, sat)
