"""The LoS sample points of a :class:`policies.bayes_grid.LikelihoodGrid`'s cells: where they
are (``_place_samples``: k x k a cell, more where its ground is steep), their weights
by the low-ground prior (``los_low_ground``) and the LoS share and hidden loss the planner's
predicted reports take from them (``predict_subcells``). A mixin: it reads the grid's
``e``, ``n``, ``cell_m``, ``flat_terrain``, ``terrain``, ``cell_relief_m``, ``_fan``, ``_general_nu``,
``replayed``, ``sub_post`` (``predict_point_post``) and parameters ``p``, and sets ``tx_cells``,
``sub_owner``, ``sub_n``, ``sub_w``."""

from __future__ import annotations

import numpy as np

from policies.bayes_params import BayesParams
from sitl.world.terrain import knife_edge_loss_db


def _segments(first: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The indices ``first[i], first[i] + 1, ..., first[i] + counts[i] - 1`` of every segment
    i, one after the other, and where each segment starts among them."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
    return np.repeat(first - starts, counts) + np.arange(int(counts.sum())), starts


class CellSamples:
    """Placing, weighing and predicting from a grid's LoS sample points (see the module)."""

    def _place_samples(self, params: BayesParams) -> None:
        """Each cell's LoS sample points (``tx_cells``, each cell's rows together, with
        ``sub_owner``, ``sub_n``, ``sub_k2``; ``sub_w`` None: equal shares): k x k a cell at
        ``terrain_subcell_m``, more where its ground is steep, one over flat ground."""
        # k x k sample points per cell: in a canyon the LoS of a 150 m cell is a fraction,
        # the floor hidden and the rim in view, not the verdict at its centre
        kc = np.full(self.e.size, self._subcells(params.terrain_subcell_m, params.terrain_subcells_max))
        if self.flat_terrain:
            kc[:] = 1  # nothing in the area tall enough to hide part of a cell
        elif params.terrain_steep_m is not None:
            # rough cells (a canyon's walls, a rough plateau seen at grazing angles) are
            # partly hidden: more samples make their share in view and hidden loss sharper
            k_steep = self._subcells(params.terrain_steep_subcell_m, params.terrain_steep_subcells_max)
            if k_steep != kc[0]:  # (cells too small for more samples skip the relief probes)
                kc[self.cell_relief_m() > params.terrain_steep_m] = k_steep
        se, sn, owner = [], [], []
        for k in np.unique(kc):
            idx = np.flatnonzero(kc == k)
            off = (np.arange(k) - (k - 1) / 2.0) / k * self.cell_m
            oe, on = np.meshgrid(off, off)
            se.append((self.e[idx, None] + oe.ravel()[None, :]).ravel())
            sn.append((self.n[idx, None] + on.ravel()[None, :]).ravel())
            owner.append(np.repeat(idx, k * k))
        se, sn, owner = np.concatenate(se), np.concatenate(sn), np.concatenate(owner)
        order = np.argsort(owner, kind="stable")  # each cell's samples together, in cell order
        se, sn, owner = se[order], sn[order], owner[order]
        ground = np.asarray(self.terrain.height_at(se, sn), dtype=float)
        self.tx_cells = np.column_stack([se, sn, ground + 1.0])
        self.sub_owner = owner
        """the cell of each row of ``tx_cells`` (its LoS sample points, each cell's together)"""
        self.sub_n = (kc * kc).astype(float)
        """LoS sample points per cell"""
        self.sub_w: np.ndarray | None = None
        """each LoS sample point's share of its cell (``weigh_samples``; None: equal shares)"""
        self._pred_rows: tuple[np.ndarray, ...] | None = None
        """the sample points the planner predicts from, ordered (``prepare_predictions``)"""
        self.sub_k2 = int(kc[0] ** 2) if np.all(kc == kc[0]) else None
        """the sample points per cell when every cell has as many, else None"""
        self.sub_starts = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
        """where each cell's LoS sample points start in ``tx_cells`` (every cell has one or more)"""

    def sample_weights(self) -> np.ndarray:
        """Each LoS sample point's prior share of its cell: ``sub_w``, or equal shares."""
        return self.sub_w if self.sub_w is not None else 1.0 / self.sub_n[self.sub_owner]

    def _subcells(self, spacing_m: float, most: int) -> int:
        """LoS sample points a side of one of this grid's cells at this spacing."""
        return int(np.clip(round(self.cell_m / spacing_m), 1, most))

    def _sampled_excess(self, pts: np.ndarray, uniq: np.ndarray,
                        hyp: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """(knife-edge loss of the hidden part, dB; LoS share) of the cells ``uniq`` seen from
        each of ``pts`` (P, 2), from their LoS sample points as ``_terrain_excess`` scores a
        report (at most ``predict_samples`` a cell): (P, U) arrays. With ``hyp`` (scale,
        exponent and index into ``uniq`` of each of M hypotheses) the points are weighed by each
        hypothesis's point posterior (``predict_point_post``): (P, M) arrays."""
        k = self.p.predict_samples  # (0: every point)
        if self.p.predict_rays_max > 0:  # a wide posterior (many distinct cells) gets fewer points a cell
            cap = max(1, self.p.predict_rays_max // max(len(uniq) * len(pts), 1))
            k = cap if k == 0 else min(k, cap)
        rows, w, starts = self._predict_rows(uniq, k)
        if self._fan is not None:  # the grid's own fan from these points, each path to every point
            nu = self._fan.nu_of(np.tile(rows, len(pts)), np.repeat(pts[:, 0], len(rows)),
                                 np.repeat(pts[:, 1], len(rows))).reshape(len(pts), -1)
        else:
            nu = np.array([self._general_nu(self.tx_cells[rows], q[0], q[1]) for q in pts])
        loss = np.minimum(knife_edge_loss_db(nu), self.p.terrain_max_excess_db)
        if hyp is not None:
            w, starts, cols = self._posterior_rows(rows, w, starts, hyp)
            nu, loss = nu[:, cols], loss[:, cols]
        frac = np.add.reduceat(w * (nu <= 0.0), starts, axis=1)
        return self._hidden_excess(frac, np.add.reduceat(w * loss, starts, axis=1)), np.minimum(frac, 1.0)

    def _posterior_rows(self, rows: np.ndarray, w: np.ndarray, starts: np.ndarray,
                        hyp: tuple[np.ndarray, np.ndarray, np.ndarray]):
        """Each hypothesis's own copy of its cell's prediction rows (``_predict_rows``' ``rows``,
        ``w``, ``starts`` for the distinct cells), weighed by its point posterior under the next
        report (``_point_prior`` at those points, renormalised over them; the prior weights
        where they hold no mass): (weights, starts, columns into the distinct cells' rows)."""
        s_idx, k_idx, back = hyp
        counts = np.diff(np.r_[starts, len(rows)])[back]
        cols, seg = _segments(starts[back], counts)
        hm = np.repeat(np.arange(len(back)), counts)
        r = rows[cols]
        wp = self.sub_post[s_idx[hm], k_idx[hm], r]
        b = self.p.los_point_renew
        if b > 0.0:
            wp = (1.0 - b) * wp + b * self.sample_weights()[r]
        z = np.add.reduceat(wp, seg)[hm]
        wp = np.where(z > 0.0, wp / np.where(z > 0.0, z, 1.0), w[cols])
        return wp, seg, cols

    def _hidden_excess(self, frac: np.ndarray, loss_w: np.ndarray) -> np.ndarray:
        """The knife-edge loss of a cell's hidden part from its samples' weighted LoS share
        ``frac`` and weighted loss ``loss_w``; a cell all in view carries the unseen default."""
        return np.where(frac < 1.0 - 1e-9, loss_w / np.maximum(1.0 - frac, 1e-9), self.p.terrain_unseen_excess_db)

    def _predict_rows(self, uniq: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The LoS sample rows of the cells ``uniq`` (each cell's together), their weights
        within their cell, and where each cell's rows start: at most ``k`` a cell, its
        heaviest, their weights renormalised (0: every sample). Only the rows asked for are
        touched (the order is prepared once a grid, ``prepare_predictions``)."""
        order, lo, count, w_sorted = self.prepare_predictions()
        counts = count[uniq] if k <= 0 else np.minimum(count[uniq], k)
        idx, starts = _segments(lo[uniq], counts)  # each cell's rows, in order
        w = w_sorted[idx]
        return order[idx], w / np.repeat(np.add.reduceat(w, starts), counts), starts

    def prepare_predictions(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The grid's LoS sample rows by cell, heaviest first within a cell, where each cell's
        start and how many it has, and their weights in that order: made once a grid (after
        ``weigh_samples``), so a prediction gathers only its own cells' rows."""
        if self._pred_rows is None:
            w = self.sub_w if self.sub_w is not None else 1.0 / self.sub_n[self.sub_owner]
            order = np.lexsort((-w, self.sub_owner))  # by cell, heaviest first
            owner = self.sub_owner[order]
            self._pred_rows = (order, np.searchsorted(owner, np.arange(self.e.size), side="left"),
                               np.bincount(owner, minlength=self.e.size), w[order])
        return self._pred_rows

    def weigh_samples(self, lowest_m: float, scale_m: float, weight: float) -> None:
        """Weigh each cell's LoS sample points by the low-ground prior's density at their
        ground (``set_place_prior``'s terms), so a cell's LoS share and hidden loss are those
        of where in it the person is likelier: in a canyon cell, the floor's more than the rim's.
        Before the grid's first report."""
        if self.terrain is None:
            return
        if self.replayed:
            raise RuntimeError("weigh_samples: the grid has already absorbed reports")
        h = self.tx_cells[:, 2] - 1.0
        w = 1.0 + weight * np.exp(-(h - lowest_m) / scale_m)
        self.sub_w = w / np.bincount(self.sub_owner, weights=w, minlength=self.e.size)[self.sub_owner]
        self._set_vertical()  # (the node's height in a cell is the weighted samples')
        self._report_ready = None
        self._pred_rows = None
