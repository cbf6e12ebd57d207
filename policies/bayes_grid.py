"""The likelihood grid of the Bayesian localiser: person position x radio parameters.

Model, for a drone at horizontal position p and altitude z and a person at cell c:

    x_t = P_rx,t + 10 n log10 d_t(c)  =  P0 + e_t,      d_t(c) = |(p_t, z) - (c, 0)|

with the reference power P0 (dBm at 1 m) unknown, the path-loss exponent n on a grid,
and e_t a Student-t error (nu = 4) whose scale sigma is on a grid: the heavy tail absorbs
NLoS outliers and fading dips. P0 is integrated out sequentially: each received report is
scored by its *predictive* density given the running mean of the earlier x's (with a weak
prior at the nominal free-space P0), so the sum of scores is the marginal likelihood by
the chain rule, and it needs only a running sum per (n, cell). A lost beacon scores
log(eps + (1 - eps) Phi((floor - mu) / sigma)) and a received one adds
log((1 - eps)(1 - Phi(...))): a cell that predicts power under the demodulation floor is
unlikely to be heard at all. Scores are tempered (x lambda) because consecutive slots
are 40 m apart and the shadowing is correlated over ~80 m.

The grid is rebuilt finer around the posterior (coarse-to-fine) by interpolating the
coarse state at the fine cells (no replay of the history, so no decision pays for it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

LN10 = math.log(10.0)


@dataclass(frozen=True)
class BayesParams:
    """Knobs of the localiser (tuned on canyon and plain only)."""

    exponents: tuple[float, ...] = (2.0, 2.25, 2.6)
    """path-loss exponent grid"""
    sigmas_db: tuple[float, ...] = (5.5,)
    """error scale grid, dB"""
    t_dof: float = 4.0
    """Student-t degrees of freedom of the error"""
    los_prior_sd_db: float = 3.0
    """spread of the prior on the LoS reference power around the nominal free-space value"""
    nlos_offset_db: float = 15.0
    """prior mean of the NLoS reference power: this far below the nominal"""
    nlos_prior_sd_db: float = 10.0
    nlos_extra_exponent: float = 0.6
    """the NLoS path-loss exponent is the LoS one plus this"""
    los_fraction: float = 0.5
    """prior probability that a report came over line of sight"""
    temper: float = 0.5
    """likelihood tempering for correlated shadowing"""
    loss_eps: float = 0.2
    """assumed probability that a beacon is dropped regardless of power"""
    max_cells: int = 1600
    """cells of the coarse grid over the search area"""
    fine_cells_side: int = 25
    """cells per side of a refined grid"""
    min_cell_m: float = 20.0
    """finest cell"""


class LikelihoodGrid:
    """Scores over (sigma, exponent, cell) for one set of cell centres.

    Each report is LoS or NLoS with its own reference power (NLoS: knife-edge and
    scattering losses on top of the path loss); the class is unknown, so a report is
    scored by the two-component predictive mixture and the two running means are
    updated with its responsibilities (online EM).
    """

    def __init__(self, east_m: np.ndarray, north_m: np.ndarray, inside: np.ndarray, cell_m: float,
                 shape: tuple[int, int], params: BayesParams, p0_nominal_dbm: float, floor_dbm: float,
                 altitude_m: float):
        self.e = east_m.ravel()
        self.n = north_m.ravel()
        self.inside = inside.ravel()
        self.cell_m = float(cell_m)
        self.shape = shape
        self.p = params
        self.alt2 = altitude_m ** 2
        self.floor_dbm = floor_dbm
        k, s, c = len(params.exponents), len(params.sigmas_db), self.e.size
        self.nk10 = 10.0 * np.asarray(params.exponents)[:, None]  # (K, 1)
        sig = np.asarray(params.sigmas_db)
        self.var = (sig ** 2)[:, None, None]  # (S, 1, 1)
        self.sig_mid = float(np.sqrt((sig ** 2).mean()))
        w_l = (self.sig_mid / params.los_prior_sd_db) ** 2
        w_n = (self.sig_mid / params.nlos_prior_sd_db) ** 2
        # running (weight, weighted sum) of x per class
        self.w = [np.full((k, c), w_l), np.full((k, c), w_n)]
        self.sx = [np.full((k, c), w_l * p0_nominal_dbm),
                   np.full((k, c), w_n * (p0_nominal_dbm - params.nlos_offset_db))]
        self.pi_l = params.los_fraction
        self.log_pi = (math.log(params.los_fraction), math.log(1.0 - params.los_fraction))
        self.var_s = [float(v) for v in sig ** 2]
        self.logvar_s = [math.log(v) for v in self.var_s]
        self.score = np.zeros((s, k, c))
        self.log_miss = np.zeros(c)
        self.replayed = 0
        """how many history entries this grid has absorbed"""

    # -- updates ---------------------------------------------------------------------------------
    def absorb(self, pe: np.ndarray, pn: np.ndarray, prx: np.ndarray, received: np.ndarray) -> None:
        """Add reports in order."""
        for i in range(len(pe)):
            self.absorb_one(float(pe[i]), float(pn[i]), float(prx[i]), bool(received[i]))

    def absorb_one(self, pe: float, pn: float, prx: float, received: bool) -> None:
        p = self.p
        d2 = (self.e - pe) ** 2 + (self.n - pn) ** 2 + self.alt2
        logd = 0.5 * np.log10(d2)
        a = self.nk10 * logd  # (K, C): 10 n log10 d, LoS
        a_n = a + (10.0 * p.nlos_extra_exponent) * logd  # NLoS: steeper
        m_l = self.sx[0] / self.w[0]
        m_n = self.sx[1] / self.w[1]
        # detection probability against the floor, both classes (logistic approximation of Phi)
        k = 1.702 / self.sig_mid
        phi_l = 1.0 / (1.0 + np.exp(k * (m_l - a - self.floor_dbm)))
        phi_n = 1.0 / (1.0 + np.exp(k * (m_n - a_n - self.floor_dbm)))
        pl = self.pi_l
        p_lost = p.loss_eps + (1.0 - p.loss_eps) * (pl * phi_l + (1.0 - pl) * phi_n)
        self.replayed += 1
        if not received:
            self.score += np.log(p_lost)
            return
        x = prx + a
        x_n = prx + a_n
        half = 0.5 * (p.t_dof + 1.0)
        infl_l = 1.0 + 1.0 / self.w[0]
        infl_n = 1.0 + 1.0 / self.w[1]
        u_l = (x - m_l) ** 2 / infl_l  # (K, C)
        u_n = (x_n - m_n) ** 2 / infl_n
        base = np.log1p(-np.minimum(p_lost, 1.0 - 1e-9))
        cl = self.log_pi[0] - 0.5 * np.log(infl_l)
        cn = self.log_pi[1] - 0.5 * np.log(infl_n)
        diff_sum = 0.0
        for i, (var, lvar) in enumerate(zip(self.var_s, self.logvar_s, strict=True)):
            lt_l = cl - half * np.log1p(u_l * (1.0 / (p.t_dof * var)))
            lt_n = cn - half * np.log1p(u_n * (1.0 / (p.t_dof * var)))
            hi = np.maximum(lt_l, lt_n)
            dd = lt_l - lt_n
            self.score[i] += hi + np.log1p(np.exp(-np.abs(dd))) - 0.5 * lvar + base
            diff_sum = diff_sum + dd
        # responsibilities at the scale-averaged component scores (online EM)
        resp_l = 1.0 / (1.0 + np.exp(np.clip(-diff_sum / len(self.var_s), -50.0, 50.0)))
        self.w[0] += resp_l
        self.sx[0] += resp_l * x
        self.w[1] += 1.0 - resp_l
        self.sx[1] += (1.0 - resp_l) * x_n

    def inherit(self, coarse: LikelihoodGrid) -> None:
        """Start from a coarser grid's state, bilinearly interpolated at this grid's cells.

        The log-likelihood and the running means are smooth at the coarse scale away from
        the drone's track, so the refined grid needs no replay of the history; the reports
        that follow are scored exactly on the fine cells.
        """
        side_y, side_x = coarse.shape
        fx = np.clip((self.e - coarse.e[0]) / coarse.cell_m, 0.0, side_x - 1.000001)
        fy = np.clip((self.n - coarse.n[0]) / coarse.cell_m, 0.0, side_y - 1.000001)
        ix, iy = fx.astype(np.intp), fy.astype(np.intp)
        tx, ty = fx - ix, fy - iy
        i00, i01 = iy * side_x + ix, iy * side_x + ix + 1
        i10, i11 = (iy + 1) * side_x + ix, (iy + 1) * side_x + ix + 1
        w00, w01, w10, w11 = (1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty

        def lerp(a: np.ndarray) -> np.ndarray:
            return a[..., i00] * w00 + a[..., i01] * w01 + a[..., i10] * w10 + a[..., i11] * w11

        self.w = [lerp(coarse.w[0]), lerp(coarse.w[1])]
        self.sx = [lerp(coarse.sx[0]), lerp(coarse.sx[1])]
        self.score = lerp(coarse.score)
        self.replayed = coarse.replayed

    def miss(self, east_m: float, north_m: float, radius_m: float, log_factor: float) -> None:
        """A look at (east, north) found nobody within ``radius_m``: each cell keeps its mass
        outside the look's disc and ``exp(log_factor)`` of the part inside (the covered
        fraction of the cell is measured on a 5 x 5 sub-grid, so a coarse cell larger than
        the disc is only dented)."""
        reach = radius_m + 0.75 * self.cell_m
        cand = np.flatnonzero(np.hypot(self.e - east_m, self.n - north_m) <= reach)
        if not cand.size:
            return
        sub = (np.arange(5) - 2.0) / 5.0 * self.cell_m
        se = self.e[cand, None, None] + sub[None, None, :]
        sn = self.n[cand, None, None] + sub[None, :, None]
        frac = (np.hypot(se - east_m, sn - north_m) <= radius_m).mean(axis=(1, 2))
        keep = 1.0 - frac * (1.0 - math.exp(log_factor))
        self.log_miss[cand] += np.log(np.maximum(keep, 1e-12))

    # -- posterior -------------------------------------------------------------------------------
    def position_posterior(self) -> np.ndarray:
        """p(cell) over this grid, normalised; zero outside the search area."""
        lp = self.p.temper * self.score  # (S, K, C)
        m = lp.max(axis=(0, 1))
        lc = m + np.log(np.exp(lp - m).sum(axis=(0, 1))) + self.log_miss
        lc = np.where(self.inside, lc, -np.inf)
        lc -= lc.max()
        w = np.exp(lc)
        return w / w.sum()

    def radio_posterior(self, w_pos: np.ndarray) -> tuple[float, float, float]:
        """Posterior-mean (LoS P0, n, sigma) at the position posterior ``w_pos``."""
        lp = self.p.temper * self.score
        lp = lp - lp.max(axis=(0, 1), keepdims=True)
        w = np.exp(lp)
        w /= w.sum(axis=(0, 1), keepdims=True)
        w = w * w_pos[None, None]
        n = float((w.sum(axis=0) * self.nk10 / 10.0).sum())
        sig = float((w.sum(axis=(1, 2)) * np.asarray(self.p.sigmas_db)).sum())
        p0 = float((w.sum(axis=0) * (self.sx[0] / self.w[0])).sum())
        return p0, n, sig


def square_grid(center_en_m: tuple[float, float], half_span_m: float, cell_m: float,
                fence_center_en_m: tuple[float, float], fence_radius_m: float):
    """Cell centres of a square grid clipped to the search circle: (east, north, inside, shape)."""
    side = int(math.ceil(2.0 * half_span_m / cell_m)) + 1
    off = (np.arange(side) - (side - 1) / 2.0) * cell_m
    east, north = np.meshgrid(center_en_m[0] + off, center_en_m[1] + off)
    inside = np.hypot(east - fence_center_en_m[0], north - fence_center_en_m[1]) <= fence_radius_m + 0.5 * cell_m
    return east, north, inside, (side, side)


def box_sum(p2d: np.ndarray, half: int) -> np.ndarray:
    """Sum of ``p2d`` over the (2 half + 1)^2 box around every cell (zero padding)."""
    if half <= 0:
        return p2d
    pad = np.pad(p2d, ((half + 1, half), (half + 1, half)))
    c = pad.cumsum(0).cumsum(1)
    k = 2 * half + 1
    return c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]
