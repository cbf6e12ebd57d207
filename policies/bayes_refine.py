"""bayes's refined grids (step 6 of :mod:`policies.bayes`): when to build a finer grid around
the posterior, how it starts (the history replayed on its cells over relief, ``refine_replay``,
or the coarser grid's state interpolated), the refinement ``background()`` prepares, and when a
refined grid is dropped for the whole-area grid. A mixin of :class:`policies.bayes.BayesPolicy`:
it reads the policy's grids, context, parameters, history and looks."""

from __future__ import annotations

import math

import numpy as np

from policies.bayes_grid import LikelihoodGrid


class RefinedGrids:
    """The refined grids of :class:`policies.bayes.BayesPolicy` (which sets ``grid``,
    ``coarse``, ``ctx``, ``params``, the history, the looks and ``fine_temper_scale`` in ``reset``)."""

    def _refines_before_absorbing(self) -> bool:
        """Whether a refined grid in use decides its own refinement on its posterior before the
        slot's report (``refine_replay`` over relief: the replay, tens of milliseconds, is
        then built in ``background()``, off the command's path)."""
        return self.params.refine_replay and self.grid is not self.coarse and not self.coarse.flat_terrain

    def _prepare_refine(self) -> None:
        """Build now the refined grid that the next ``act`` would build from the grid as it
        stands: the whole-area grid's (``far_from_slot_before``: that act decides on this
        posterior) or a refined grid's (``_refines_before_absorbing``)."""
        self._refine_ready = None
        if not (self._decide_before_absorbing() or self._refines_before_absorbing()):
            return
        post = self.grid.position_posterior()
        self._refine_ready = (self._ready_key(), post, self._refine_candidate(post))

    def _ready_key(self) -> tuple:
        return self.grid, self.grid.replayed, len(self.looks)

    def _prepared(self) -> tuple[np.ndarray, LikelihoodGrid | None] | None:
        """(posterior, refined grid or None) ``background()`` prepared from the grid in use as
        it stands now, or None (not prepared, or another grid, or reports or looks came since)."""
        ready = self._refine_ready
        if ready is None or ready[0][0] is not self.grid or ready[0][1:] != self._ready_key()[1:]:
            return None
        return ready[1], ready[2]

    def _maybe_revert(self) -> np.ndarray:
        """Drop a refined grid when the whole-area grid no longer agrees that the person is
        inside it (a wrong early lock would otherwise be final: a grid cannot put mass
        outside itself), or when, with looks judged, it holds more than
        ``looked_revert_mass`` where looks were made. Returns the position posterior of the
        grid in use afterwards (each grid's computed once)."""
        fine_post = self.grid.position_posterior()
        if self.coarse is self.grid:
            return fine_post
        post = self.coarse.position_posterior()
        g = self.grid
        half = 0.5 * g.cell_m * (g.shape[0] - 1)
        cx, cy = 0.5 * (g.e.min() + g.e.max()), 0.5 * (g.n.min() + g.n.max())
        inside = (np.abs(self.coarse.e - cx) <= half + 0.5 * self.coarse.cell_m) & \
            (np.abs(self.coarse.n - cy) <= half + 0.5 * self.coarse.cell_m)
        lost = float(post[inside].sum()) < self.params.revert_mass
        x = self.params.looked_revert_mass
        if not lost and x > 0.0 and self.looks and self.ctx.look_feedback:
            # most of its mass where looks found nobody: the refined grid is sure of a place
            # that is not the person's (one cell of 100 %, never looked at again: the search
            # stalls); the whole-area grid, whose evidence is coarser, often is not
            lost = float(fine_post[self._looked(g)].sum()) > x
            if lost:  # it was sure of places looks found nobody at: the next ones weigh the reports less
                self.fine_temper_scale *= self.params.looked_temper_factor
        if lost:
            self._catch_up()  # the whole-area grid decides from now: with this slot's report
            self.grid = self.coarse
            self.target = None
            self.reverts += 1
            return self.coarse.position_posterior()
        return fine_post

    def _looked(self, g: LikelihoodGrid) -> np.ndarray:
        """Cells of ``g`` where a look has been made (within ``look_spacing`` found radii of one)."""
        m = np.zeros(g.e.size, dtype=bool)
        r = self.params.look_spacing * self.ctx.found_radius_m
        for le, ln in self.looks:
            m |= np.hypot(g.e - le, g.n - ln) < r
        return m

    def _maybe_refine(self) -> bool:
        """Swap in a finer grid around the posterior once it fits well inside this one (the
        one ``background()`` prepared from the same grid, where it did)."""
        ready, self._refine_ready = self._prepared(), None
        g = ready[1] if ready is not None else self._refine_candidate(self._post)
        if g is None:
            return False
        g.temper = self._refined_temper()
        self.grid = g
        self.target = None
        return True

    def _refine_candidate(self, post: np.ndarray) -> LikelihoodGrid | None:
        """The finer grid around ``post`` (the grid in use's posterior), or None while the
        posterior does not fit well inside the grid in use."""
        gp, pp = self.params.grid, self.params
        if self.grid.cell_m <= gp.min_cell_m * 1.01:
            return None
        est = self._estimate_on(post, None, None)
        half_span = self.grid.cell_m * (self.grid.shape[0] - 1) / 2.0
        if est.radius95_m > pp.refine_ratio * half_span and est.radius95_m > pp.near_field_m:
            return None
        new_half = max(1.5 * est.radius95_m, 8.0 * self.ctx.found_radius_m)
        side = gp.fine_cells_side_flat if self.coarse.flat_terrain else gp.fine_cells_side
        cell = max(gp.min_cell_m, 2.0 * new_half / (side - 1))
        if cell >= 0.7 * self.grid.cell_m and not (pp.refine_to_look and self._can_look_from(cell)
                                                   and not self._can_look_from(self.grid.cell_m)):
            return None  # (a grid that lets the drone look is worth it, however little finer)
        replay = pp.refine_replay and not self.coarse.flat_terrain and self.grid.replayed <= pp.refine_replay_max
        g = self._fine_grid(est, new_half, cell, replay)
        if replay and self._sure_where_looked(g):
            # the replay's sharper posterior is sure of places looks found nobody at (it would be
            # dropped at once, and built again the next slot): the interpolated state instead
            g = self._fine_grid(est, new_half, cell, False)
        return g

    def _fine_grid(self, est, half_span: float, cell: float, replay: bool) -> LikelihoodGrid:
        """A grid of ``cell`` around ``est``, with the history's reports replayed on its cells
        (``replay``) or the grid in use's state interpolated, the prior and the misses."""
        gp, pp = self.params.grid, self.params
        g = self._make_grid((est.east_m, est.north_m), half_span, cell,
                            temper=self._refined_temper(), refined=True)
        if self._place_prior is not None and gp.los_low_ground:
            g.weigh_samples(*self._place_prior)
        if g.terrain is not None and gp.predict_subcells:
            g.prepare_predictions()
        if replay:
            k = self.grid.replayed  # the reports the grid in use has absorbed, scored on the fine cells
            g.absorb(np.array(self.hist_e[:k]), np.array(self.hist_n[:k]), np.array(self.hist_prx[:k]),
                     np.array(self.hist_rec[:k]))
        else:
            g.inherit(self.grid)
        if self._place_prior is not None:
            g.set_place_prior(*self._place_prior)
        if g.field is None and 0.0 < gp.field_cell_m and cell <= gp.field_cell_m and self.coarse.flat_terrain:
            g.start_field()
        for le, ln in (self.looks if self.ctx.look_feedback else []):
            g.miss(le, ln, self.ctx.found_radius_m, math.log(pp.miss_factor))
        return g

    def _sure_where_looked(self, g: LikelihoodGrid) -> bool:
        """With looks judged: whether ``g`` holds more than ``looked_revert_mass`` where looks
        found nobody (``_maybe_revert`` would drop it at once)."""
        x = self.params.looked_revert_mass
        return bool(self.looks) and self.ctx.look_feedback and 0.0 < x < \
            float(g.position_posterior()[self._looked(g)].sum())

    def _can_look_from(self, cell_m: float) -> bool:
        """Whether a grid of this cell size is fine enough to look from (``look_cell_factor``)."""
        return cell_m <= self.params.look_cell_factor * self.ctx.found_radius_m
