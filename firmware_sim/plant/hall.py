"""Hall-effect joint angle sensor (spec §1: 0.01° resolution, ±0.1° precision; seed 3.1.2.1).

A magnet on the knuckle and an absolute magnetic angle encoder on the board. The spec's 0.01°
resolution needs a 16-bit word (36,000 counts per turn), more than the board's 10-bit ADC gives, so
the sensor is modelled as a digital encoder the firmware reads a count from (like the AS5048/MA7xx
families): counts of 0.01° over a full turn, 0…35,999, with the joint's zero at
``zero_count``. Its error is a small non-linearity (first and second harmonics of the magnet angle,
phases drawn per part from the seed) plus white noise; amplitudes are assumptions sized so the
worst case stays inside ±0.1° (0.045° + 0.02° + 3·0.008° + ½ LSB ≈ 0.094°).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from firmware_sim.plant.noise import GaussianNoise, rng_for

COUNTS_PER_TURN = 36_000
RAD_PER_COUNT = 2.0 * math.pi / COUNTS_PER_TURN


@dataclass(frozen=True)
class HallSensorParams:
    """Hall angle encoder figures (resolution: spec; error split: assumption)."""

    resolution_deg: float = 0.01
    accuracy_deg: float = 0.1
    first_harmonic_deg: float = 0.045
    second_harmonic_deg: float = 0.02
    noise_sigma_deg: float = 0.008
    zero_count: int = 18_000


class HallAngleSensor:
    """Reads the angle of one joint as a raw count (0.01° per count)."""

    __slots__ = ("_a1", "_a2", "_noise", "_p1", "_p2", "_zero", "params")

    def __init__(self, params: HallSensorParams, seed: int, name: str) -> None:
        self.params = params
        rng = rng_for(seed, name + "/nonlinearity")
        self._p1 = float(rng.uniform(0.0, 2.0 * math.pi))
        self._p2 = float(rng.uniform(0.0, 2.0 * math.pi))
        self._a1 = math.radians(params.first_harmonic_deg)
        self._a2 = math.radians(params.second_harmonic_deg)
        self._noise = GaussianNoise(math.radians(params.noise_sigma_deg), seed, name + "/noise")
        self._zero = params.zero_count

    def error_rad(self, angle_rad: float) -> float:
        """Deterministic part of the error (non-linearity) at ``angle_rad``."""
        return self._a1 * math.sin(angle_rad + self._p1) + self._a2 * math.sin(
            2.0 * angle_rad + self._p2
        )

    def read_counts(self, angle_rad: float) -> int:
        """The raw count the encoder reports for the true joint angle ``angle_rad``."""
        measured = (
            angle_rad
            + self._a1 * math.sin(angle_rad + self._p1)
            + self._a2 * math.sin(2.0 * angle_rad + self._p2)
            + self._noise.sample()
        )
        return (round(measured / RAD_PER_COUNT) + self._zero) % COUNTS_PER_TURN
