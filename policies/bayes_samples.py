"""The LoS sample points of a :class:`policies.bayes_grid.LikelihoodGrid`'s cells: their weights
by the low-ground prior (``los_low_ground``) and the LoS share and hidden loss the planner's
predicted reports take from them (``predict_subcells``). A mixin: it reads the grid's
``terrain``, ``tx_cells``, ``sub_owner``, ``sub_n``, ``sub_w``, ``_fan``, ``_general_nu``, ``replayed``
and parameters ``p``."""

from __future__ import annotations

import numpy as np

from sitl.world.terrain import knife_edge_loss_db


class CellSamples:
    """Weighing and predicting from a grid's LoS sample points (see the module)."""

    def _sampled_excess(self, pts: np.ndarray, uniq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(knife-edge loss of the hidden part, dB; LoS share) of the cells ``uniq`` seen from
        each of ``pts`` (P, 2), from their LoS sample points as ``_terrain_excess`` scores a
        report (at most ``predict_samples`` a cell): (P, U) arrays."""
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
        frac = np.add.reduceat(w * (nu <= 0.0), starts, axis=1)
        return self._hidden_excess(frac, np.add.reduceat(w * loss, starts, axis=1)), np.minimum(frac, 1.0)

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
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        idx = np.repeat(lo[uniq] - starts, counts) + np.arange(int(counts.sum()))  # each cell's rows, in order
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
        self._report_ready = None
        self._pred_rows = None
