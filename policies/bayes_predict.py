"""What a :class:`policies.bayes_grid.LikelihoodGrid` predicts at places not yet flown, for the
planner's information score (``predictive_at``). A mixin: it reads the grid's cells (``e``,
``n``, ``v2``, ``ground_c``), the radio hypotheses (``nk10``, ``scales``), the filter state
(``m0``, ``p00``), the floor and NLoS defaults (``floor_dbm``, ``nlos_offset``, ``pi_l``) and
the terrain's rays (``terrain``, ``_sampled_excess``, ``_make_fan``, ``_general_nu``), and the
model's own ``_nlos_loss`` and ``_sigmas``, as a report is scored."""

from __future__ import annotations

import numpy as np

from sitl.world.terrain import knife_edge_loss_db


class Predictions:
    """The report a drone would get at places not yet flown (see the module)."""

    def predictive_at(self, points_en_m: np.ndarray, cells: np.ndarray, k_idx: np.ndarray,
                      s_idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance of the report a drone would get at each of ``points_en_m`` (P, 2)
        under each hypothesis (scale ``s_idx``, exponent ``k_idx``, cell ``cells``), M of them:
        (P, M) arrays. The shadowing state is taken as decorrelated (the points are legs
        away), so the spread is the filter's P0 variance, the shadowing and the fading, plus
        the LoS / NLoS mixture's own spread; with a map the LoS fraction and knife-edge loss
        come from the cell's LoS sample points as a report is scored (``predict_subcells``,
        its ``predict_samples`` heaviest) or from the ray from its centre."""
        p = self.p
        pts = np.atleast_2d(np.asarray(points_en_m, dtype=float))
        ce, cn = self.e[cells], self.n[cells]
        v2 = self.v2[cells][None, :]
        d2 = (ce[None, :] - pts[:, 0:1]) ** 2 + (cn[None, :] - pts[:, 1:2]) ** 2 + v2  # (P, M)
        logd = 0.5 * np.log10(d2)
        nk10 = self.nk10[0, k_idx, 0][None, :]
        a_l = nk10 * logd
        if self.terrain is not None and p.predict_subcells:
            # every distinct cell's LoS sample points (its heaviest ``predict_samples``), as its
            # reports are scored (``_terrain_excess``)
            uniq, back = np.unique(cells, return_inverse=True)
            if p.predict_point_post and self.sub_post is not None:  # each hypothesis's own points
                excess, los_frac = self._sampled_excess(pts, uniq, (s_idx, k_idx, back.ravel()))
            else:
                exc, frac = self._sampled_excess(pts, uniq)
                los_frac, excess = frac[:, back.ravel()], exc[:, back.ravel()]
            pl = (1.0 - p.terrain_los_prior) + (2.0 * p.terrain_los_prior - 1.0) * los_frac
        elif self.terrain is not None:
            # hypotheses drawn from the posterior repeat cells: one ray per distinct cell
            uniq, back = np.unique(cells, return_inverse=True)
            ue, un = self.e[uniq], self.n[uniq]
            tx = np.column_stack([ue, un, self.ground_c[uniq] + 1.0])
            if self._make_fan is not None:  # every (point, cell) path in one call
                fan = self._make_fan(np.tile(tx, (len(pts), 1)), self.altitude_m, self.wavelength_m,
                                     samples=p.terrain_samples, geometric_from_m=5.0)
                # a clear path's nu is used only as "in view" below: proved-clear paths are skipped
                nu = fan.nu(np.repeat(pts[:, 0], len(ue)), np.repeat(pts[:, 1], len(ue)),
                            exact_clear=False).reshape(len(pts), -1)
            else:
                nu = np.array([self._general_nu(tx, q[0], q[1]) for q in pts])
            nu = nu[:, back.ravel()]
            los = nu <= 0.0
            los_frac = los.astype(float)
            excess = np.where(los, p.terrain_unseen_excess_db,
                              np.minimum(knife_edge_loss_db(nu), p.terrain_max_excess_db))
            pl = (1.0 - p.terrain_los_prior) + (2.0 * p.terrain_los_prior - 1.0) * los_frac
        else:
            excess, pl = self.nlos_offset, np.full(d2.shape, self.pi_l)
        a_n = self._nlos_loss(a_l, logd, excess)
        s_l, s_n = self._sigmas(d2, v2)
        sc = self.scales[s_idx, 0, 0][None, :]
        m0 = self.m0[s_idx, k_idx, cells][None, :]
        p00 = self.p00[s_idx, k_idx, cells][None, :]
        mu_l, mu_n = m0 - a_l, m0 - a_n
        v_l = p00 + (sc * s_l) ** 2 + p.fading_db ** 2
        v_n = p00 + (sc * s_n) ** 2 + p.fading_db ** 2
        mu = pl * mu_l + (1.0 - pl) * mu_n
        var = pl * v_l + (1.0 - pl) * v_n + pl * (1.0 - pl) * (mu_l - mu_n) ** 2
        # a report under the floor is a loss: what it can tell is bounded by the floor
        mu = np.maximum(mu, self.floor_dbm - 3.0)
        return mu, var
