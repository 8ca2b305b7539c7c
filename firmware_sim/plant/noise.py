"""Seeded Gaussian noise for the 1 kHz inner loops, drawn in batches.

Calling :func:`random.gauss` per sample costs about 0.3 µs; the sensors of one finger board draw
eight
samples per millisecond, so each source draws a block of standard normals with numpy at once and
hands
them out one by one (a list index costs tens of nanoseconds). Streams are reproducible: a source is
seeded by ``(seed, name)`` through :class:`numpy.random.SeedSequence`, so adding a sensor does not
change the noise of the others.
"""

from __future__ import annotations

import zlib

import numpy as np

_BLOCK = 4096


def seed_sequence(seed: int, name: str) -> np.random.SeedSequence:
    """A seed sequence for the stream ``name`` of a board seeded with ``seed``."""
    return np.random.SeedSequence([seed & 0xFFFFFFFF, zlib.crc32(name.encode())])


def rng_for(seed: int, name: str) -> np.random.Generator:
    """A numpy generator for the stream ``name`` (for one-off draws such as per-part tolerances)."""
    return np.random.default_rng(seed_sequence(seed, name))


class GaussianNoise:
    """Zero-mean Gaussian samples of standard deviation ``sigma`` (in the caller's unit)."""

    __slots__ = ("_buf", "_gen", "_i", "sigma")

    def __init__(self, sigma: float, seed: int, name: str) -> None:
        self.sigma = sigma
        self._gen = rng_for(seed, name)
        self._buf: list[float] = []
        self._i = 0
        self._refill()

    def _refill(self) -> None:
        self._buf = (self._gen.standard_normal(_BLOCK) * self.sigma).tolist()
        self._i = 0

    def sample(self) -> float:
        """One sample."""
        i = self._i
        if i >= _BLOCK:
            self._refill()
            i = 0
        self._i = i + 1
        return self._buf[i]
