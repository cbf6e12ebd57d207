"""A :class:`policies.bayes_grid.LikelihoodGrid`'s posterior over which of a cell's LoS sample
points the person is at (``los_point_renew``): started at the first report from the points'
prior weights, the LoS share a report is scored with taken under it (``_point_prior``), and
Bayes's rule after each report, heard or lost. A mixin: it reads the grid's parameters ``p``,
``m0`` (for the hypotheses' shape), ``sub_owner``, ``sub_starts``, ``sub_k2``, ``field``,
``temper`` and ``sample_weights``, and sets ``sub_post`` (and, with ``los_point_exact``, adds to
``score``)."""

from __future__ import annotations

import numpy as np


class PointPosterior:
    """Each cell's posterior over its LoS sample points (see the module)."""

    def _start_points(self, inview: np.ndarray) -> None:
        """``sub_post`` from the points' prior weights, per hypothesis, where the option asks for
        it and some cell has more than one point (before the grid's first report is absorbed)."""
        if self.p.los_point_renew < 1.0 and self.sub_k2 != 1:
            self.sub_post = np.broadcast_to(self.sample_weights(), self.m0.shape[:2] + inview.shape).copy()

    def _under_by_view(self, phi) -> tuple[np.ndarray, np.ndarray]:
        """The chance of the power under the floor at a point in view and at one hidden: the
        classes' (``phi``, LoS and NLoS) at the terrain prior's LoS share for each."""
        tl = self.p.terrain_los_prior
        return tl * phi[0] + (1.0 - tl) * phi[1], (1.0 - tl) * phi[0] + tl * phi[1]

    def _points_after_loss(self, inview: np.ndarray, phi, under: np.ndarray, eps) -> None:
        """A lost beacon: each point's chance of the loss, eps + (1 - eps) u(its LoS prior), over
        the cell's. It is linear in the dropout rate, so ``eps`` is the rates' posterior mean
        (``_mean_rate``, before this report's terms) and the rates are summed out exactly."""
        lost = eps + (1.0 - eps) * under
        u_in, u_out = self._under_by_view(phi)
        self._point_update(inview, (eps + (1.0 - eps) * u_in) / lost, (eps + (1.0 - eps) * u_out) / lost)

    def _points_after_report(self, inview: np.ndarray, phi, under: np.ndarray, resp: np.ndarray,
                             pl: np.ndarray) -> None:
        """A heard report: each point's likelihood over the cell's, the class's share of the report
        under the point's LoS prior (from the cell's LoS responsibility ``resp`` at the share
        ``pl``) times its chance of the power over the floor (the dropout rate is the same for
        every point and cancels). With ``los_point_exact`` (and no field model scoring the
        reports) the log of the update's normaliser, the exact marginal over the points less
        the score the cell was given, is added to the cell's score."""
        tl = self.p.terrain_los_prior
        over = np.maximum(1.0 - under, 1e-300)
        u_in, u_out = self._under_by_view(phi)
        log_z = self._point_update(inview,
                                   (tl * resp / pl + (1.0 - tl) * (1.0 - resp) / (1.0 - pl)) * (1.0 - u_in) / over,
                                   ((1.0 - tl) * resp / pl + tl * (1.0 - resp) / (1.0 - pl)) * (1.0 - u_out) / over)
        if self.p.los_point_exact and self.field is None:
            self.score += log_z

    def _point_prior(self) -> np.ndarray:
        """Each cell's distribution over its LoS sample points before the next report: the
        posterior so far with ``los_point_renew`` of it drawn afresh from the points' prior."""
        b = self.p.los_point_renew
        return self.sub_post if b == 0.0 else (1.0 - b) * self.sub_post + b * self.sample_weights()

    def _point_update(self, inview: np.ndarray, ratio_in: np.ndarray, ratio_out: np.ndarray) -> np.ndarray:
        """Bayes's rule on each cell's posterior over its LoS sample points (``los_point_renew``):
        a point in view takes ``ratio_in``, one hidden ``ratio_out`` (its likelihood of the report
        over its cell's, per hypothesis), then each cell's is normalised again. Returns the log
        of each cell's normaliser (0 where the prior is kept)."""
        ratio_in = np.broadcast_to(ratio_in, self.m0.shape)
        ratio_out = np.broadcast_to(ratio_out, self.m0.shape)
        own = self.sub_owner
        ratio = np.where(inview, ratio_in[..., own], ratio_out[..., own])
        if self.p.los_point_tempered:  # the reports weighed as in the cells' posterior
            ratio = ratio ** self.temper
        post = self._point_prior() * ratio
        z = np.add.reduceat(post, self.sub_starts, axis=-1)
        ok = np.isfinite(z) & (z > 0.0)  # (a report no point could give, to rounding: the prior kept)
        z = np.where(ok, z, 1.0)
        self.sub_post = post / z[..., own]
        if not ok.all():
            self.sub_post = np.where(ok[..., own], self.sub_post, np.broadcast_to(self.sample_weights(), post.shape))
        return np.log(z)
