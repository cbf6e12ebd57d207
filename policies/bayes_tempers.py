"""How ``bayes`` weighs its reports: the grids' likelihood tempering, set at ``reset`` and
before each decision (a mixin of :class:`policies.bayes.BayesPolicy`, which owns ``coarse``,
``grid``, ``params``, ``heard`` and the history).

* Over flat ground (``temper_flat``) the tempering follows the share of beacons heard.
* Over relief it is ``temper``, the refined grids by ``temper_refined``; with
  ``temper_adaptive`` (0.85 by default) it is whichever of ``temper`` and that one the
  whole-area grid's prequential log score favours (``LikelihoodGrid.track_tempers``), on the
  whole-area grid alone (``temper_adaptive_refined`` False, the default) or on every grid.
* A refined grid's tempering is the whole-area grid's times ``fine_temper_scale``
  (``temper_refined`` over ``temper``, and ``looked_temper_factor`` per grid dropped after
  looks, :mod:`policies.bayes_refine`).
"""

from __future__ import annotations


class Tempering:
    """The grids' tempering (needs ``coarse``, ``grid``, ``params``, ``heard``, ``hist_rec``)."""

    def _start_tempers(self) -> None:
        """At ``reset``, the whole-area grid just made: the rule this search's tempering follows."""
        gp = self.params.grid
        self._temper_follows_losses = self.coarse.flat_terrain and gp.temper_flat is not None
        """flat ground: the grids' tempering is ``temper_flat``, following the share of beacons
        heard (``temper_flat_loss_exponent``); refined grids start from the whole-area grid's"""
        if self._temper_follows_losses:
            self.coarse.temper = gp.temper_flat
        self._temper_adapts = gp.temper_adaptive is not None and not self._temper_follows_losses
        """over relief with ``temper_adaptive``: the grids' tempering is ``temper`` or that, the
        one whose posterior predicted the whole-area grid's reports better (``_set_tempers``)"""
        if self._temper_adapts:
            self.coarse.track_tempers((gp.temper, gp.temper_adaptive))
        relief_refined = gp.temper_refined is not None and not self._temper_follows_losses
        self.fine_temper_scale = gp.temper_refined / self.coarse.temper if relief_refined else 1.0
        """the refined grids' tempering over the whole-area grid's (``temper_refined``, ``looked_temper_factor``)"""

    def _set_tempers(self) -> None:
        """Over flat ground the grids' tempering follows the share of beacons heard so far;
        over relief with ``temper_adaptive`` it is the tempering that has predicted the reports
        better (``LikelihoodGrid.preq_score``)."""
        if self._temper_follows_losses:
            self.coarse.temper = self._flat_tempering()
        elif self._temper_adapts:
            gp = self.params.grid
            lead = float(self.coarse.preq_score[1] - self.coarse.preq_score[0])
            self.coarse.temper = gp.temper_adaptive if lead > gp.temper_adaptive_margin else gp.temper
        else:
            return
        self.grid.temper = self.coarse.temper if self.grid is self.coarse else self._refined_temper()

    def _refined_temper(self) -> float:
        """A refined grid's tempering now: the whole-area grid's (over relief with
        ``temper_adaptive`` but not ``temper_adaptive_refined``, ``temper``) times
        ``fine_temper_scale``, at most 1 (``temper_refined`` over ``temper`` times an adaptive
        tempering can pass it)."""
        gp = self.params.grid
        own = gp.temper if self._temper_adapts and not gp.temper_adaptive_refined else self.coarse.temper
        return min(1.0, own * self.fine_temper_scale)

    def _flat_tempering(self) -> float:
        """Over flat ground: ``temper_flat`` while every beacon is heard, more as fewer are
        (``temper_flat / f ** temper_flat_loss_exponent``, up to ``max(temper_flat_max, temper_flat)``)."""
        gp = self.params.grid
        top = max(gp.temper_flat_max, gp.temper_flat)
        if self.heard == 0:
            return top
        f = self.heard / len(self.hist_rec)
        return min(top, gp.temper_flat * f ** -gp.temper_flat_loss_exponent)
