"""Spatially correlated shadowing: a seeded Gaussian field with exponential autocorrelation.

Gudmundson's model: the correlation of log-normal shadowing between two receiver
positions a distance r apart is exp(-r / d_c). We synthesise a unit-variance field with
exactly that covariance on a grid by circulant embedding (FFT of the covariance on a
padded torus), so the same place always gives the same shadowing within a mission and
lookups are a bilinear interpolation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sitl.world.grid import bilinear


@dataclass(frozen=True)
class ShadowField:
    """Unit-variance field ``values[row, col]`` (row = north); scale by sigma to get dB."""

    values: np.ndarray
    cell_m: float
    origin_en_m: tuple[float, float]
    decorrelation_m: float

    def at(self, east_m, north_m) -> np.ndarray:
        return bilinear(self.values, self.origin_en_m, self.cell_m, east_m, north_m)


def exponential_field(
    extent_m: tuple[float, float, float, float],
    decorrelation_m: float,
    rng: np.random.Generator,
    cell_m: float | None = None,
) -> ShadowField:
    """A field over ``extent_m`` = (east_min, east_max, north_min, north_max).

    The grid cell defaults to a quarter of the decorrelation distance (bilinear lookups
    then reproduce the exponential correlation closely); the torus is padded by ten
    decorrelation distances so wrap-around correlation is below e^-10.
    """
    if decorrelation_m <= 0:
        raise ValueError("decorrelation distance must be positive")
    cell = cell_m if cell_m is not None else decorrelation_m / 4.0
    e_min, e_max, n_min, n_max = extent_m
    nx = int(np.ceil((e_max - e_min) / cell)) + 2
    ny = int(np.ceil((n_max - n_min) / cell)) + 2
    pad = int(np.ceil(10.0 * decorrelation_m / cell))
    mx = _fft_size(nx + pad)
    my = _fft_size(ny + pad)
    ix = np.minimum(np.arange(mx), mx - np.arange(mx)) * cell
    iy = np.minimum(np.arange(my), my - np.arange(my)) * cell
    r = np.hypot(ix[None, :], iy[:, None])
    cov = np.exp(-r / decorrelation_m)
    eig = np.fft.rfft2(cov).real
    eig = np.maximum(eig, 0.0)
    white = rng.standard_normal((my, mx))
    field = np.fft.irfft2(np.sqrt(eig) * np.fft.rfft2(white), s=(my, mx))
    field = field[:ny, :nx]
    return ShadowField(field.astype(np.float64), cell, (e_min, n_min), decorrelation_m)


def _fft_size(n: int) -> int:
    """Smallest 2^a 3^b 5^c >= n (fast FFT sizes)."""
    best = 1 << (n - 1).bit_length()
    p5 = 1
    while p5 < best:
        p35 = p5
        while p35 < best:
            m = p35
            while m < n:
                m *= 2
            best = min(best, m)
            p35 *= 3
        p5 *= 5
    return best
