"""The LoRa channel between the person's node on the ground and a receiver in the air.

Per packet: log-distance path loss with separate LoS/NLoS exponents (LoS decided by the
terrain), single knife-edge excess loss over the worst edge (capped, since canyon walls
scatter as well as block), antenna gains and TX power give the mean power; a spatially
correlated shadowing field (Gudmundson) whose spread falls with the elevation angle, and
per-packet small-scale fading (Rician in LoS,
Nakagami-m in NLoS, m = 1 is Rayleigh; averaged over the packet as the drone moves)
make it a draw; thermal noise gives the SNR; the
packet is lost below the spreading factor's demodulation floor; the SX1278 reports RSSI
and SNR at its register resolution.

The person does not move and the altitude is fixed, so the LoS flag and the mean power at
flight altitude are precomputed once as a map; a packet is then a bilinear lookup plus
random draws, which is what makes millions of packets per second possible.

Default parameters (433 MHz, LoRa air-to-ground): path-loss exponents of 2.0-2.5 in LoS
and ~3 in NLoS and log-normal shadowing of 3-8 dB are the ranges reported by published
LoRa air-to-ground measurement campaigns; we take n_LoS = 2.2, n_NLoS = 2.8. Air-to-ground
studies (Al-Hourani et al., "Modeling air-to-ground path loss for low altitude platforms
in urban environments", 2014, and ITU-R P.1410) fit the shadowing spread as falling
exponentially with the elevation angle, sigma(theta) = a exp(-b theta): the steeper the
ray, the less clutter it crosses. We take sigma = floor + (sigma_0 - floor) exp(-theta / 20 deg)
with sigma_0 = 5 / 7 dB at grazing and floors of 1.5 / 3 dB (LoS / NLoS), correlated over
d_c = 80 m of the receiver's path. TX +14 dBm is a typical SX1278 setting (max +20 dBm on PA_BOOST); 2.15 dBi
is a half-wave dipole; NF 6 dB is the datasheet's order for the LF port.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from sitl.world import lora
from sitl.world.grid import bilinear
from sitl.world.shadowing import ShadowField, exponential_field
from sitl.world.terrain import Terrain, knife_edge_loss_db, wavelength_m

#: the physical range of a radio knob: (low, high, whether low itself is allowed); a knob not
#: listed needs only be finite. ``RadioParams`` checks them, and the scenario loader too (naming
#: the file and the key), which also holds sf / bw_hz / cr / preamble / payload to the firmware's.
RADIO_RANGES: dict[str, tuple[float, float, bool]] = {
    "freq_mhz": (0.0, math.inf, False),
    "sf": (lora.SF_MIN, lora.SF_MAX, True),
    "bw_hz": (0.0, math.inf, False),
    "cr": (1, 4, True),
    "preamble_symbols": (6, 65535, True),
    "payload_bytes": (1, 255, True),
    "n_los": (0.0, math.inf, False),
    "n_nlos": (0.0, math.inf, False),
    "max_excess_loss_db": (0.0, math.inf, True),
    "sigma_los_db": (0.0, math.inf, True),
    "sigma_nlos_db": (0.0, math.inf, True),
    "sigma_floor_los_db": (0.0, math.inf, True),
    "sigma_floor_nlos_db": (0.0, math.inf, True),
    "sigma_elevation_deg": (0.0, math.inf, False),
    "decorrelation_m": (0.0, math.inf, False),
    "nakagami_m_nlos": (0.5, math.inf, True),
    "fading_samples_per_packet": (1.0, math.inf, True),
    "noise_figure_db": (0.0, math.inf, True),
    "snr_estimate_sigma_db": (0.0, math.inf, True),
    "antenna_height_m": (0.0, math.inf, True),
    "map_cell_m": (0.0, math.inf, True),
}


def radio_range_error(name: str, value) -> str | None:
    """Why ``value`` is no valid ``RadioParams.<name>`` (e.g. "is out of range (0.0, inf)"), or None."""
    if not math.isfinite(value):
        return "is not finite"
    lo, hi, lo_ok = RADIO_RANGES.get(name, (-math.inf, math.inf, True))
    if (value < lo if lo_ok else value <= lo) or value > hi:
        return f"is out of range {'[' if lo_ok else '('}{lo}, {hi}{']' if math.isfinite(hi) else ')'}"
    return None


@dataclass(frozen=True)
class RadioParams:
    """Every radio knob of a scenario, with published-order defaults (ranges: ``RADIO_RANGES``)."""

    freq_mhz: float = 433.0
    """carrier frequency"""
    tx_power_dbm: float = 14.0
    """node TX power"""
    tx_gain_dbi: float = 2.15
    """node antenna gain (half-wave dipole)"""
    rx_gain_dbi: float = 2.15
    """gateway antenna gain"""
    sf: int = 9
    """spreading factor 7..12"""
    bw_hz: float = 125e3
    """LoRa bandwidth"""
    cr: int = 1
    """coding rate index 1..4 = 4/5..4/8"""
    preamble_symbols: int = 8
    payload_bytes: int = 8
    """beacon payload length (the wire spec's beacon)"""
    n_los: float = 2.2
    """path-loss exponent with line of sight"""
    n_nlos: float = 2.8
    """path-loss exponent without line of sight"""
    max_excess_loss_db: float = 25.0
    """cap on knife-edge loss: walls scatter energy into the shadow"""
    sigma_los_db: float = 5.0
    """shadowing standard deviation in LoS at grazing elevation (0 deg)"""
    sigma_nlos_db: float = 7.0
    """shadowing standard deviation in NLoS at grazing elevation"""
    sigma_floor_los_db: float = 1.5
    """LoS shadowing standard deviation straight overhead (the limit at 90 deg)"""
    sigma_floor_nlos_db: float = 3.0
    """NLoS shadowing standard deviation straight overhead"""
    sigma_elevation_deg: float = 20.0
    """the shadowing spread falls towards its floor as exp(-elevation / this)"""
    decorrelation_m: float = 80.0
    """shadowing decorrelation distance along the receiver's path (exp(-1) correlation)"""
    rician_k_db: float = 6.0
    """Rician K-factor of LoS small-scale fading"""
    nakagami_m_nlos: float = 1.0
    """Nakagami m of NLoS fading (1 = Rayleigh)"""
    fading_samples_per_packet: float = 6.0
    """independent fades one packet's RSSI averages over (v x ToA / (lambda/2); 1 = a static receiver)"""
    noise_figure_db: float = 6.0
    """receiver noise figure"""
    snr_estimate_sigma_db: float = 0.5
    """spread of the chip's SNR estimate around the true SNR"""
    antenna_height_m: float = 1.0
    """node antenna above ground (a person lying or sitting)"""
    map_cell_m: float = 0.0
    """resolution of the precomputed map (0: twice the terrain cell, at least 20 m)"""

    def __post_init__(self) -> None:
        for f in fields(self):
            why = radio_range_error(f.name, getattr(self, f.name))
            if why:
                raise ValueError(f"RadioParams.{f.name} = {getattr(self, f.name)} {why}")

    @property
    def wavelength_m(self) -> float:
        return wavelength_m(self.freq_mhz)

    @property
    def noise_dbm(self) -> float:
        return lora.noise_floor_dbm(self.bw_hz, self.noise_figure_db)

    @property
    def demod_floor_db(self) -> float:
        return lora.demod_floor_db(self.sf)

    @property
    def pl0_db(self) -> float:
        """Free-space loss at the 1 m reference distance."""
        return 20.0 * math.log10(4.0 * math.pi / self.wavelength_m)

    @property
    def time_on_air_s(self) -> float:
        return lora.time_on_air_s(self.payload_bytes, self.sf, self.bw_hz, self.cr, self.preamble_symbols)

    @classmethod
    def field_names(cls) -> set[str]:
        return {f.name for f in fields(cls)}


@dataclass(frozen=True)
class PacketBatch:
    """One packet per queried position."""

    received: np.ndarray
    rssi_dbm: np.ndarray
    snr_db: np.ndarray
    pkt_rssi: np.ndarray
    """PktRssiValue register (0..255), -1 when lost"""
    pkt_snr: np.ndarray
    """PktSnrValue register (int8), 0 when lost"""
    prx_true_dbm: np.ndarray
    """signal power at the antenna port, after shadowing and fading"""
    los: np.ndarray


class Channel:
    """The channel from one ground transmitter to receivers at (mostly) one altitude."""

    def __init__(
        self,
        terrain: Terrain,
        tx_en_m,
        radio: RadioParams | None = None,
        altitude_m: float = 300.0,
        seed: int | np.random.SeedSequence | None = 0,
        loss_probability: float = 0.0,
    ):
        self.terrain = terrain
        self.radio = radio or RadioParams()
        tx_en = np.asarray(tx_en_m, dtype=float)[:2]
        ground = float(terrain.height_at(tx_en[0], tx_en[1]))
        self.tx_enu_m = np.array([tx_en[0], tx_en[1], ground + self.radio.antenna_height_m])
        self.altitude_m = float(altitude_m)
        self.loss_probability = float(loss_probability)
        rng = np.random.default_rng(seed)
        e_min, e_max, n_min, n_max = terrain.extent_m
        self.shadow: ShadowField = exponential_field(
            (e_min, e_max, n_min, n_max), self.radio.decorrelation_m, rng
        )
        cell = self.radio.map_cell_m or max(2.0 * terrain.cell_m, 20.0)
        self.map_cell_m = cell
        self.map_origin_en_m = (e_min, n_min)
        nx = int(np.floor((e_max - e_min) / cell)) + 1
        ny = int(np.floor((n_max - n_min) / cell)) + 1
        ge = e_min + cell * np.arange(nx)
        gn = n_min + cell * np.arange(ny)
        east, north = np.meshgrid(ge, gn)
        pts = np.stack([east.ravel(), north.ravel(), np.full(east.size, self.altitude_m)], axis=1)
        mean, nu = self._exact(pts)
        self.mean_map_dbm = mean.reshape(ny, nx)
        self.nu_map = nu.reshape(ny, nx)
        self.los_map = self.nu_map <= 0.0

    # ---------------------------------------------------------------- mean power

    def _exact(self, enu: np.ndarray, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
        """Mean power and worst-edge nu by ray marching (any altitude)."""
        enu = np.atleast_2d(enu)
        nu = np.empty(enu.shape[0])
        for i in range(0, enu.shape[0], chunk):
            nu[i : i + chunk] = self.terrain.fresnel_nu(
                self.tx_enu_m, enu[i : i + chunk], self.radio.wavelength_m, max_samples=192
            )
        return self._mean_from_nu(enu, nu), nu

    def _mean_from_nu(self, enu: np.ndarray, nu: np.ndarray, tx_enu_m: np.ndarray | None = None) -> np.ndarray:
        """Mean power at ``enu`` from the worst edge's ``nu``; from this channel's node, or from
        ``tx_enu_m`` (N, 3), one node per path (``scripts/channel_genie.py``'s hypotheses)."""
        r = self.radio
        tx = self.tx_enu_m if tx_enu_m is None else tx_enu_m
        d = np.maximum(np.linalg.norm(enu - tx, axis=1), 1.0)
        los = nu <= 0.0
        n = np.where(los, r.n_los, r.n_nlos)
        excess = np.minimum(knife_edge_loss_db(nu), r.max_excess_loss_db)
        pl = r.pl0_db + 10.0 * n * np.log10(d) + excess + self.terrain.extra_loss_db
        return r.tx_power_dbm + r.tx_gain_dbi + r.rx_gain_dbi - pl

    def _on_map(self, enu: np.ndarray) -> np.ndarray:
        ny, nx = self.mean_map_dbm.shape
        e0, n0 = self.map_origin_en_m
        c = self.map_cell_m
        return (
            (np.abs(enu[:, 2] - self.altitude_m) < 0.5)
            & (enu[:, 0] >= e0)
            & (enu[:, 0] <= e0 + (nx - 1) * c)
            & (enu[:, 1] >= n0)
            & (enu[:, 1] <= n0 + (ny - 1) * c)
        )

    def _lookup(self, grid: np.ndarray, east, north) -> np.ndarray:
        return bilinear(grid, self.map_origin_en_m, self.map_cell_m, east, north)

    def mean_and_los(self, drone_enu_m) -> tuple[np.ndarray, np.ndarray]:
        enu = np.atleast_2d(np.asarray(drone_enu_m, dtype=float))
        on = self._on_map(enu)
        mean = np.empty(enu.shape[0])
        los = np.empty(enu.shape[0], dtype=bool)
        if on.any():
            e, n = enu[on, 0], enu[on, 1]
            nu = self._lookup(self.nu_map, e, n)
            los[on] = nu <= 0.0
            # interpolate the path-loss part in the map, but recompute the distance term
            # exactly so the mean power is smooth in the distance near the transmitter
            mean[on] = self._lookup(self.mean_map_dbm, e, n)
            near = on.copy()
            near[on] = np.hypot(e - self.tx_enu_m[0], n - self.tx_enu_m[1]) < 4.0 * self.map_cell_m
            if near.any():
                m2, nu2 = self._exact(enu[near])
                mean[near] = m2
                los[near] = nu2 <= 0.0
        off = ~on
        if off.any():
            m, nu = self._exact(enu[off])
            mean[off] = m
            los[off] = nu <= 0.0
        return mean, los

    def mean_power_dbm(self, drone_enu_m) -> np.ndarray:
        """Mean received power (path loss, diffraction, gains; no shadowing or fading)."""
        return self.mean_and_los(drone_enu_m)[0]

    def los(self, drone_enu_m) -> np.ndarray:
        return self.mean_and_los(drone_enu_m)[1]

    def shadowing_db(self, drone_enu_m, los=None) -> np.ndarray:
        enu = np.atleast_2d(np.asarray(drone_enu_m, dtype=float))
        if los is None:
            los = self.los(enu)
        rel = enu - self.tx_enu_m
        elev = np.degrees(np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])))
        return self.shadow.at(enu[:, 0], enu[:, 1]) * self.shadowing_sigma_db(elev, los)

    def shadowing_sigma_db(self, elevation_deg, los) -> np.ndarray:
        """Shadowing standard deviation at an elevation angle (degrees, seen from the node)."""
        r = self.radio
        s0 = np.where(los, r.sigma_los_db, r.sigma_nlos_db)
        fl = np.where(los, r.sigma_floor_los_db, r.sigma_floor_nlos_db)
        decay = np.exp(-np.maximum(np.asarray(elevation_deg, dtype=float), 0.0) / r.sigma_elevation_deg)
        return fl + (s0 - fl) * decay

    # ---------------------------------------------------------------- packets

    def fading_db(self, los: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Per-packet small-scale power fading, unit mean power, in dB.

        Each packet's RSSI is the chip's average over the packet, during which the drone
        moves v x ToA (2.5 m at 20 m/s, about seven half-wavelengths at 433 MHz), so it sees
        ``fading_samples_per_packet`` independent fades. LoS Rician fading is represented by
        its Nakagami match m = (K+1)^2 / (2K+1); averaging N independent Nakagami-m powers
        gives a Gamma(mN, 1/(mN)) power, one draw per packet.
        """
        r = self.radio
        k = 10.0 ** (r.rician_k_db / 10.0)
        m_los = (k + 1.0) ** 2 / (2.0 * k + 1.0)
        m = np.where(los, m_los, r.nakagami_m_nlos) * max(r.fading_samples_per_packet, 1.0)
        power = rng.gamma(m, 1.0 / m)
        return 10.0 * np.log10(np.maximum(power, 1e-12))

    def sample(self, drone_enu_m, rng: np.random.Generator, extra_loss_probability: float = 0.0) -> PacketBatch:
        """One beacon heard at each drone position."""
        enu = np.atleast_2d(np.asarray(drone_enu_m, dtype=float))
        if not np.isfinite(enu).all():
            bad = enu[~np.isfinite(enu).all(axis=1)][0]
            raise ValueError(f"Channel.sample: drone position must be finite (east, north, up m), got {bad.tolist()}")
        mean, los = self.mean_and_los(enu)
        r = self.radio
        signal = mean + self.shadowing_db(enu, los) + self.fading_db(los, rng)
        noise = r.noise_dbm
        snr_true = signal - noise
        snr_est = snr_true + r.snr_estimate_sigma_db * rng.standard_normal(enu.shape[0])
        p_drop = 1.0 - (1.0 - self.loss_probability) * (1.0 - extra_loss_probability)
        dropped = rng.random(enu.shape[0]) < p_drop if p_drop > 0 else np.zeros(enu.shape[0], dtype=bool)
        received = (snr_true >= r.demod_floor_db) & ~dropped
        pkt_rssi, pkt_snr = lora.sx1278_pkt_registers(lora.total_power_dbm(signal, noise), snr_est)
        rssi, snr = lora.sx1278_rssi_snr(pkt_rssi, pkt_snr)
        return PacketBatch(
            received=received,
            rssi_dbm=np.where(received, rssi, np.nan),
            snr_db=np.where(received, snr, np.nan),
            pkt_rssi=np.where(received, pkt_rssi, -1),
            pkt_snr=np.where(received, pkt_snr, 0),
            prx_true_dbm=signal,
            los=los,
        )
