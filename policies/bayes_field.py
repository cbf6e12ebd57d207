"""The shadowing as a field over the flown ground: the likelihood model behind
``BayesParams.field_cell_m`` (off by default; docs/RESULTS.md, eleventh round).

The world's shadowing is a field over the ground, so a return to flown ground repeats it,
where the grid's AR(1) along the path counts it as largely new. Here every received report's
shadowing is one Gaussian process over the drone's positions (exp(-distance / decorrelation)),
with one covariance shared by every hypothesis (its spread taken at the posterior mean's
elevation, an approximation), plus the fading. Per hypothesis the report is
P0 - 10 n log10 d(cell) + shadowing + fading, with P0 ~ N(m0, p00) integrated out (a rank-one
term). The marginal is kept exactly and incrementally: one new row of the inverse Cholesky
factor per report, and one whitened residual per hypothesis.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


class FlownGroundField:
    """Gaussian-process log-likelihood of received reports, per hypothesis (any array shape
    ``m0.shape``, cells last), up to a constant shared by all hypotheses."""

    def __init__(self, m0: np.ndarray, p00: np.ndarray, score0: np.ndarray, capacity: int,
                 decorrelation_m: float, fading_db: float):
        cap = int(capacity)
        shape = m0.shape
        self.t = 0
        """reports held"""
        self.capacity = cap
        self.decorrelation_m = float(decorrelation_m)
        self.fading_db = float(fading_db)
        self.pos = np.zeros((cap, 2))
        self.sig = np.zeros(cap)
        self.linv = np.zeros((cap, cap))
        """the inverse of the shared covariance's Cholesky factor"""
        self.v = np.zeros(cap)
        """L^-1 1 (the direction P0 moves every report)"""
        self.vv = 0.0
        self.w = np.zeros((cap,) + shape)
        """L^-1 r per hypothesis: the whitened residuals"""
        self.q = np.zeros(shape)
        self.s = np.zeros(shape)
        self.m0, self.p00 = m0.copy(), p00.copy()
        """P0's prior per hypothesis (the filter's state when the field model started)"""
        self.score0 = score0.copy()
        """every score that is not the field model's (the reports before it, lost beacons, detection)"""

    @property
    def full(self) -> bool:
        return self.t >= self.capacity

    def absorb(self, pe: float, pn: float, prx: float, a_los: np.ndarray, sig: float) -> None:
        """One received report at (pe, pn): ``a_los`` the path loss 10 n log10 d per hypothesis,
        ``sig`` the shadowing spread (dB) this report gets in the shared covariance."""
        t = self.t
        dist = np.hypot(self.pos[:t, 0] - pe, self.pos[:t, 1] - pn)
        k = sig * self.sig[:t] * np.exp(-dist / self.decorrelation_m)
        l_row = self.linv[:t, :t] @ k  # the new row of the Cholesky factor, L[t, :t]
        l_tt = math.sqrt(max(sig * sig + self.fading_db ** 2 - float(l_row @ l_row), 1e-6))
        self.linv[t, :t] = -(l_row @ self.linv[:t, :t]) / l_tt
        self.linv[t, t] = 1.0 / l_tt
        v_t = (1.0 - float(l_row @ self.v[:t])) / l_tt
        r = prx + a_los - self.m0  # the residual with P0 at its prior mean, per hypothesis
        w = (r - np.tensordot(l_row, self.w[:t], axes=1)) / l_tt
        self.w[t] = w
        self.v[t] = v_t
        self.q += w * w
        self.s += v_t * w
        self.vv += v_t * v_t
        self.pos[t] = (pe, pn)
        self.sig[t] = sig
        self.t = t + 1

    def loglik(self) -> np.ndarray:
        """The Gaussian quadratic form with P0 integrated out, per hypothesis."""
        return -0.5 * (self.q - self.s ** 2 / (1.0 / self.p00 + self.vv)) - 0.5 * np.log1p(self.p00 * self.vv)

    def interpolated(self, lerp: Callable[[np.ndarray], np.ndarray]) -> FlownGroundField:
        """The same reports on another set of cells: the shared part copied, the per-hypothesis
        part interpolated by ``lerp`` (cells on the last axis)."""
        out = FlownGroundField.__new__(FlownGroundField)
        out.__dict__.update(self.__dict__)
        for name in ("pos", "sig", "linv", "v"):
            setattr(out, name, getattr(self, name).copy())
        for name in ("q", "s", "m0", "p00", "score0"):
            setattr(out, name, lerp(getattr(self, name)))
        w = lerp(self.w[: self.t])
        out.w = np.zeros((self.capacity,) + w.shape[1:])
        out.w[: self.t] = w
        return out
