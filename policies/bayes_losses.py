"""A :class:`policies.bayes_grid.LikelihoodGrid`'s lost beacons: the dropout rates weighed by
the reports (``loss_eps_alternatives``: their terms summed out of the scores, and their
posterior) and the option of a lost beacon's censored state update (``lost_censored_update``).
A mixin: it reads the grid's parameters ``p``, its filter state, scores and rate terms, and
``_updated`` and ``_radio_weights``."""

from __future__ import annotations

import numpy as np


class LostBeacons:
    """The dropout rate summed out, its posterior, and the censored update (see the module)."""

    def _censored_update(self, pred, var, sig, log_pl, p_lost) -> None:
        """A lost beacon's update of the [P0, z] state (``lost_censored_update``): either a
        dropout (rate ``loss_eps``: nothing learnt) or, per class, a signal under the floor,
        whose report is the predictive truncated there. Its moments (the logistic that
        scores the loss, whose inverse Mills ratio is 1.702 (1 - Phi)) move the state as a
        Kalman update with that pseudo-report would (assumed-density filtering), the branches
        mixed by their responsibilities: so a loss pulls the shadowing down where the cell
        said the power was near the floor, and the next report from 40 m on expects it."""
        p = self.p
        pl = np.exp(log_pl[0])
        old = (self.m0, self.mz, self.p00, self.p0z, self.pzz)
        w_drop = p.loss_eps / p_lost
        new = [w_drop * x for x in old]
        for j, share in ((0, pl), (1, 1.0 - pl)):
            sg, v = sig[j], var[j]
            sd = np.sqrt(v)
            alpha = (self.floor_dbm - pred[j]) / sd
            below = 1.0 / (1.0 + np.exp(np.clip(-1.702 * alpha, -50.0, 50.0)))
            w = (1.0 - p.loss_eps) * share * below / p_lost
            lam = 1.702 * (1.0 - below)  # the logistic's f / F at alpha
            shift = -sd * lam  # E[y | y < floor] - the prediction
            shrink = v * np.clip(alpha * lam + lam * lam, 0.0, 0.95)  # v - Var[y | y < floor]
            for acc, part in zip(new, self._updated(sg, v, shift, shrink), strict=True):
                acc += w * part
        self.m0, self.mz, self.p00, self.p0z, self.pzz = new

    def _sum_rates(self) -> None:
        """``loss_term`` from the rates' terms (``loss_eps_alternatives``): log(1 + sum over the
        alternatives of exp(their log prior odds and likelihood ratio))."""
        t = self.rate_lost + self.rate_kept[:, None, None, None]
        top = np.maximum(t.max(axis=0), 0.0)
        self.loss_term = top + np.log(np.exp(-top) + np.exp(t - top).sum(axis=0))

    def _scores(self) -> np.ndarray:
        """The scores the posterior reads: ``score``, the dropout rate summed out where it is weighed."""
        return self.score if self.loss_term is None else self.score + self.loss_term

    def loss_rate_posterior(self, w_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(the dropout rates weighed, ``loss_eps`` first, and their posterior) at the position
        posterior ``w_pos``: per hypothesis the rates' weights from the reports
        (``loss_eps_alternatives``), averaged over the hypotheses as the grid weighs them."""
        rates = np.array([self.p.loss_eps, *self.p.loss_eps_alternatives])
        if self._eps is None:
            return rates, np.ones(1)
        w = self._radio_weights() * w_pos[None, None]
        return rates, (self._rate_shares() * w[None]).sum(axis=(1, 2, 3))

    def _rate_shares(self) -> np.ndarray:
        """(rates, S, K, C): per hypothesis, the posterior of each dropout rate weighed
        (``loss_eps`` first, then ``loss_eps_alternatives``) from the reports so far."""
        t = np.concatenate([np.zeros((1, *self.score.shape)),
                            self.rate_lost + self.rate_kept[:, None, None, None]])
        t = np.exp(t - t.max(axis=0))
        return t / t.sum(axis=0)

    def _mean_rate(self) -> np.ndarray | float:
        """The dropout rate's posterior mean per hypothesis (``_rate_shares``), or ``loss_eps``
        where only that rate is weighed."""
        if self._eps is None:
            return self.p.loss_eps
        rates = np.concatenate([[self.p.loss_eps], self._eps.ravel()])
        return np.tensordot(rates, self._rate_shares(), axes=(0, 0))
