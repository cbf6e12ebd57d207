"""Terrain: a height map on the local east/north grid, line of sight and edge obstruction.

The one question the radio needs from the ground is: between the person's antenna and
the drone, how far does the terrain poke into the path? ``Terrain.fresnel_nu`` answers
it for many drone positions at once as the largest Fresnel-Kirchhoff parameter nu along
the path (nu > 0: the path is blocked, NLoS; the single knife-edge loss J(nu) follows).

Generators (pure functions of a spec and a numpy Generator):
- ``plain``  the paper's wide plain: flat ground, ~1 m grass, line of sight nearly everywhere;
- ``canyon`` the paper's slotted canyon: a plateau with 150 m walls and a narrow meandering
  floor (tens of metres) through the person's position;
- ``valley`` fractal ridges and a winding valley floor: tuned by nobody.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from sitl.world.grid import bilinear

if TYPE_CHECKING:
    from sitl.world.fresnel_fan import FresnelFan

SPEED_OF_LIGHT_M_S = 299_792_458.0
#: nu of a path that is far clear of the terrain (J(nu) = 0 below -0.78)
NU_CLEAR = -5.0


def _share_below_peaks(top_m: float, tx_z_m: np.ndarray, rise_m: np.ndarray) -> np.ndarray:
    """Fraction of each path's horizontal run (from its transmitter) before the straight ray
    climbs above the highest terrain ``top_m``: beyond it nothing can block the path."""
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(rise_m > 0, (top_m - tx_z_m) / rise_m, 1.0)
    return np.clip(share, 0.0, 1.0)


class FrozenParams(dict):
    """A read-only, hashable dict (terrain knobs live inside frozen, cached dataclasses)."""

    def __hash__(self):
        return hash(tuple(sorted(self.items())))

    def _readonly(self, *a, **k):
        raise TypeError("terrain params are read-only")

    __setitem__ = __delitem__ = update = pop = popitem = clear = setdefault = _readonly


@dataclass(frozen=True)
class TerrainSpec:
    """What a scenario says about the ground."""

    kind: str = "plain"
    """plain | canyon | valley | hills | srtm"""
    size_m: float = 8000.0
    """side of the square map, centred on home"""
    cell_m: float = 10.0
    """grid spacing"""
    params: FrozenParams = field(default_factory=FrozenParams)
    """generator-specific knobs (see each generator)"""


@dataclass(frozen=True)
class Terrain:
    """A height map: ``heights_m[row, col]``, row = north index, col = east index."""

    heights_m: np.ndarray
    cell_m: float
    origin_en_m: tuple[float, float]
    """east/north of cell [0, 0]'s centre"""
    kind: str = "custom"
    extra_loss_db: float = 0.0
    """excess loss applied to every path (e.g. foliage over the whole area)"""

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights_m.shape

    @property
    def extent_m(self) -> tuple[float, float, float, float]:
        """(east_min, east_max, north_min, north_max) of cell centres."""
        ny, nx = self.heights_m.shape
        e0, n0 = self.origin_en_m
        return e0, e0 + (nx - 1) * self.cell_m, n0, n0 + (ny - 1) * self.cell_m

    @property
    def max_height_m(self) -> float:
        top = self.__dict__.get("_max_height_m")  # asked for every path batch: computed once
        if top is None:
            top = float(self.heights_m.max())
            object.__setattr__(self, "_max_height_m", top)
        return top

    def height_at(self, east_m, north_m) -> np.ndarray:
        """Bilinear height at arbitrary points (clamped to the map edge)."""
        return bilinear(self.heights_m, self.origin_en_m, self.cell_m, east_m, north_m)

    def fresnel_nu(self, tx_enu_m, rx_enu_m, wavelength_m: float, max_samples: int = 256,
                   geometric_from_m: float | None = None) -> np.ndarray:
        """Largest Fresnel-Kirchhoff nu of the terrain along each path tx -> rx.

        ``tx_enu_m`` is one ground point (3,), ``rx_enu_m`` is (N, 3); or ``tx_enu_m`` is
        (N, 3), one transmitter per path (a receiver (1, 3) is shared by all of them). Samples run from the
        transmitter to where the straight path has climbed above the highest terrain
        (beyond that nothing can block it), at about one cell spacing, capped at
        ``max_samples``. Clipped below at ``NU_CLEAR`` (= -5: far clear of the first Fresnel
        zone, zero diffraction loss) so maps of nu interpolate without infinities.
        """
        tx = np.asarray(tx_enu_m, dtype=float)
        rx = np.atleast_2d(np.asarray(rx_enu_m, dtype=float))
        if tx.ndim == 2:  # one transmitter per receiver (N, 3), or many to one receiver
            n_paths = max(tx.shape[0], rx.shape[0])
            tx = np.broadcast_to(tx, (n_paths, 3))
            rx = np.broadcast_to(rx, (n_paths, 3))
            te, tn, tz = tx[:, 0:1], tx[:, 1:2], tx[:, 2:3]
        else:
            te, tn, tz = tx[0], tx[1], tx[2]
        d_h = np.hypot(rx[:, 0] - np.ravel(te), rx[:, 1] - np.ravel(tn))
        rise = rx[:, 2] - np.ravel(tz)
        frac_clear = _share_below_peaks(self.max_height_m, np.ravel(tz), rise)
        reach_m = d_h * frac_clear
        n_samp = int(np.clip(np.ceil(reach_m.max(initial=0.0) / self.cell_m), 1, max_samples))
        nu_max = np.full(rx.shape[0], NU_CLEAR)
        if reach_m.max(initial=0.0) <= 0.0:
            return nu_max
        if geometric_from_m is not None:
            n_samp = max(int(max_samples), 2)
            q0 = np.clip(geometric_from_m / np.maximum(reach_m, 1e-9), 1e-6, 1.0)[:, None]
            t = np.linspace(0.0, 1.0, n_samp)[None, :]
            u = np.exp(np.log(q0) * (1.0 - t)) * frac_clear[:, None] * 0.999
        else:
            # sample fractions in (0, frac_clear], never exactly at either end
            u = (np.arange(1, n_samp + 1) / (n_samp + 1))[None, :] * frac_clear[:, None]
        e = te + u * (rx[:, 0:1] - te)
        n = tn + u * (rx[:, 1:2] - tn)
        ray_h = tz + u * rise[:, None]
        ground = self.height_at(e, n)
        clearance = ground - ray_h
        d_total = np.sqrt(d_h**2 + rise**2)[:, None]
        d1 = u * d_total
        d2 = (1.0 - u) * d_total
        with np.errstate(divide="ignore", invalid="ignore"):
            nu = clearance * np.sqrt(2.0 * d_total / (wavelength_m * d1 * d2))
        nu = np.where(np.isfinite(nu), nu, -np.inf)
        return np.maximum(nu_max, nu.max(axis=1))

    def fresnel_fan(self, tx_enu_m, rx_altitude_m: float, wavelength_m: float, samples: int = 24,
                    geometric_from_m: float = 5.0) -> FresnelFan:
        """``fresnel_nu`` from fixed ground points to a receiver at a fixed altitude, prepared
        once: the bayes grid's question every slot (see :class:`FresnelFan`)."""
        from sitl.world.fresnel_fan import FresnelFan

        return FresnelFan(self, tx_enu_m, rx_altitude_m, wavelength_m, samples, geometric_from_m)

    def _bilinear_tables(self) -> np.ndarray:
        """Per map cell, float32, the coefficients (a, b, c, d) of its bilinear patch
        h = a + b fx + fy (c + d fx) (fx, fy in [0, 1) inside the cell), cached on the map
        (never changed): (cells, 4), a cell's four side by side, so that a lookup is one index
        and one 16-byte gather (one cache line, not four: the map is larger than the cache)."""
        tables = self.__dict__.get("_bilinear")
        if tables is None:
            h = np.pad(np.asarray(self.heights_m, dtype=float), ((0, 1), (0, 1)), mode="edge")
            h00, h01, h10, h11 = h[:-1, :-1], h[:-1, 1:], h[1:, :-1], h[1:, 1:]
            tables = np.ascontiguousarray(np.stack([x.ravel() for x in (h00, h01 - h00, h10 - h00,
                                                                       h00 - h01 - h10 + h11)], axis=1),
                                          dtype=np.float32)
            object.__setattr__(self, "_bilinear", tables)
        return tables

    def _max_pyramid(self, half_widths: tuple[int, ...]) -> list[np.ndarray]:
        """For each half-width w (map nodes), the map whose node (y, x) holds the highest
        height over the nodes (y +- w, x +- w) (clipped to the map), float32 rounded up so it
        never falls below the float64 heights; cached on the map per half-width."""
        cache = self.__dict__.get("_max_pyr")
        if cache is None:
            cache = {}
            object.__setattr__(self, "_max_pyr", cache)
        out = []
        for w in half_widths:
            if w not in cache:
                h = np.asarray(self.heights_m, dtype=float)
                for axis in (0, 1):
                    h = _sliding_max(h, int(w), axis)
                h32 = h.astype(np.float32)
                h32 = np.where(h32.astype(float) < h, np.nextafter(h32, np.float32(np.inf)), h32)
                cache[w] = h32
            out.append(cache[w])
        return out

    def line_of_sight(self, tx_enu_m, rx_enu_m) -> np.ndarray:
        """True where the straight path clears the terrain (geometric LoS)."""
        tx = np.asarray(tx_enu_m, dtype=float)
        rx = np.atleast_2d(np.asarray(rx_enu_m, dtype=float))
        # nu > 0 exactly when terrain is above the ray, whatever the wavelength
        return self.fresnel_nu(tx, rx, wavelength_m=1.0) <= 0.0


def _sliding_max(a: np.ndarray, w: int, axis: int) -> np.ndarray:
    """Max over the window [i - w, i + w] along ``axis`` (the edge value repeated beyond the
    map, which is the max over the clipped window), by doubling: O(log w) passes."""
    if w <= 0:
        return a
    n = a.shape[axis]
    pad = [(0, 0)] * a.ndim
    pad[axis] = (w, w)
    m = np.pad(a, pad, mode="edge")
    span = 1  # m[i] holds the max over [i, i + span) of the padded array
    while span < 2 * w + 1:
        step = min(span, 2 * w + 1 - span)
        lo = [slice(None)] * a.ndim
        hi = [slice(None)] * a.ndim
        lo[axis] = slice(0, m.shape[axis] - step)
        hi[axis] = slice(step, None)
        m = np.maximum(m[tuple(lo)], m[tuple(hi)])
        span += step
    keep = [slice(None)] * a.ndim
    keep[axis] = slice(0, n)
    return m[tuple(keep)]


def knife_edge_loss_db(nu) -> np.ndarray:
    """Single knife-edge diffraction loss J(nu), ITU-R P.526's approximation (0 below -0.78)."""
    nu = np.asarray(nu, dtype=float)
    with np.errstate(invalid="ignore"):
        x = nu - 0.1
        j = 6.9 + 20.0 * np.log10(np.sqrt(x * x + 1.0) + x)
    return np.where(nu > -0.78, j, 0.0)


def wavelength_m(freq_mhz: float) -> float:
    return SPEED_OF_LIGHT_M_S / (freq_mhz * 1e6)


# --------------------------------------------------------------------------- generators


def _grid(spec: TerrainSpec):
    n = int(round(spec.size_m / spec.cell_m)) + 1
    half = (n - 1) * spec.cell_m / 2.0
    axis = np.linspace(-half, half, n)
    east, north = np.meshgrid(axis, axis)
    return east, north, (-half, -half)


def _fractal_noise(shape, rng: np.random.Generator, beta: float = 3.0) -> np.ndarray:
    """Zero-mean unit-std 2-D noise with a 1/f^beta power spectrum (spectral synthesis)."""
    ny, nx = shape
    kx = np.fft.rfftfreq(nx)[None, :]
    ky = np.fft.fftfreq(ny)[:, None]
    k = np.sqrt(kx**2 + ky**2)
    k[0, 0] = 1.0
    amp = k ** (-beta / 2.0)
    amp[0, 0] = 0.0
    phase = rng.standard_normal((ny, nx // 2 + 1)) + 1j * rng.standard_normal((ny, nx // 2 + 1))
    field = np.fft.irfft2(amp * phase, s=(ny, nx))
    return (field - field.mean()) / (field.std() + 1e-12)


def make_plain(spec: TerrainSpec, person_en_m, rng: np.random.Generator) -> Terrain:
    """Flat ground covered by grass of ``grass_height_m`` (default 1 m) with gentle undulation."""
    p = {"grass_height_m": 1.0, "undulation_m": 0.5, **spec.params}
    east, north, origin = _grid(spec)
    h = p["grass_height_m"] + p["undulation_m"] * _fractal_noise(east.shape, rng, beta=3.5)
    return Terrain(np.maximum(h, 0.0), spec.cell_m, origin, "plain", float(p.get("extra_loss_db", 0.0)))


def canyon_centerline_north_m(east_m, person_en_m, amplitude_m: float, wavelength_m_: float, phase: float):
    """North coordinate of the meandering canyon axis, passing through the person."""
    pe, pn = person_en_m
    k = 2.0 * math.pi / wavelength_m_
    return pn + amplitude_m * (np.sin(k * (np.asarray(east_m) - pe) + phase) - math.sin(phase))


def make_canyon(spec: TerrainSpec, person_en_m, rng: np.random.Generator) -> Terrain:
    """A plateau cut by a slotted canyon.

    Knobs: ``wall_height_m`` (150), ``floor_width_m`` (30), ``wall_width_m`` (horizontal
    run of each wall, 20: slot canyons are nearly vertical), ``meander_amplitude_m`` (250),
    ``meander_wavelength_m`` (2200), ``plateau_roughness_m`` (8).
    """
    p = {
        "wall_height_m": 150.0,
        "floor_width_m": 30.0,
        "wall_width_m": 20.0,
        "meander_amplitude_m": 250.0,
        "meander_wavelength_m": 2200.0,
        "plateau_roughness_m": 8.0,
        **spec.params,
    }
    east, north, origin = _grid(spec)
    phase = float(rng.uniform(0, 2 * math.pi))
    axis_n = canyon_centerline_north_m(east, person_en_m, p["meander_amplitude_m"], p["meander_wavelength_m"], phase)
    # distance across the canyon, corrected for the axis slope so the width is true
    k = 2.0 * math.pi / p["meander_wavelength_m"]
    slope = p["meander_amplitude_m"] * k * np.cos(k * (east - person_en_m[0]) + phase)
    across = np.abs(north - axis_n) / np.sqrt(1.0 + slope**2)
    half_floor = p["floor_width_m"] / 2.0
    t = np.clip((across - half_floor) / p["wall_width_m"], 0.0, 1.0)
    wall = p["wall_height_m"] * (t * t * (3 - 2 * t))
    rough = p["plateau_roughness_m"] * _fractal_noise(east.shape, rng, beta=3.0) * t
    h = np.maximum(wall + rough, 0.0)
    return Terrain(h, spec.cell_m, origin, "canyon", float(p.get("extra_loss_db", 0.0)))


def make_valley(spec: TerrainSpec, person_en_m, rng: np.random.Generator) -> Terrain:
    """Fractal ridges up to ``ridge_height_m`` (220) with a valley floor near the person.

    The person lies in a bowl of radius ``bowl_radius_m`` (400) carved into the ridges so
    the ground under them is low; everything else is fractal noise, nobody tuned it.
    """
    p = {"ridge_height_m": 220.0, "bowl_radius_m": 400.0, "foliage_loss_db": 3.0, **spec.params}
    east, north, origin = _grid(spec)
    noise = _fractal_noise(east.shape, rng, beta=3.2)
    ridges = 1.0 - np.abs(noise)  # ridged noise: sharp crests
    ridges = (ridges - ridges.min()) / (np.ptp(ridges) + 1e-12)
    h = p["ridge_height_m"] * ridges**2
    r = np.hypot(east - person_en_m[0], north - person_en_m[1])
    bowl = np.clip(r / p["bowl_radius_m"], 0.0, 1.0)
    h = h * (bowl * bowl * (3 - 2 * bowl))
    return Terrain(h, spec.cell_m, origin, "valley", float(p["foliage_loss_db"]))


def make_hills(spec: TerrainSpec, person_en_m, rng: np.random.Generator) -> Terrain:
    """Rolling forested hills up to ``hill_height_m`` (180) with ``foliage_loss_db`` (4) of
    canopy loss, drawn without the person: ``person_en_m`` is not read, so the map holds no
    hint of where they are (unlike the valley, whose bowl is carved around them). The person
    lies on whatever ground the scenario's position falls on. 1/f^``beta`` (3.0) noise,
    its heights stretched to [0, 1] and raised to ``relief_power`` (1.5), which widens the low
    ground between the hills."""
    del person_en_m  # by design: the map is the same wherever the person is
    p = {"hill_height_m": 180.0, "foliage_loss_db": 4.0, "beta": 3.0, "relief_power": 1.5, **spec.params}
    east, _, origin = _grid(spec)
    noise = _fractal_noise(east.shape, rng, beta=float(p["beta"]))
    unit = (noise - noise.min()) / (np.ptp(noise) + 1e-12)
    h = p["hill_height_m"] * unit ** float(p["relief_power"])
    return Terrain(h, spec.cell_m, origin, "hills", float(p["foliage_loss_db"]))


def make_srtm(spec: TerrainSpec, person_en_m, rng: np.random.Generator) -> Terrain:
    """A real area: SRTM .hgt tiles (``tiles``) placed around the scenario's home, heights from
    the ground at home (``sitl.world.dem``), over the search area and a margin. The same map the
    companion places from the same tiles (its ``terrain`` setting) around the same home."""
    del person_en_m, rng
    from sitl.world.dem import placed

    p = spec.params
    return placed(str(p["tiles"]), float(p["home_lat_deg"]), float(p["home_lon_deg"]), (0.0, 0.0),
                  float(p["area_radius_m"]), spec.cell_m)


GENERATORS = {"plain": make_plain, "canyon": make_canyon, "valley": make_valley, "hills": make_hills,
              "srtm": make_srtm}


def build_terrain(spec: TerrainSpec, person_en_m, rng: np.random.Generator) -> Terrain:
    try:
        gen = GENERATORS[spec.kind]
    except KeyError:
        raise ValueError(f"unknown terrain kind {spec.kind!r}; expected one of {sorted(GENERATORS)}") from None
    return gen(spec, person_en_m, rng)
