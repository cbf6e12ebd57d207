"""``FresnelFan``: the terrain question the bayes grid asks every slot, prepared once.

The Fresnel nu from a fixed set of ground points to a receiver at a fixed altitude, the same
as ``Terrain.fresnel_nu`` with geometric sampling, in float32 over the map's precomputed
bilinear patches; over low relief, paths proved clear from the map's maxima are skipped for
callers that use a clear path only as "in view". Made by ``Terrain.fresnel_fan``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from sitl.world.terrain import NU_CLEAR, _share_below_peaks

if TYPE_CHECKING:
    from sitl.world.terrain import Terrain


class FresnelFan:
    """``Terrain.fresnel_nu(tx, (e, n, altitude), wavelength, samples, geometric_from_m)`` for
    a fixed set of transmitters ``tx`` (N, 3) and a receiver whose altitude never changes.

    Everything that depends only on the transmitters is computed once (the share of each
    path below the highest peak, the map coordinates of each transmitter), and the per-slot
    work runs in float32 with the (samples, N) layout and the map's bilinear patches
    precomputed (``Terrain._bilinear_tables``, one gather a sample): about 4x faster than the
    general form for the 6,700 paths of the bayes grid over the canyon (``python -m
    sitl.bench`` has the figure).
    It agrees with it to about 1e-3 in nu (float32 rounding): the same LoS verdicts but
    where |nu| is below that.

    ``nu(..., exact_clear=False)`` is for callers that use a clear path's nu only as "clear"
    (its knife-edge loss unused): over low relief (the ray climbs above the highest peak
    within ``LADDER_MAX_CELLS`` map cells of the transmitter, a plain) most paths are then
    proved clear from a ladder of the map's maxima around each transmitter and reported as
    ``NU_CLEAR`` without their 24 samples; every other path is computed as ever, so a blocked
    path's nu is the same to the bit.
    """

    LADDER_MAX_CELLS = 32
    """the proof of clear paths is tried only where every path's share below the peaks is
    within this many map cells of its transmitter (beyond, the maxima around a transmitter
    are too coarse to prove anything: canyons and valleys)"""
    LADDER_MARGIN_M = 0.01
    """the proof asks the ray to pass this far above the bound (float32 rounding is ~1e-5 m)"""

    def __init__(self, terrain: Terrain, tx_enu_m, rx_altitude_m: float, wavelength_m: float,
                 samples: int = 24, geometric_from_m: float = 5.0):
        tx = np.atleast_2d(np.asarray(tx_enu_m, dtype=float))
        if tx.ndim != 2 or tx.shape[1] != 3:
            raise ValueError(f"FresnelFan: transmitters must be (N, 3), got {tx.shape}")
        if samples < 2:
            raise ValueError(f"FresnelFan: need at least 2 samples per path, got {samples}")
        self.te, self.tn, tz = tx[:, 0].copy(), tx[:, 1].copy(), tx[:, 2].copy()
        self.rx_altitude_m = float(rx_altitude_m)
        self.wavelength_m = float(wavelength_m)
        self.geometric_from_m = float(geometric_from_m)
        rise = self.rx_altitude_m - tz
        self.frac_clear = _share_below_peaks(terrain.max_height_m, tz, rise)
        self.rise2 = rise**2
        f32 = np.float32
        cell = float(terrain.cell_m)
        self._cell = cell
        self._ny, self._nx = terrain.shape
        # the general form's sample fractions: q0^(1 - t) of the clear share, t in [0, 1]
        self._one_minus_t = (1.0 - np.linspace(0.0, 1.0, int(samples)))[:, None].astype(f32)
        self._scale = (self.frac_clear * 0.999).astype(f32)
        self._fx0 = ((self.te - terrain.origin_en_m[0]) / cell).astype(f32)
        self._fy0 = ((self.tn - terrain.origin_en_m[1]) / cell).astype(f32)
        self._tz = tz.astype(f32)
        self._rise = rise.astype(f32)
        self._patches = terrain._bilinear_tables().view(np.complex128).ravel()
        """each map cell's four float32 patch coefficients as one 16-byte element, for one take"""
        self._last: tuple[float, float, np.ndarray, bool] | None = None
        """the answer for the last single receiver (a hovering drone asks again from the same
        place), and whether it is exact for clear paths too"""
        self._terrain = terrain
        self._ladder: tuple[np.ndarray, ...] | None | bool = None
        """(band lower edges, (bands, N) maxima around each transmitter, inside the map, the
        ray's foot less the margin, its rise), built on the first ``exact_clear=False`` call;
        False where low relief does not hold"""

    def __len__(self) -> int:
        return self.te.size

    def nu(self, rx_east_m, rx_north_m, exact_clear: bool = True) -> np.ndarray:
        """Largest Fresnel nu along every path to the receiver at (east, north), (N,): one
        receiver for all paths (scalars) or one per path ((N,) arrays). With ``exact_clear``
        False, a path proved clear of the terrain may be reported as ``NU_CLEAR`` instead of
        its exact (negative) nu; a blocked path's nu is exact either way."""
        single = np.ndim(rx_east_m) == 0 and np.ndim(rx_north_m) == 0
        if single:
            key = (float(rx_east_m), float(rx_north_m))
            if self._last is not None and self._last[:2] == key and (self._last[3] or not exact_clear):
                return self._last[2].copy()
        e = np.asarray(rx_east_m, dtype=float)
        n = np.asarray(rx_north_m, dtype=float)
        nu = self._nu(e, n) if exact_clear else self._nu_pruned(e, n)
        if single:
            self._last = (*key, nu.copy(), exact_clear)
        return nu

    def nu_of(self, paths: np.ndarray, rx_east_m: np.ndarray, rx_north_m: np.ndarray) -> np.ndarray:
        """Exact nu of the paths ``paths`` (indices into the transmitters, (M,)), each to its own
        receiver (``rx_east_m``, ``rx_north_m``: (M,)): the same figures ``nu`` gives those
        paths, for many receivers at once without a fan of their own."""
        paths = np.asarray(paths, dtype=np.intp)
        return self._nu(np.asarray(rx_east_m, dtype=float), np.asarray(rx_north_m, dtype=float), paths)

    def _build_ladder(self):
        """The ladder of bands of sample distance from each transmitter, [r_j, 2 r_j), from just
        under ``geometric_from_m`` (the nearest sample) to beyond the farthest a path's share
        below the peaks can reach on the map; per band and transmitter the highest map node
        within the band's outer edge plus the bilinear support (1.6 cells)."""
        t, cell = self._terrain, self._cell
        e0, e1, n0, n1 = t.extent_m
        far = np.hypot(np.maximum(np.abs(self.te - e0), np.abs(self.te - e1)),
                       np.maximum(np.abs(self.tn - n0), np.abs(self.tn - n1)))
        reach_cap = float((far * self.frac_clear).max(initial=0.0))
        if reach_cap > self.LADDER_MAX_CELLS * cell:
            return False
        r0 = 0.99 * self.geometric_from_m
        bands = max(1, int(math.ceil(math.log2(max(reach_cap, r0) / r0))) + 1)
        edges = r0 * 2.0 ** np.arange(bands + 1)
        widths = tuple(int(math.ceil(edges[j + 1] / cell + 1.6)) for j in range(bands))
        ix = np.clip(np.rint(self._fx0.astype(float)), 0, self._nx - 1).astype(np.intp)
        iy = np.clip(np.rint(self._fy0.astype(float)), 0, self._ny - 1).astype(np.intp)
        maxima = np.array([m[iy, ix] for m in t._max_pyramid(widths)], dtype=float)
        inside = (self._fx0 >= 0) & (self._fx0 <= self._nx - 1) & (self._fy0 >= 0) & (self._fy0 <= self._ny - 1)
        # the ray's foot and rise as the exact form computes them (float32), for the bound
        return edges, maxima, inside, self._tz.astype(float) - self.LADDER_MARGIN_M, self._rise.astype(float)

    def _nu_pruned(self, e, n) -> np.ndarray:
        e, n = np.asarray(e, dtype=float), np.asarray(n, dtype=float)
        if self._ladder is None:
            self._ladder = self._build_ladder()
        if self._ladder is False:
            return self._nu(e, n)
        edges, maxima, inside, foot, rise = self._ladder
        dh = np.sqrt((e - self.te) ** 2 + (n - self.tn) ** 2)
        reach = dh * self.frac_clear
        # every sample lies between 0.999 geometric_from_m and 0.999 reach from the
        # transmitter; in band j the ground is at most maxima[j], the ray at least tz + rise r_j / dh
        ok = inside & (reach >= self.geometric_from_m) & (reach < edges[-1])
        inv = rise / np.maximum(dh, 1e-9)
        for j in range(maxima.shape[0]):
            ok &= (reach <= edges[j]) | (maxima[j] <= foot + inv * edges[j])
        ok |= self.frac_clear <= 0.0  # the ray starts above every peak
        out = np.full(self.te.size, NU_CLEAR)
        todo = np.flatnonzero(~ok)
        if todo.size:
            out[todo] = self._nu(e if e.ndim == 0 else e[todo], n if n.ndim == 0 else n[todo], todo)
        return out

    def _nu(self, rx_e: np.ndarray, rx_n: np.ndarray, sel=slice(None)) -> np.ndarray:
        """Exact nu of the paths ``sel`` (a slice or indices; receivers scalars or one per
        selected path): every element by the same float32 code whatever the selection."""
        f32 = np.float32
        de = rx_e - self.te[sel]
        dn = rx_n - self.tn[sel]
        dh2 = de * de + dn * dn
        reach = np.sqrt(dh2) * self.frac_clear[sel]
        if reach.max(initial=0.0) <= 0.0:
            return np.full(reach.size, NU_CLEAR)
        q0 = np.clip(self.geometric_from_m / np.maximum(reach, 1e-9), 1e-6, 1.0)
        u = self._one_minus_t * np.log(q0).astype(f32)  # (samples, N)
        np.exp(u, out=u)
        u *= self._scale[sel]
        fx = u * (de / self._cell).astype(f32)
        fx += self._fx0[sel]
        fy = u * (dn / self._cell).astype(f32)
        fy += self._fy0[sel]
        np.clip(fx, 0.0, self._nx - 1, out=fx)  # clamped to the map's edge, like height_at
        np.clip(fy, 0.0, self._ny - 1, out=fy)
        x0 = np.floor(fx)
        y0 = np.floor(fy)
        fx -= x0
        fy -= y0
        y0 *= f32(self._nx)  # the flat cell index, exact in float32 below 2**24 cells
        y0 += x0
        cell = y0.astype(np.intp)
        patch = self._patches.take(cell).view(f32).reshape(*cell.shape, 4)  # (samples, N, [a b c d])
        curve = patch[..., 3] * fx
        curve += patch[..., 2]
        curve *= fy
        ground = patch[..., 1] * fx
        ground += patch[..., 0]
        ground += curve  # a + b fx + fy (c + d fx), in the order of the four-table form
        # clearance over the ray, divided by sqrt(u (1 - u)); the path's own factor
        # sqrt(2 / (lambda d)) is positive and comes after the max
        ground -= self._tz[sel]
        ground -= u * self._rise[sel]
        w = 1.0 - u
        w *= u
        np.sqrt(w, out=w)
        with np.errstate(divide="ignore", invalid="ignore"):
            ground /= w  # u = 0 only on a path with no share below the peaks: not finite
        best = ground.max(axis=0).astype(float)
        d_total = np.sqrt(dh2 + self.rise2[sel])
        with np.errstate(invalid="ignore"):
            nu = best * np.sqrt(2.0 / (self.wavelength_m * d_total))
        # like fresnel_nu: a sample that is not finite counts as clear
        return np.maximum(NU_CLEAR, np.where(np.isfinite(nu), nu, NU_CLEAR))
