"""The likelihood grid of the Bayesian localiser: person position x radio parameters.

Model, for a drone at horizontal position p_t and altitude z and a person at cell c:

    P_rx,t = P0 - 10 n log10 d_t(c) - L_t(c) + sigma_t(c) z_t + f_t,   d_t(c) = |(p_t, z) - (c, h_c)|

(h_c: the node's antenna, 1 m above the cell's ground where there is a height map, else 0)

* P0, the reference power (dBm at 1 m), is unknown, with a prior at the nominal
  free-space value; the path-loss exponent n is on a small grid.
* L_t(c) is the terrain's share: with a height map (``SearchContext.terrain``, a public
  DEM in the field) the Fresnel-nu of the ray from the cell to the drone, sampled at up to
  2 x 2 points inside the cell (more where ``terrain_steep_m`` finds its ground rough), gives
  the fraction of the cell in view (the prior of the LoS / NLoS mixture; under each cell's
  posterior over which of its points the person is at, ``los_point_renew``) and the knife-edge
  loss J(nu) of the hidden part (ITU-R P.526, capped like the walls' scattering), so a cell
  behind a canyon wall predicts a weak report and a cell in view a strong one, whatever the
  shadowing does. Without a map the
  NLoS component is a fixed 15 dB weaker and the mixture is 50 / 50.
* sigma_t(c) z_t is the shadowing: z a unit AR(1) process along the drone's path
  (rho = exp(-step / d_c), Gudmundson), sigma following the published air-to-ground form,
  falling with the elevation angle of the drone seen from the cell (floor + (sigma_0 -
  floor) exp(-theta / 20 deg), LoS and NLoS apart; the scale is on a grid). Steep reports
  are trusted more, which is what resolves the last few hundred metres.
* f_t is what is independent from report to report: fading and the 1 dB rounding.

Per (scale, n, cell) a two-state Kalman filter over [P0, z] integrates out P0 and the
shadowing exactly for a Gaussian model, so the sum of the one-step predictive log
densities is the marginal likelihood (chain rule) and correlated reports are not counted
twice. The predictive density is a Student-t (nu = 4) for NLoS outliers and fading dips,
and the update clips the innovation at 2.5 sigma. A lost beacon scores log(eps + (1 -
eps) Phi((floor - mu) / s)) and a received one adds log(1 - that): a cell that predicts
power under the demodulation floor is unlikely to be heard at all. The dropout rate eps
is not known either: a few rates are weighed by the reports and summed out
(``loss_eps_alternatives``), so a beacon lost nine times in ten is read as dropouts, not as
a person out of range. The posterior is
tempered (x lambda) because the model is still approximate (cells, sub-cell LoS); over flat
ground with its own lambda (``temper_flat``).

The grid is rebuilt finer around the posterior (coarse-to-fine) by interpolating the
coarse state at the fine cells (no replay of the history, so no decision pays for it).
"""

from __future__ import annotations

import math

import numpy as np

from policies.bayes_cells import disc_share
from policies.bayes_field import FlownGroundField
from policies.bayes_losses import LostBeacons
from policies.bayes_params import BayesParams
from policies.bayes_place import GroundPrior
from policies.bayes_points import PointPosterior
from policies.bayes_predict import Predictions
from policies.bayes_samples import CellSamples
from sitl.world.terrain import knife_edge_loss_db

PREPARED_RAYS_M = 5.0
"""how far a report may be from the point its terms were prepared for ahead (``prepare_report``):
the rays start at the ground and end 300 m up, so a few metres at the drone's end move a ray by
a fraction of a metre where walls stand, well inside the first Fresnel zone (about 8 m 100 m from
the ground end of a 1 km ray at 433 MHz), and the path loss over the 300 m or more to any cell
by under 0.15 dB"""

LN10 = math.log(10.0)


class LikelihoodGrid(CellSamples, GroundPrior, LostBeacons, PointPosterior, Predictions):
    """Scores and filter states over (sigma scale, exponent, cell) for one set of cells.

    Each report is LoS or NLoS (NLoS: steeper, plus the knife-edge loss); the class is
    unknown, so a report is scored by the two-component predictive mixture and the state
    is updated by both classes' Kalman updates weighted by their responsibilities.
    """

    def __init__(self, east_m: np.ndarray, north_m: np.ndarray, inside: np.ndarray, cell_m: float,
                 shape: tuple[int, int], params: BayesParams, p0_nominal_dbm: float, floor_dbm: float,
                 altitude_m: float, terrain=None, wavelength_m: float = 0.692,
                 temper: float | None = None):
        self.e = east_m.ravel()
        self.n = north_m.ravel()
        self.inside = inside.ravel()
        self.cell_m = float(cell_m)
        self.shape = shape
        self.p = params
        self.alt2 = altitude_m ** 2
        self.altitude_m = float(altitude_m)
        self.floor_dbm = floor_dbm
        self.terrain = terrain if params.use_terrain else None
        self.wavelength_m = float(wavelength_m)
        self._report_ready: tuple[float, float, tuple] | None = None
        """(east, north, ``_report_terms`` there) prepared ahead of a report (``prepare_report``)"""
        self._fan = None
        """the map's prepared rays from this grid's sample points (``Terrain.fresnel_fan``), if it offers them"""
        self._make_fan = getattr(self.terrain, "fresnel_fan", None)
        """the map's ``fresnel_fan``, or None for a map with only ``height_at`` / ``fresnel_nu``"""
        self.ground_c = None if self.terrain is None else \
            np.asarray(self.terrain.height_at(self.e, self.n), dtype=float)
        """the map's ground height at each cell's centre (the planner's rays start there)"""
        self.flat_terrain = self.terrain is not None and float(np.ptp(self.ground_c)) < params.terrain_flat_m
        """a height map whose relief over these cells is under ``terrain_flat_m``"""
        self.temper = params.temper if temper is None else float(temper)
        """the weight of each report's log-likelihood in this grid's posterior (``params.temper``
        unless given; the policy sets it over flat ground, ``BayesPolicy._flat_tempering``)"""
        if self.terrain is not None:
            self._place_samples(params)
            # the same question every slot from the same points: prepared once where the map
            # offers it (a map with only height_at / fresnel_nu is asked the general way)
            if self._make_fan is not None:
                self._fan = self._make_fan(self.tx_cells, self.altitude_m, self.wavelength_m,
                                           samples=params.terrain_samples, geometric_from_m=5.0)
        self._set_vertical()
        k, s, c = len(params.exponents), len(params.sigma_scales), self.e.size
        self.nk10 = 10.0 * np.asarray(params.exponents)[None, :, None]  # (1, K, 1)
        self.scales = np.asarray(params.sigma_scales, dtype=float)[:, None, None]  # (S, 1, 1)
        self.nlos_offset = 0.0 if self.terrain is not None else params.nlos_offset_db
        # per (scale, exponent, cell): Kalman state of [P0, z], z the unit shadowing
        shape3 = (s, k, c)
        self.m0 = np.full(shape3, float(p0_nominal_dbm))
        self.mz = np.zeros(shape3)
        self.p00 = np.full(shape3, params.los_prior_sd_db ** 2)
        self.p0z = np.zeros(shape3)
        self.pzz = np.ones(shape3)
        self.pi_l = params.los_fraction
        self.score = np.zeros(shape3)
        """each hypothesis's log-likelihood of the reports so far (untempered), with a beacon
        dropped regardless of power at the rate ``loss_eps``"""
        self._eps: np.ndarray | None = None
        """``loss_eps_alternatives`` as (M, 1, 1, 1), or None. The rate is then summed out:
        the posterior reads ``score + loss_term``, the log of the prior-weighted sum over the
        rates of each one's likelihood ratio to ``loss_eps``'s (``rate_kept``, ``rate_lost``;
        ``loss_eps``'s own is 1), None until a beacon is lost (a term the same for every
        hypothesis changes no posterior, so a search with every beacon heard is scored to the
        bit as with ``loss_eps`` alone)"""
        self.loss_term: np.ndarray | None = None
        if params.loss_eps_alternatives:
            alt = np.asarray(params.loss_eps_alternatives, dtype=float)
            self._eps = alt[:, None, None, None]
            share = params.loss_eps_alternatives_prior
            self.rate_kept = np.log(share / alt.size / (1.0 - share)) + np.zeros(alt.size)
            """per alternative rate: its log prior odds to ``loss_eps``, plus log((1 - rate) /
            (1 - loss_eps)) for every report received"""
            self.rate_lost = np.zeros((alt.size, *shape3))
            """per alternative rate, the sum over the lost beacons of its log likelihood ratio
            to ``loss_eps``'s"""
        w = np.ones(k) if params.exponent_prior is None else np.asarray(params.exponent_prior, dtype=float)
        self.log_prior = np.log(w / w.sum())[None, :, None]
        """(1, K, 1): the exponent prior, added to the tempered scores (a prior is not tempered)"""
        self.log_miss = np.zeros(c)
        self.log_place = np.zeros(c)
        """the log prior of the person being in each cell (``set_place_prior``; 0: uniform)"""
        self.field: FlownGroundField | None = None
        """the Gaussian process over the flown ground (``field_cell_m``), or None"""
        self.center_en_m: tuple[float, float] | None = None
        """the position posterior's mean, as of its last computation"""
        self.replayed = 0
        """how many history entries this grid has absorbed"""
        self.prev_pos: tuple[float, float] | None = None
        self.preq_tempers: np.ndarray | None = None
        """temperings whose prequential log score this grid keeps (``track_tempers``), or None"""
        self.preq_score: np.ndarray | None = None
        """per tempering in ``preq_tempers``: the sum over the reports absorbed since of the log
        density of each under this grid's posterior at that tempering given the reports before it"""
        self.sub_post: np.ndarray | None = None
        """(S, K, LoS sample points): per hypothesis, each cell's posterior over which of its
        LoS sample points the person is at (``los_point_renew`` under 1), from the first report;
        None without it (or a map), before it, or where every cell has one point"""

    # -- updates ---------------------------------------------------------------------------------
    def absorb(self, pe: np.ndarray, pn: np.ndarray, prx: np.ndarray, received: np.ndarray) -> None:
        """Add reports in order."""
        for i in range(len(pe)):
            self.absorb_one(float(pe[i]), float(pn[i]), float(prx[i]), bool(received[i]))

    def prepare_report(self, pe: float, pn: float) -> None:
        """Work out now all of a report expected from (east, north) that does not depend on
        its value (``_report_terms``: its terrain rays, path losses and predictions): the
        search's first report, from the start, which ``reset`` knows before it arrives, while
        this grid has absorbed nothing. The next report, if taken within ``PREPARED_RAYS_M``
        of that point, uses them; any other works out its own."""
        if self.prev_pos is not None:
            raise ValueError("prepare_report: only ahead of a grid's first report")
        self._report_ready = (float(pe), float(pn), self._report_terms(pe, pn))

    def _report_terms(self, pe: float, pn: float) -> tuple:
        """What a report from (east, north) is scored and filtered with before its value is
        known: (the shadowing state carried to there, 10 n log10 d, the LoS and NLoS
        predictions, variances and spreads, the log LoS and NLoS priors, the chance of a
        lost beacon); the grid itself is left as it is (``absorb_one`` takes them)."""
        p = self.p
        d2 = (self.e - pe) ** 2 + (self.n - pn) ** 2 + self.v2
        logd = 0.5 * np.log10(d2)
        a_l = self.nk10 * logd  # (1, K, C): 10 n log10 d
        terr = self._terrain_excess(pe, pn)
        inview = None
        if terr is not None:
            excess, los_frac, inview = terr
            if self.sub_post is not None:  # the share in view where the person likely is in the cell
                los_frac = np.add.reduceat(self._point_prior() * inview, self.sub_starts, axis=-1)
            pl = (1.0 - p.terrain_los_prior) + (2.0 * p.terrain_los_prior - 1.0) * los_frac
        else:
            excess, pl = self.nlos_offset, np.full(self.e.size, self.pi_l)
        a_n = self._nlos_loss(a_l, logd, excess)
        s_l, s_n = self._sigmas(d2, self.v2)
        s_l = s_l * self.scales  # (S, 1, C)
        s_n = s_n * self.scales
        # the shadowing state carried to the new position: AR(1) along the drone's path
        mz, p0z, pzz = self.mz, self.p0z, self.pzz
        if self.prev_pos is not None:
            step = math.hypot(pe - self.prev_pos[0], pn - self.prev_pos[1])
            rho = math.exp(-step / p.decorrelation_m)
            mz, p0z, pzz = mz * rho, p0z * rho, rho ** 2 * pzz + (1.0 - rho ** 2)
        f2 = p.fading_db ** 2
        pred, var, sig = [], [], []
        for a, sg in ((a_l, s_l), (a_n, s_n)):
            pred.append(self.m0 - a + sg * mz)
            var.append(self.p00 + 2.0 * sg * p0z + sg ** 2 * pzz + f2)
            sig.append(sg)
        # detection against the floor, both classes (logistic approximation of Phi)
        phi = [1.0 / (1.0 + np.exp(np.clip(1.702 * (pr - self.floor_dbm) / np.sqrt(v), -50.0, 50.0)))
               for pr, v in zip(pred, var, strict=True)]
        under = pl * phi[0] + (1.0 - pl) * phi[1]  # the power under the floor
        p_lost = p.loss_eps + (1.0 - p.loss_eps) * under
        return (mz, p0z, pzz), a_l, pred, var, sig, (np.log(pl), np.log1p(-pl)), p_lost, under, (phi, inview)

    def _terrain_excess(self, pe: float, pn: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(knife-edge loss of the hidden part, dB; LoS fraction) of every cell seen from the
        drone, and whether each LoS sample point is in view."""
        if self.terrain is None:
            return None
        # the map's heights share the flight altitude's datum (as in the simulator); with one
        # sample per cell a clear path's nu is used only as "in view" (its cell's NLoS loss is
        # then the unseen default), so the fan may skip the paths it proves clear
        nu = self._fan.nu(pe, pn, exact_clear=self.sub_k2 != 1) if self._fan is not None else \
            self._general_nu(self.tx_cells, pe, pn)
        loss = np.minimum(knife_edge_loss_db(nu), self.p.terrain_max_excess_db)
        if self.sub_w is not None:  # the samples weighed by where the person is likelier (low ground)
            frac = np.bincount(self.sub_owner, weights=self.sub_w * (nu <= 0.0), minlength=self.e.size)
            loss_w = np.bincount(self.sub_owner, weights=self.sub_w * loss, minlength=self.e.size)
            return self._hidden_excess(frac, loss_w), np.minimum(frac, 1.0), nu <= 0.0
        if self.sub_k2 is not None:
            frac = (nu <= 0.0).reshape(-1, self.sub_k2).mean(axis=1)
            loss = loss.reshape(-1, self.sub_k2).sum(axis=1)
        else:  # cells sampled at different densities (``terrain_steep_m``)
            frac = np.bincount(self.sub_owner, weights=nu <= 0.0, minlength=self.e.size) / self.sub_n
            loss = np.bincount(self.sub_owner, weights=loss, minlength=self.e.size)
        hidden = np.maximum(1.0 - frac, 1e-9) * self.sub_n
        # a cell whose samples are all in view may still hide the person in a gully the
        # samples missed: its NLoS component then carries a typical wall's loss
        excess = np.where(frac < 1.0, loss / hidden, self.p.terrain_unseen_excess_db)
        return excess, frac, nu <= 0.0

    def _general_nu(self, tx: np.ndarray, pe: float, pn: float) -> np.ndarray:
        """Fresnel nu from ``tx`` (N, 3) to the drone at (pe, pn) through the documented map
        interface (``fresnel_nu``), for a map without ``fresnel_fan``."""
        return self.terrain.fresnel_nu(tx, np.array([[pe, pn, self.altitude_m]]), self.wavelength_m,
                                       max_samples=self.p.terrain_samples, geometric_from_m=5.0)

    def _nlos_loss(self, a_los: np.ndarray, logd: np.ndarray, excess) -> np.ndarray:
        """NLoS path loss from the LoS one (10 n log10 d): steeper, plus the diffraction excess."""
        return a_los + (10.0 * self.p.nlos_extra_exponent) * logd + excess

    def _set_vertical(self) -> None:
        """``v2``: the squared height of the drone above each cell's node antenna. With a map
        (``node_height_from_map``) the antenna stands 1 m above the cell's ground, averaged over
        its LoS sample points by their weights (where in the cell the person likelier is: the
        floor's, in a canyon cell), as the world places the node; without a map (or with the
        option off) the flight altitude above every cell."""
        v = np.full(self.e.size, self.altitude_m)
        if self.terrain is not None and self.p.node_height_from_map:
            w = self.sub_w if self.sub_w is not None else 1.0 / self.sub_n[self.sub_owner]
            node_z = np.bincount(self.sub_owner, weights=w * self.tx_cells[:, 2], minlength=self.e.size)
            v = np.maximum(self.altitude_m - node_z, 1.0)
        self.v2 = v ** 2

    def _sigmas(self, d2: np.ndarray, v2) -> tuple[np.ndarray, np.ndarray]:
        """Shadowing spread of a report at every cell, LoS and NLoS (elevation profile), dB:
        ``d2`` the squared distance to the drone, ``v2`` its squared height above the node."""
        p = self.p
        elev = np.degrees(np.arctan2(np.sqrt(v2), np.sqrt(np.maximum(d2 - v2, 0.0))))
        decay = np.exp(-elev / p.sigma_elevation_deg)
        s_l = p.sigma_los_db[1] + (p.sigma_los_db[0] - p.sigma_los_db[1]) * decay
        s_n = p.sigma_nlos_db[1] + (p.sigma_nlos_db[0] - p.sigma_nlos_db[1]) * decay
        return s_l, s_n

    def track_tempers(self, tempers) -> None:
        """Keep, from the next report on, the prequential log score of this grid's posterior at
        each of ``tempers`` (``preq_score``): which weight of the reports predicts them best."""
        self.preq_tempers = np.asarray(tempers, dtype=float)
        self.preq_score = np.zeros(self.preq_tempers.size)

    def absorb_one(self, pe: float, pn: float, prx: float, received: bool) -> None:
        """Add one report (a lost beacon with ``received`` False)."""
        if self.preq_tempers is None:
            self._absorb_one(pe, pn, prx, received)
            return
        before = self._scores().copy()
        base = self.log_prior + np.where(self.inside, self.log_miss + self.log_place, -np.inf)
        self._absorb_one(pe, pn, prx, received)
        gain = self._scores() - before  # per hypothesis: the report's log density given the ones before
        top = float(np.max(gain))
        density = np.exp(gain - top)  # (the same for every tempering)
        for i, lam in enumerate(self.preq_tempers):
            lp = lam * before + base
            w = np.exp(lp - lp.max())
            self.preq_score[i] += top + math.log(float((w * density).sum()) / float(w.sum()))

    def _absorb_one(self, pe: float, pn: float, prx: float, received: bool) -> None:
        p = self.p
        ready, self._report_ready = self._report_ready, None
        if ready is not None and math.hypot(pe - ready[0], pn - ready[1]) <= PREPARED_RAYS_M:
            terms = ready[2]
        else:
            terms = self._report_terms(pe, pn)
        (self.mz, self.p0z, self.pzz), a_l, pred, var, sig, log_pl, p_lost, under, (phi, inview) = terms
        if inview is not None and self.sub_post is None:
            self._start_points(inview)
        self.prev_pos = (pe, pn)
        self.replayed += 1
        fld = self.field
        if fld is not None and fld.full:
            self.field = fld = None  # full: the AR(1) filter goes on from the scores as they are
        if not received:
            if fld is not None:
                fld.score0 += np.log(p_lost)
                self.score = self._field_score()
            else:
                self.score += np.log(p_lost)
            e = self._mean_rate() if self.sub_post is not None else None  # (before this report's terms)
            if self._eps is not None:
                self.rate_lost += np.log(self._eps + (1.0 - self._eps) * under) - np.log(p_lost)
                self._sum_rates()
            if p.lost_censored_update and fld is None:
                self._censored_update(pred, var, sig, log_pl, p_lost)
            if self.sub_post is not None:
                self._points_after_loss(inview, phi, under, e)
            return
        half = 0.5 * (p.t_dof + 1.0)
        lt, nus = [], []
        for j, lpi in enumerate(log_pl):
            nu = prx - pred[j]
            nus.append(nu)
            lt.append(lpi - 0.5 * np.log(var[j]) - half * np.log1p(nu ** 2 / (p.t_dof * var[j])))
        hi = np.maximum(lt[0], lt[1])
        dd = lt[0] - lt[1]
        self.score += hi + np.log1p(np.exp(-np.abs(dd))) + np.log1p(-np.minimum(p_lost, 1.0 - 1e-9))
        if self._eps is not None:
            self.rate_kept += np.log1p(-self._eps.ravel()) - math.log1p(-p.loss_eps)
            if self.loss_term is not None:
                self._sum_rates()
        # Kalman update, per class, mixed by responsibility; the Student-t's heavy tail
        # becomes a clipped innovation (an outlier moves the state by at most 2.5 sigma)
        resp = 1.0 / (1.0 + np.exp(np.clip(-dd, -50.0, 50.0)))
        if self.sub_post is not None:
            self._points_after_report(inview, phi, under, resp, np.exp(log_pl[0]))
        new = [np.zeros_like(self.m0) for _ in range(5)]
        for j, r in ((0, resp), (1, 1.0 - resp)):
            sg, v, nu = sig[j], var[j], nus[j]
            lim = 2.5 * np.sqrt(v)
            nu = np.clip(nu, -lim, lim)
            for acc, part in zip(new, self._updated(sg, v, nu, v), strict=True):
                acc += r * part
        self.m0, self.mz, self.p00, self.p0z, self.pzz = new
        if fld is not None:  # the density of this report comes from the field model instead
            fld.score0 += np.log1p(-np.minimum(p_lost, 1.0 - 1e-9))
            # the shared covariance's spread: LoS, at the elevation of the posterior's mean
            ce, cn = self.center_en_m if self.center_en_m is not None else (float(self.e.mean()), float(self.n.mean()))
            sig = float(self._sigmas(np.array([(pe - ce) ** 2 + (pn - cn) ** 2 + self.alt2]), self.alt2)[0][0])
            fld.absorb(pe, pn, prx, a_l, sig)
            self.score = self._field_score()

    def _updated(self, sg, v, shift, shrink) -> tuple[np.ndarray, ...]:
        """The [P0, z] state (m0, mz, p00, p0z, pzz) after a report of predictive variance ``v``
        and shadowing spread ``sg`` moved its prediction by ``shift`` and took ``shrink`` off
        its variance (a Kalman update: the innovation and ``v``)."""
        k0 = (self.p00 + sg * self.p0z) / v
        k1 = (self.p0z + sg * self.pzz) / v
        return (self.m0 + k0 * shift, self.mz + k1 * shift, self.p00 - k0 * k0 * shrink,
                self.p0z - k0 * k1 * shrink, self.pzz - k1 * k1 * shrink)

    def start_field(self) -> None:
        """Score the received reports from now on under the field model (``field_cell_m``,
        :mod:`policies.bayes_field`): the scores so far are kept, and P0's prior per hypothesis
        is the filter's state now."""
        p = self.p
        self.field = FlownGroundField(self.m0, self.p00, self.score, p.field_max_reports, p.decorrelation_m,
                                      p.fading_db)

    def _field_score(self) -> np.ndarray:
        f = self.field
        ll = f.loglik()
        return f.score0 + (ll if self.p.field_weight == 1.0 else self.p.field_weight * ll)

    def inherit(self, coarse: LikelihoodGrid) -> None:
        """Start from a coarser grid's state, bilinearly interpolated at this grid's cells.

        The log-likelihood and the filter states are smooth at the coarse scale away from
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

        for name in ("m0", "mz", "p00", "p0z", "pzz", "score"):
            setattr(self, name, lerp(getattr(coarse, name)))
        if self._eps is not None:
            self.rate_kept = coarse.rate_kept.copy()
            self.rate_lost = lerp(coarse.rate_lost)
            self.loss_term = None
            if coarse.loss_term is not None:
                self._sum_rates()
        self.replayed = coarse.replayed
        self.prev_pos = coarse.prev_pos
        self.center_en_m = coarse.center_en_m
        if coarse.field is not None:
            self.field = coarse.field.interpolated(lerp)

    def miss(self, east_m: float, north_m: float, radius_m: float, log_factor: float) -> None:
        """A look at (east, north) found nobody within ``radius_m``: each cell keeps its mass
        outside the look's disc and ``exp(log_factor)`` of the part inside (the covered
        fraction of the cell is measured on a 5 x 5 sub-grid, so a coarse cell larger than
        the disc is only dented)."""
        reach = radius_m + 0.75 * self.cell_m
        cand = np.flatnonzero(np.hypot(self.e - east_m, self.n - north_m) <= reach)
        if not cand.size:
            return
        frac = disc_share(self.e[cand], self.n[cand], self.cell_m, east_m, north_m, radius_m)
        keep = 1.0 - frac * (1.0 - math.exp(log_factor))
        self.log_miss[cand] += np.log(np.maximum(keep, 1e-12))

    def top_hypotheses(self, w_pos: np.ndarray, m: int, rng: np.random.Generator | None = None):
        """Up to ``m`` (scale, exponent, cell) hypotheses and their weights: the most probable
        ones, or drawn in proportion to the joint posterior when ``rng`` is given."""
        w = self._radio_weights()
        joint = (w * w_pos[None, None]).ravel()
        joint = joint / joint.sum()
        nz = int(np.count_nonzero(joint > 0))
        if rng is None or nz <= m:
            idx = np.argsort(joint)[::-1][:min(m, nz)]
            wt = joint[idx]
        else:
            idx = rng.choice(joint.size, size=m, replace=True, p=joint)
            wt = np.full(m, 1.0 / m)
        s_idx, k_idx, cells = np.unravel_index(idx, w.shape)
        return s_idx, k_idx, cells, wt / wt.sum()

    # -- posterior -------------------------------------------------------------------------------
    def _radio_weights(self) -> np.ndarray:
        """p(scale, exponent | cell), (S, K, C): each cell's tempered scores normalised over the radio grid."""
        lp = self.temper * self._scores() + self.log_prior
        w = np.exp(lp - lp.max(axis=(0, 1), keepdims=True))
        return w / w.sum(axis=(0, 1), keepdims=True)

    def position_posterior(self) -> np.ndarray:
        """p(cell) over this grid, normalised; zero outside the search area."""
        lp = self.temper * self._scores() + self.log_prior  # (S, K, C)
        m = lp.max(axis=(0, 1))
        lc = m + np.log(np.exp(lp - m).sum(axis=(0, 1))) + self.log_miss + self.log_place
        lc = np.where(self.inside, lc, -np.inf)
        lc -= lc.max()
        w = np.exp(lc)
        w /= w.sum()
        if self.p.field_cell_m > 0.0:  # the field model's shared spread is taken there
            self.center_en_m = (float(w @ self.e), float(w @ self.n))
        return w

    def radio_posterior(self, w_pos: np.ndarray) -> tuple[float, float, float]:
        """Posterior-mean (P0, n, sigma scale) at the position posterior ``w_pos``."""
        w = self._radio_weights() * w_pos[None, None]
        n = float((w * self.nk10 / 10.0).sum())
        sig = float((w * self.scales).sum())
        p0 = float((w * self.m0).sum())
        return p0, n, sig

