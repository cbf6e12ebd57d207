"""bayes's far-field planner (step 4 of :mod:`policies.bayes`): the straight first and second
legs over flat ground, the legs chosen for what their reports should tell (``"info"``), and
the older Thompson and posterior-mean headings. A mixin of :class:`policies.bayes.BayesPolicy`:
it reads the policy's grid, context, parameters, history and random stream."""

from __future__ import annotations

import copy
import math

import numpy as np

from policies.bayes_grid import PREPARED_RAYS_M


def _cdf(p: np.ndarray) -> np.ndarray:
    """Normalised cumulative sum of weights ``p``, for repeated draws with :func:`_draw`."""
    cdf = np.cumsum(p)
    cdf /= cdf[-1]
    return cdf


def _draw(cdf: np.ndarray, rng: np.random.Generator) -> int:
    """One index drawn in proportion to the weights behind ``cdf``: the draw
    ``rng.choice(len(cdf), p=p)`` makes (one uniform, the same stream), without checking and
    summing ``p`` again on every draw."""
    return int(cdf.searchsorted(rng.random(), side="right"))


def _pairwise_information(mu: np.ndarray, var: np.ndarray, wt: np.ndarray) -> np.ndarray:
    """Information (nats) the reports at P points tell about which of M weighted Gaussian
    hypotheses holds, for each of C legs: ``mu``, ``var`` are (P, C, M), the points' reports
    taken as independent. The pairwise-distance lower bound on a mixture's mutual information
    (Kolchinsky and Tracey, 2017) with the Bhattacharyya distance:
    I >= -sum_i w_i log sum_j w_j exp(-D_B(i, j)); it is 0 when the hypotheses predict alike
    and at most their entropy."""
    vs = var[..., :, None] + var[..., None, :]  # (P, C, M, M)
    lv = np.log(var)
    d = 0.25 * (mu[..., :, None] - mu[..., None, :]) ** 2 / vs \
        + 0.5 * (np.log(0.5 * vs) - 0.5 * (lv[..., :, None] + lv[..., None, :]))
    d = d.sum(axis=0)  # (C, M, M)
    return -(wt * np.log(np.exp(-d) @ wt)).sum(axis=1)


class FarFieldPlanner:
    """The far-field headings of :class:`policies.bayes.BayesPolicy` (which sets ``grid``,
    ``ctx``, ``params``, ``rng``, the history and the leg bookkeeping in ``reset``)."""

    def _far_heading(self, post: np.ndarray, here: np.ndarray) -> np.ndarray:
        """Unit heading towards a target drawn from the posterior (Thompson sampling), redrawn
        every ``resample_slots`` slots or on arrival: early draws scatter the legs (which is
        what makes the power gradient observable), later ones agree and the path straightens."""
        pp = self.params
        step = self.ctx.speed_m_s * self.ctx.slot_s
        if self.far_target is not None:
            self.far_age += 1
        if pp.far_mode == "info":
            if len(self.hist_e) <= self.first_leg_reports:
                if self._first_dir is None:
                    self._first_dir = self._info_heading(post, here)
                if self._step_stays_inside(here, self._first_dir, step):
                    return self._first_dir
                self.first_leg_reports = 0  # the fence ends the leg
            if self.second_leg_reports > 0 and self._first_dir is not None:
                if self._second_dir is None:
                    d1 = self._first_dir
                    left, right = np.array([-d1[1], d1[0]]), np.array([d1[1], -d1[0]])
                    self._second_dir = left if self._mass_ahead(post, here, left) >= \
                        self._mass_ahead(post, here, right) else right
                    self._second_end = len(self.hist_e) + self.second_leg_reports
                if len(self.hist_e) <= self._second_end and self._step_stays_inside(here, self._second_dir, step):
                    return self._second_dir
                self.second_leg_reports = 0
            return self._info_heading(post, here)
        if pp.far_mode not in ("mean", "thompson"):
            raise ValueError(f"bayes: far_mode must be 'info', 'thompson' or 'mean', got {pp.far_mode!r}")
        if pp.far_mode == "mean":
            mean = np.array([(post * self.grid.e).sum(), (post * self.grid.n).sum()])
            if math.dist(mean, here) > 3.0 * step:
                self.far_target = mean
                self.far_age = 0
        if self.far_target is None or self.far_age >= pp.resample_slots or \
                math.dist(self.far_target, here) < 2.0 * step:
            i = int(self.rng.choice(post.size, p=post))
            jitter = self.rng.uniform(-0.5, 0.5, 2) * self.grid.cell_m
            self.far_target = np.array([self.grid.e[i], self.grid.n[i]]) + jitter
            self.far_age = 0
        rel = self.far_target - here
        return rel / max(float(np.hypot(*rel)), 1e-9)

    def _step_stays_inside(self, here: np.ndarray, heading: np.ndarray, step: float) -> bool:
        """Whether one more step along ``heading`` keeps a step's margin inside the geofence
        (what ends a straight leg there)."""
        nxt = here + heading * step - np.asarray(self.ctx.fence_center_en_m)
        return float(np.hypot(*nxt)) < self.ctx.fence_radius_m - step

    def _mass_ahead(self, post: np.ndarray, here: np.ndarray, heading: np.ndarray) -> float:
        """Posterior mass in the half-plane ahead of ``here`` along the unit ``heading``."""
        g = self.grid
        ahead = (g.e - here[0]) * heading[0] + (g.n - here[1]) * heading[1] > 0.0
        return float(post[ahead].sum())

    def _info_heading(self, post: np.ndarray, here: np.ndarray) -> np.ndarray:
        """Unit heading of the most informative of a few candidate legs.

        Every ``info_replan_slots`` slots (or on arrival) candidate targets are drawn from the
        posterior (Thompson draws); the leg towards each, ``info_leg_slots`` long, is scored
        by what its reports should tell: at its middle and end, the predicted report's spread
        across the posterior hypotheses against its spread under one hypothesis,
        0.5 log(1 + Var_h[mu] / E_h[var]) nats (a Gaussian stand-in for the mutual
        information), plus ``info_progress`` (``info_progress_flat`` on flat ground) per step
        of expected distance to the person closed. In a canyon this picks the legs that look
        along a branch the map says could hold the person; on a plain the legs across the
        posterior's long axis."""
        if not self._keeps_leg(here, self.far_age):
            origin = self._here_pred if self._here_pred is not None and \
                math.dist(self._here_pred, here) <= PREPARED_RAYS_M else here
            ready, self._far_ready = self._far_ready, None
            if ready is not None and ready[0] is post and ready[1] == tuple(origin) and \
                    ready[2] == self._target_key():
                self.far_target = ready[3]  # background() scored these legs, with this stream's draws
                self.rng.bit_generator.state = ready[4]
            else:
                self.far_target = self._best_leg(post, origin, self.rng)
            self.far_age = 0
        rel = self.far_target - here
        return rel / max(float(np.hypot(*rel)), 1e-9)

    def _keeps_leg(self, here: np.ndarray, age: int) -> bool:
        """Whether the info leg under way goes on from ``here`` (else a new one is chosen):
        younger than ``info_replan_slots`` and its target still two steps off."""
        step = self.ctx.speed_m_s * self.ctx.slot_s
        return (self.far_target is not None and age < self.params.info_replan_slots
                and math.dist(self.far_target, here) >= 2.0 * step)

    def _target_key(self) -> tuple | None:
        return None if self.far_target is None else (float(self.far_target[0]), float(self.far_target[1]))

    def _prepare_far(self) -> None:
        """Score now the info legs the next ``act`` would choose among, where it will decide
        in the far field on the posterior ``background()`` prepared (over relief,
        ``far_from_slot_before``) and from where this slot's command will have taken the
        vehicle (``_here_pred``): the draws come from a copy of the policy's random stream, and
        that ``act`` takes the result and the stream's state only if its posterior, origin
        and leg under way are these, so the decisions are the same whether this ran or not."""
        self._far_ready = None
        ready = self._prepared()
        if self.params.far_mode != "info" or self._here_pred is None or not self._decide_before_absorbing() \
                or ready is None or ready[1] is not None:
            return  # (a refinement due: the next act decides on the refined grid)
        post, here = ready[0], self._here_pred
        if self._keeps_leg(here, self.far_age + (self.far_target is not None)) or \
                self._estimate_on(post, None, None).radius95_m <= self.params.near_field_m:
            return
        rng = copy.deepcopy(self.rng)
        target = self._best_leg(post, here, rng)
        self._far_ready = (post, tuple(here), self._target_key(), target, rng.bit_generator.state)

    def _best_leg(self, post: np.ndarray, here: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The target of the best-scoring candidate leg from ``here`` (see ``_info_heading``),
        its draws from ``rng``."""
        pp = self.params
        step = self.ctx.speed_m_s * self.ctx.slot_s
        g = self.grid
        s_i, k_i, cells, wt = g.top_hypotheses(post, pp.info_hypotheses, rng)
        cands = []
        cdf = _cdf(post)
        for _ in range(pp.info_candidates):
            i = _draw(cdf, rng)
            cands.append(np.array([g.e[i], g.n[i]]) + rng.uniform(-0.5, 0.5, 2) * g.cell_m)
        if self.far_target is not None:
            cands.append(self.far_target)
        if pp.info_leg_slots > 0:
            leg = pp.info_leg_slots * step
        else:
            r95 = self._estimate_on(post, None, None).radius95_m
            leg = float(np.clip(r95 / 8.0, pp.info_leg_range[0] * step, pp.info_leg_range[1] * step))
        ends = []
        for t in cands:
            rel = t - here
            dist = max(float(np.hypot(*rel)), 1e-9)
            ends.append(here + rel / dist * min(dist, leg))
        nc = len(cands)
        ends_a = np.array(ends)
        if pp.info_measure == "pairwise":
            fr = np.arange(1, pp.info_points + 1) / pp.info_points
            pts = (here[None, None] + fr[:, None, None] * (ends_a - here)[None]).reshape(-1, 2)
            mu, var = g.predictive_at(pts, cells, k_i, s_i)
            info = _pairwise_information(mu.reshape(len(fr), nc, -1), var.reshape(len(fr), nc, -1), wt)
        else:
            pts = np.concatenate([0.5 * (here + ends_a), ends_a])
            mu, var = g.predictive_at(pts, cells, k_i, s_i)
            mean = (wt * mu).sum(axis=1, keepdims=True)
            between = (wt * (mu - mean) ** 2).sum(axis=1)
            within = (wt * var).sum(axis=1)
            info = 0.5 * np.log1p(between / np.maximum(within, 1e-9))
            info = info[:nc] + info[nc:]
        ce, cn = g.e[cells], g.n[cells]
        d_here = float((wt * np.hypot(ce - here[0], cn - here[1])).sum())
        d_end = (wt * np.hypot(ce[None, :] - ends_a[:, 0:1], cn[None, :] - ends_a[:, 1:2])).sum(axis=1)
        score = info + self.progress_weight * (d_here - d_end) / step
        return cands[int(np.argmax(score))]
