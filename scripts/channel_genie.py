"""How much a search's reports say about where the person is, under the world's own channel:
a genie filter run beside bayes on the reports bayes's own searches received.

The genie knows what the simulator knows and a rescue team does not: the terrain's exact rays
from every hypothesis (knife-edge loss, LoS), the radio (exponents, reference power, fading),
the shadowing's spread against elevation and its exponential correlation over the drone's
path, which it integrates out exactly (a Gaussian process over the report positions). Its
hypotheses are the low ground (under ``--floor-m`` above the map's lowest point) at
``--spacing-m``, optionally with the rest of the area at three times the spacing
(``--whole-area``), with a prior uniform per square metre, and with ``--with-person`` the
person's own point among them (weighed as one low-ground point): where no hypothesis lies
near enough to the person to predict its reports, that one does. It flies nothing: bayes flies, and
at each checkpoint slot the table gives both posteriors' mass within 100 and 200 m of the
person, their 95 % radius about the mean, and the mean's error.

Knobs that take the genie's knowledge away one piece at a time: ``--p0-sd`` (the reference
power unknown, a Gaussian offset shared by all reports, integrated out), ``--nlos-sd`` (an
extra offset shared by the NLoS reports), ``--temper`` (the log-likelihood weighed as bayes
weighs its own).

    python scripts/channel_genie.py --episodes 0,108
    python scripts/channel_genie.py --episodes 0 --checkpoints 20,25,30 --p0-sd 3 --temper 0.5
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task

MEAS_VAR_DB2 = 0.5
"""variance of a report's signal power about the true one (the RSSI register's whole dB, the
SNR estimate's spread)"""


def fading_moments(channel, los: bool, draws: int = 400_000) -> tuple[float, float]:
    """Mean and variance (dB, dB^2) of a packet's fading in LoS or not, from the channel's own
    draws (``Channel.fading_db``)."""
    x = channel.fading_db(np.full(draws, los), np.random.default_rng(1))
    return float(x.mean()), float(x.var())


class ChannelGenie:
    """The exact-channel posterior over hypotheses ``hyp_en`` (H, 2) with prior weights ``prior``."""

    def __init__(self, task, hyp_en: np.ndarray, prior: np.ndarray, p0_sd_db: float = 0.0,
                 nlos_sd_db: float = 0.0, temper: float = 1.0):
        ch = task.channel
        self.ch, self.terrain, self.radio = ch, ch.terrain, ch.radio
        self.altitude_m = task.altitude_m
        self.e, self.n = np.asarray(hyp_en[:, 0], float), np.asarray(hyp_en[:, 1], float)
        ground = np.asarray(self.terrain.height_at(self.e, self.n), float)
        self.tx = np.stack([self.e, self.n, ground + self.radio.antenna_height_m], axis=1)
        self.log_prior = np.log(np.asarray(prior, float) / np.sum(prior))
        self.p0_sd, self.nlos_sd, self.temper = float(p0_sd_db), float(nlos_sd_db), float(temper)
        self.fad_los, self.fad_nlos = fading_moments(ch, True), fading_moments(ch, False)

    def model(self, drone_en) -> tuple[np.ndarray, ...]:
        """Per hypothesis, for a report from ``drone_en`` at the flight altitude: the mean power
        with the fading's mean (dBm), the shadowing's spread (dB), the fading's variance, LoS."""
        r = self.radio
        p = np.array([drone_en[0], drone_en[1], self.altitude_m], float)
        nu = self.terrain.fresnel_nu(self.tx, p[None, :], r.wavelength_m, max_samples=192)
        mean = self.ch._mean_from_nu(p[None, :], nu, tx_enu_m=self.tx)
        los = nu <= 0.0
        rel = p[None, :] - self.tx
        elev = np.degrees(np.arctan2(rel[:, 2], np.hypot(rel[:, 0], rel[:, 1])))
        sigma = self.ch.shadowing_sigma_db(elev, los)
        fm = np.where(los, self.fad_los[0], self.fad_nlos[0])
        fv = np.where(los, self.fad_los[1], self.fad_nlos[1])
        return mean + fm, sigma, fv, los

    def posterior(self, pos_en: np.ndarray, signal_dbm: np.ndarray, received: np.ndarray) -> np.ndarray:
        """The posterior over the hypotheses after the reports from ``pos_en`` (T, 2): each heard
        one's signal power, the lost ones censored at the demodulation floor."""
        cols = [self.model(p) for p in pos_en]
        mu, sg, fv, los = (np.array([c[j] for c in cols]).T for j in range(4))  # (H, T) each
        ll = np.zeros(self.e.size)
        heard = np.flatnonzero(received)
        if heard.size:
            xy = pos_en[heard]
            dist = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
            corr = np.exp(-dist / self.radio.decorrelation_m)
            s = sg[:, heard]
            cov = s[:, :, None] * corr[None] * s[:, None, :]
            cov = cov + np.eye(heard.size)[None] * (fv[:, heard] + MEAS_VAR_DB2)[:, :, None]
            if self.p0_sd:
                cov = cov + self.p0_sd ** 2
            if self.nlos_sd:
                a = 1.0 - los[:, heard].astype(float)
                cov = cov + self.nlos_sd ** 2 * a[:, :, None] * a[:, None, :]
            chol = np.linalg.cholesky(cov)
            z = np.linalg.solve(chol, (signal_dbm[heard][None, :] - mu[:, heard])[:, :, None])[:, :, 0]
            ll += -0.5 * (z ** 2).sum(axis=1) - np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        lost = np.flatnonzero(~np.asarray(received, bool))
        if lost.size:
            floor = self.radio.noise_dbm + self.radio.demod_floor_db
            z = (floor - mu[:, lost]) / np.sqrt(sg[:, lost] ** 2 + fv[:, lost] + MEAS_VAR_DB2)
            phi = 0.5 * np.vectorize(math.erfc)(-z / math.sqrt(2.0))
            ll += np.log(np.maximum(phi, 1e-300)).sum(axis=1)
        lp = self.temper * ll + self.log_prior
        w = np.exp(lp - lp.max())
        return w / w.sum()


def hypotheses(task, spacing_m: float, floor_m: float, whole_area: bool) -> tuple[np.ndarray, np.ndarray]:
    """(points (H, 2), prior weights): the low ground inside the geofence at ``spacing_m``, and with
    ``whole_area`` the rest of it at three times that, each weighed by the area it stands for."""
    c, rad = np.asarray(task.fence_center_en_m, float), float(task.fence_radius_m)

    def lattice(step):
        xs = np.arange(-rad, rad + 1e-6, step)
        e, n = (a.ravel() for a in np.meshgrid(c[0] + xs, c[1] + xs))
        keep = np.hypot(e - c[0], n - c[1]) <= rad
        return e[keep], n[keep]

    e, n = lattice(spacing_m)
    h = np.asarray(task.channel.terrain.height_at(e, n), float)
    low = h < float(task.channel.terrain.heights_m.min()) + floor_m
    pts, w = [np.stack([e[low], n[low]], axis=1)], [np.full(int(low.sum()), 1.0)]
    if whole_area:
        e3, n3 = lattice(3.0 * spacing_m)
        h3 = np.asarray(task.channel.terrain.height_at(e3, n3), float)
        high = h3 >= float(task.channel.terrain.heights_m.min()) + floor_m
        pts.append(np.stack([e3[high], n3[high]], axis=1))
        w.append(np.full(int(high.sum()), 9.0))
    return np.concatenate(pts), np.concatenate(w)


def with_person(pts: np.ndarray, prior: np.ndarray, task) -> tuple[np.ndarray, np.ndarray]:
    """The hypotheses and their prior weights with the person's own point added (weighed as
    one low-ground point, the area of one spacing squared)."""
    person = np.asarray(task.person_en_m, float)[None, :2]
    return np.concatenate([pts, person]), np.append(prior, 1.0)


def stats(w: np.ndarray, e: np.ndarray, n: np.ndarray, truth) -> tuple[float, float, float, float]:
    """(mass within 100 m of the person, within 200 m, 95 % radius about the mean, the mean's error)."""
    d = np.hypot(e - truth[0], n - truth[1])
    me, mn = float((w * e).sum()), float((w * n).sum())
    dm = np.hypot(e - me, n - mn)
    order = np.argsort(dm)
    r95 = float(dm[order][min(int(np.searchsorted(np.cumsum(w[order]), 0.95)), w.size - 1)])
    return float(w[d <= 100.0].sum()), float(w[d <= 200.0].sum()), r95, math.hypot(me - truth[0], mn - truth[1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("--scenario", default="canyon", help="scenario name (default: canyon)")
    ap.add_argument("--episodes", default="0", help="comma-separated episode numbers of the seed-0 evaluation (default: 0)")
    ap.add_argument("--checkpoints", default="1,5,10,15,20,25,30",
                    help="comma-separated report counts to compare the posteriors at (default: 1,5,...,30)")
    ap.add_argument("--spacing-m", type=float, default=20.0, help="the low ground's hypothesis spacing (default: 20)")
    ap.add_argument("--floor-m", type=float, default=5.0,
                    help="low ground: under this height above the map's lowest point (default: 5)")
    ap.add_argument("--whole-area", action="store_true", help="hypotheses over the rest of the area too")
    ap.add_argument("--with-person", action="store_true",
                    help="the person's own point among the hypotheses too (does the model hold there?)")
    ap.add_argument("--p0-sd", type=float, default=0.0, help="the reference power unknown, this spread (dB)")
    ap.add_argument("--nlos-sd", type=float, default=0.0, help="an unknown offset of the NLoS reports, this spread (dB)")
    ap.add_argument("--temper", type=float, default=1.0, help="the genie's log-likelihood weight (default: 1)")
    args = ap.parse_args(argv)
    try:
        episodes = [int(x) for x in args.episodes.split(",")]
        checks = sorted({int(x) for x in args.checkpoints.split(",")})
    except ValueError:
        ap.error("--episodes and --checkpoints take comma-separated whole numbers")
    if min(checks) < 1 or min(episodes) < 0:
        ap.error("--checkpoints count reports from 1, --episodes from 0")
    base = make_task(args.scenario)
    pts, prior = hypotheses(base, args.spacing_m, args.floor_m, args.whole_area)
    print(f"# {args.scenario}: {len(pts)} hypotheses; genie p0 sd {args.p0_sd} dB, NLoS sd {args.nlos_sd} dB, "
          f"temper {args.temper}", file=sys.stderr)
    print("| episode | slots | reports | distance (m) | genie m100 | m200 | r95 (m) | err (m) "
          "| bayes m100 | m200 | r95 (m) | err (m) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for i in episodes:
        task = episode_task(base, 0, i)
        hyp, hyp_prior = with_person(pts, prior, task) if args.with_person else (pts, prior)
        genie = ChannelGenie(task, hyp, hyp_prior, args.p0_sd, args.nlos_sd, args.temper)
        pol = BayesPolicy(seed=0)
        seen: list = []
        at: dict[int, tuple] = {}
        orig = pol.act

        def act(history, orig=orig, pol=pol, seen=seen, at=at, task=task):
            cmd = orig(history)
            if len(history) in checks:
                at[len(history)] = stats(pol._post, pol.grid.e, pol.grid.n, task.person_en_m)
            seen[:] = history
            return cmd

        pol.act = act
        res = run_episode(pol, task, seed=i, start_mode="bearing")
        pos = np.array([o.pos_enu_m[:2] for o in seen], float)
        sig = np.array([pol._signal_dbm(o) if o.received else 0.0 for o in seen])
        rec = np.array([bool(o.received) for o in seen])
        for k in checks:
            if k > len(seen):
                break
            g = stats(genie.posterior(pos[:k], sig[:k], rec[:k]), genie.e, genie.n, task.person_en_m)
            b = at[k]
            print(f"| {i} | {res.slots} | {k} | {res.distance_m[k - 1]:.0f} | {g[0]:.2f} | {g[1]:.2f} | {g[2]:.0f} | "
                  f"{g[3]:.0f} | {b[0]:.2f} | {b[1]:.2f} | {b[2]:.0f} | {b[3]:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
