"""The person's place prior on a :class:`policies.bayes_grid.LikelihoodGrid`'s cells: the
map's ground probed inside each cell (its heights and relief) and the low-ground prior built
from them (``low_ground_prior``), the same density on every grid of a search. A mixin: it
reads the grid's ``e``, ``n``, ``cell_m``, ``inside`` and ``terrain``, and sets ``log_place``."""

from __future__ import annotations

import numpy as np


class GroundPrior:
    """The map's ground in each cell and the low-ground prior over the cells (see the module)."""

    def cell_heights_m(self, probes: int) -> np.ndarray:
        """The map's ground at ``probes`` x ``probes`` points inside each cell, (C, probes²)."""
        off = (np.arange(probes) + 0.5) / probes * self.cell_m - 0.5 * self.cell_m
        oe, on = np.meshgrid(off, off)
        h = np.asarray(self.terrain.height_at((self.e[:, None] + oe.ravel()[None, :]).ravel(),
                                              (self.n[:, None] + on.ravel()[None, :]).ravel()), dtype=float)
        return h.reshape(self.e.size, -1)

    def set_place_prior(self, lowest_m: float, scale_m: float, weight: float,
                        heights_m: np.ndarray | None = None) -> None:
        """The person's prior over this grid's cells: a density proportional to
        1 + weight exp(-(h - lowest_m) / scale_m) over the map's ground h, averaged over each
        cell (probed about every 10 m, or ``heights_m`` as ``cell_heights_m`` gives them). The
        same density on every grid of a search (its terms fixed by the whole-area grid,
        ``start_place_prior``), so a refined grid's prior is the whole-area one's, sharper."""
        if heights_m is None:
            heights_m = self.cell_heights_m(self._place_probes())
        dens = 1.0 + weight * np.exp(-(heights_m - lowest_m) / scale_m).mean(axis=1)
        self.log_place = np.log(dens)

    def start_place_prior(self, share: float, scale_m: float) -> tuple[float, float, float]:
        """The whole-area grid's low-ground prior (``low_ground_prior``): its terms (lowest
        ground m, scale m, weight), the weight putting ``share`` of the area's mass on the
        low-ground term, set on this grid and returned for the refined grids."""
        h = self.cell_heights_m(self._place_probes())
        lowest = float(h[self.inside].min())
        low = float(np.exp(-(h[self.inside] - lowest) / scale_m).mean())
        terms = (lowest, float(scale_m), share / (1.0 - share) / max(low, 1e-12))
        self.set_place_prior(*terms, heights_m=h)
        return terms

    def _place_probes(self) -> int:
        """Ground probes a cell side for the place prior: about every 10 m, 2 to 8."""
        return int(np.clip(round(self.cell_m / 10.0), 2, 8))

    def cell_relief_m(self, probes: int = 8) -> np.ndarray:
        """How far the map's ground spans (highest less lowest) inside each cell, probed at
        ``probes`` x ``probes`` points."""
        return np.ptp(self.cell_heights_m(probes), axis=1)
