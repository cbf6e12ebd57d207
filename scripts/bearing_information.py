"""How much a flown path can tell about the bearing to the person, or near it about its
position: the Cramér-Rao bound of the simulator's own line-of-sight channel.

The person is ``d0`` away from the start at an unknown bearing. In dB a report is, to a
good approximation, Gaussian: the mean ``P0 - 10 n log10 d`` (the channel's LoS path loss),
plus the shadowing ``sigma(elevation) z(p)`` with z the channel's unit field, whose 2-D
correlation is exactly ``exp(-|p_i - p_j| / d_c)`` (so a path that returns somewhere learns
nothing new there), plus fading and the 1 dB RSSI rounding, independent per report. With a
covariance that does not depend on the parameters, the Fisher information is
``J = mu'^T Sigma^-1 mu'``; priors add their own information (the localiser's: P0 +- 3 dB
around the nominal, n +- 0.25). The bound on the bearing's standard deviation is
``sqrt((J^-1)[bearing, bearing])``:

* ``bearing only``: a genie knows the range, P0 and n; only the bearing is unknown;
* ``all unknown``: bearing, range, P0 and n, as the localiser has them.

On a given path no unbiased estimate of the bearing is more precise than the bound (the
priors enter as their own information, the Bayesian form). An adaptive policy picks its path
as it goes, so the table bounds what each of these paths can tell, not every search. Paths,
each ``k`` slots of ``speed x slot`` metres from the start, the person due north:

* ``toward``: straight at the person (the oracle's path);
* ``across``: straight east, across the line of sight;
* ``diagonal``: 45 degrees off the line of sight;
* ``circle``: a loop of radius ``--circle-m`` through the start.

``--near`` bounds the person's position instead, for patterns flown around the person and
centred on it (as if the policy already knew where to fly): a circle, a star of straight passes
through the person, a lawnmower. The table gives the semi-major axis of the bound's 95 %
ellipse. The shadowing is a field over the ground, so flying the same ground again adds
only the fading's information and the bound saturates. Only new ground tells more, and
far from the person the power's slope, and so what that ground tells, fades.

    python scripts/bearing_information.py                   # plain, 6 km
    python scripts/bearing_information.py --scenario plain_08r --slots 25,50,100,200 --json
    python scripts/bearing_information.py --near --near-size 300,500,800
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

PATHS = ("toward", "across", "diagonal", "circle")


def _trigamma(x: float) -> float:
    """psi'(x) by recurrence to x >= 6 and the asymptotic series (enough digits here)."""
    acc = 0.0
    while x < 6.0:
        acc += 1.0 / (x * x)
        x += 1.0
    x2 = x * x
    return acc + 1.0 / x + 1.0 / (2 * x2) + 1.0 / (6 * x2 * x) - 1.0 / (30 * x2 * x2 * x)


def channel_facts(task) -> dict[str, float]:
    """The numbers of the channel model the bound needs, read from the task's own radio."""
    r = task.channel.radio
    k = 10.0 ** (r.rician_k_db / 10.0)
    m = (k + 1.0) ** 2 / (2.0 * k + 1.0) * max(r.fading_samples_per_packet, 1.0)
    fading_db = 10.0 / math.log(10.0) * math.sqrt(_trigamma(m))  # sd of 10 log10 Gamma(m, 1/m)
    return {
        "n": float(r.n_los),
        "sigma0_db": float(r.sigma_los_db),
        "sigma_floor_db": float(r.sigma_floor_los_db),
        "sigma_elevation_deg": float(r.sigma_elevation_deg),
        "decorrelation_m": float(r.decorrelation_m),
        "fading_db": fading_db,
        "rounding_db": 1.0 / math.sqrt(12.0),
        "altitude_m": float(task.altitude_m),
        "antenna_m": float(r.antenna_height_m),
        "step_m": float(task.step_m),
    }


def flight_path(kind: str, slots: int, step_m: float, circle_m: float = 500.0) -> np.ndarray:
    """(slots + 1, 2) report positions (east, north) of one path family, start at the origin."""
    s = np.arange(slots + 1) * step_m
    if kind == "toward":
        return np.column_stack([np.zeros_like(s), s])
    if kind == "across":
        return np.column_stack([s, np.zeros_like(s)])
    if kind == "diagonal":
        return np.column_stack([s, s]) / math.sqrt(2.0)
    if kind == "circle":  # centre east of the start, counter-clockwise from the start
        a = s / circle_m
        return np.column_stack([circle_m * (1.0 - np.cos(a)), circle_m * np.sin(a)])
    raise ValueError(f"unknown path {kind!r}; choose from {', '.join(PATHS)}")


def _mean_db(pts: np.ndarray, person_en_m, p0_dbm: float, n: float, facts: dict[str, float]) -> np.ndarray:
    """Mean report (dB) at ``pts`` from a person at ``person_en_m``: LoS log-distance path loss."""
    h = facts["altitude_m"] - facts["antenna_m"]
    d2 = (pts[:, 0] - person_en_m[0]) ** 2 + (pts[:, 1] - person_en_m[1]) ** 2 + h * h
    return p0_dbm - 5.0 * n * np.log10(d2)


def _fisher(pts: np.ndarray, mean_of, theta: np.ndarray, steps: np.ndarray, person_en_m,
            facts: dict[str, float]) -> np.ndarray:
    """Fisher information of the reports at ``pts`` about ``theta``: mu'^T Sigma^-1 mu', mu' by
    central differences of ``mean_of(theta)``, Sigma the channel's shadowing (its elevation
    profile seen from the person, its exact 2-D correlation) plus fading and rounding."""
    grads = [(mean_of(theta + e * st) - mean_of(theta - e * st)) / (2.0 * st)
             for e, st in zip(np.eye(theta.size), steps, strict=True)]
    h = facts["altitude_m"] - facts["antenna_m"]
    elev = np.degrees(np.arctan2(h, np.hypot(pts[:, 0] - person_en_m[0], pts[:, 1] - person_en_m[1])))
    sig = facts["sigma_floor_db"] + (facts["sigma0_db"] - facts["sigma_floor_db"]) * \
        np.exp(-elev / facts["sigma_elevation_deg"])
    dist = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    cov = np.exp(-dist / facts["decorrelation_m"]) * sig[:, None] * sig[None, :]
    cov[np.diag_indices_from(cov)] += facts["fading_db"] ** 2 + facts["rounding_db"] ** 2
    w = np.linalg.solve(np.linalg.cholesky(cov), np.column_stack(grads))
    return w.T @ w


def _with_priors(fim: np.ndarray, p0_prior_sd_db: float, n_prior_sd: float) -> np.ndarray:
    """The information of (..., P0, n) plus that of the localiser's priors on P0 and n (the last two)."""
    full = fim.copy()
    full[-2, -2] += 1.0 / p0_prior_sd_db ** 2
    full[-1, -1] += 1.0 / n_prior_sd ** 2
    return full


def bearing_bound_deg(pts: np.ndarray, d0_m: float, facts: dict[str, float],
                      p0_prior_sd_db: float = 3.0, n_prior_sd: float = 0.25) -> tuple[float, float]:
    """(bearing only, all unknown) Cramér-Rao bounds on the bearing's sd, degrees, for reports
    at ``pts`` with the person ``d0_m`` due north of the origin. theta = (bearing rad, range m,
    P0 dBm, n)."""

    def mean_of(theta):
        phi, d0, p0, n = theta
        return _mean_db(pts, (d0 * math.sin(phi), d0 * math.cos(phi)), p0, n, facts)

    fim = _fisher(pts, mean_of, np.array([0.0, d0_m, 0.0, facts["n"]]), np.array([1e-4, 1e-2, 1e-3, 1e-4]),
                  (0.0, d0_m), facts)
    scale = float(np.abs(fim).max()) or 1.0
    if fim[0, 0] <= 1e-12 * scale:
        return math.inf, math.inf  # the path tells nothing about the bearing (by symmetry)
    genie = 1.0 / math.sqrt(fim[0, 0])
    try:
        var = float(np.linalg.inv(_with_priors(fim, p0_prior_sd_db, n_prior_sd))[0, 0])
    except np.linalg.LinAlgError:
        var = math.inf
    allu = math.sqrt(var) if var > 0 else math.inf
    return math.degrees(genie), math.degrees(allu)


NEAR_PATTERNS = ("circle", "star", "lawnmower")


def _along(waypoints: np.ndarray, slots: int, step_m: float) -> np.ndarray:
    """``slots + 1`` points every ``step_m`` along a polyline (its last point repeated past its end)."""
    seg = np.diff(waypoints, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(length)])
    s = np.minimum(np.arange(slots + 1) * step_m, cum[-1])
    i = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = (s - cum[i]) / np.maximum(length[i], 1e-9)
    return waypoints[i] + t[:, None] * seg[i]


def near_pattern(kind: str, slots: int, step_m: float, size_m: float = 300.0) -> np.ndarray:
    """(slots + 1, 2) report positions of a near-field pattern centred on the person (the
    origin), as if the policy already knew where to fly. ``size_m`` is the circle's radius, the
    star's arm and the lawnmower's half-side (lines ``size_m / 2`` apart)."""
    a = size_m
    if kind == "circle":
        ang = np.arange(slots + 1) * step_m / a
        return np.column_stack([a * np.cos(ang), a * np.sin(ang)])
    if kind == "star":  # passes through the person, each turned 3/8 of a turn from the last
        wps = []
        for k in range(64):
            th = k * 0.75 * math.pi
            u = np.array([math.cos(th), math.sin(th)])
            wps += [-a * u, a * u]
        return _along(np.array(wps), slots, step_m)
    if kind == "lawnmower":
        wps, ys = [], np.linspace(-a, a, 5)
        for rep in range(32):
            for j, y in enumerate(ys if rep % 2 == 0 else ys[::-1]):
                xs = (-a, a) if (j + rep) % 2 == 0 else (a, -a)
                wps += [(xs[0], y), (xs[1], y)] if rep % 2 == 0 else [(y, xs[0]), (y, xs[1])]
        return _along(np.array(wps, dtype=float), slots, step_m)
    raise ValueError(f"unknown near-field pattern {kind!r}; choose from {', '.join(NEAR_PATTERNS)}")


def position_bound_m(pts: np.ndarray, facts: dict[str, float], p0_prior_sd_db: float = 3.0,
                     n_prior_sd: float = 0.25) -> tuple[float, float]:
    """(position only, all unknown) Cramér-Rao bounds for reports at ``pts`` with the person at
    the origin: the semi-major axis of the 95 % ellipse of the position's bound, metres.
    theta = (east m, north m, P0 dBm, n)."""

    def mean_of(theta):
        return _mean_db(pts, theta[:2], theta[2], theta[3], facts)

    fim = _fisher(pts, mean_of, np.array([0.0, 0.0, 0.0, facts["n"]]), np.array([0.1, 0.1, 1e-3, 1e-4]),
                  (0.0, 0.0), facts)
    chi2_95 = 5.991  # two degrees of freedom

    def semi_major(c2: np.ndarray) -> float:
        lam = float(np.linalg.eigvalsh(c2).max())
        return math.sqrt(chi2_95 * lam) if lam > 0 else math.inf

    try:
        genie = semi_major(np.linalg.inv(fim[:2, :2]))
        allu = semi_major(np.linalg.inv(_with_priors(fim, p0_prior_sd_db, n_prior_sd))[:2, :2])
    except np.linalg.LinAlgError:
        return math.inf, math.inf
    return genie, allu


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/bearing_information.py",
                                 description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="plain", help="scenario name or TOML path (a line-of-sight plain)")
    ap.add_argument("--slots", default=None,
                    help="comma-separated path lengths, slots (default 10,25,50,100,150; --near 25,50,100,200,400)")
    ap.add_argument("--paths", default=None,
                    help=f"comma-separated, from {', '.join(PATHS)} (--near: {', '.join(NEAR_PATTERNS)})")
    ap.add_argument("--circle-m", type=float, default=500.0, help="radius of the circle path, m")
    ap.add_argument("--near", action="store_true",
                    help="bound the person's position instead, for patterns flown around the person")
    ap.add_argument("--near-size", default="300,500",
                    help="--near: comma-separated pattern sizes, m (circle radius, star arm, lawnmower half-side)")
    ap.add_argument("--json", action="store_true", help="one JSON object per path and length")
    args = ap.parse_args(argv)
    families = NEAR_PATTERNS if args.near else PATHS
    try:
        slots = [int(s) for s in (args.slots or ("25,50,100,200,400" if args.near else "10,25,50,100,150"))
                 .split(",") if s.strip()]
        if not slots or min(slots) < 1:
            raise ValueError("need positive slot counts")
        paths = [p.strip() for p in (args.paths or ",".join(families)).split(",") if p.strip()]
        for p in paths:
            if p not in families:
                raise ValueError(f"unknown {'pattern' if args.near else 'path'} {p!r}; choose from "
                                 f"{', '.join(families)}")
        sizes = [float(x) for x in args.near_size.split(",") if x.strip()]
        if args.near and (not sizes or min(sizes) <= 0):
            raise ValueError("--near-size needs positive sizes in metres")
    except ValueError as exc:
        print(f"bearing_information: {exc}", file=sys.stderr)
        return 2
    from policies.tasks import TaskError, make_task

    try:
        task = make_task(args.scenario)
    except (TaskError, FileNotFoundError, KeyError, ValueError) as exc:
        print(f"bearing_information: scenario {args.scenario!r}: {exc}", file=sys.stderr)
        return 2
    relief = float(np.ptp(task.channel.terrain.heights_m))
    if relief > 20.0:
        print(f"bearing_information: note: {args.scenario!r} has {relief:.0f} m of relief; this bound models "
              f"line of sight only (no walls, no diffraction)", file=sys.stderr)
    facts = channel_facts(task)
    header = (f"shadowing {facts['sigma0_db']:g} -> {facts['sigma_floor_db']:g} dB over elevation, "
              f"d_c {facts['decorrelation_m']:g} m, fading {facts['fading_db']:.2f} dB, n {facts['n']:g}")

    def fmt(v, unit=""):
        return "unbounded" if v is None else f"{v:.1f}{unit}"

    def num(v):
        return None if math.isinf(v) else round(v, 2)

    rows = []
    if args.near:
        for p in paths:
            for size in sizes:
                for k in slots:
                    genie, allu = position_bound_m(near_pattern(p, k, facts["step_m"], size), facts)
                    rows.append({"scenario": args.scenario, "pattern": p, "size_m": size, "slots": k,
                                 "position_only_r95_m": num(genie), "all_unknown_r95_m": num(allu)})
        if args.json:
            for r in rows:
                print(json.dumps(r))
            return 0
        print(f"position bound near the person on {args.scenario} (patterns centred on the person; "
              f"found radius {task.found_radius_m:g} m); {header}")
        print("semi-major axis of the 95 % ellipse of the bound: position only (a genie knows P0 and n) / all unknown")
        print("| pattern | size (m) | " + " | ".join(f"{k} slots" for k in slots) + " |")
        print("|---|---:|" + "---:|" * len(slots))
        for p in paths:
            for size in sizes:
                cells = [f"{fmt(r['position_only_r95_m'])} / {fmt(r['all_unknown_r95_m'])}" for r in rows
                         if r["pattern"] == p and r["size_m"] == size]
                print(f"| {p} | {size:g} | " + " | ".join(cells) + " |")
        return 0
    d0 = task.start_distance_m
    for p in paths:
        for k in slots:
            genie, allu = bearing_bound_deg(flight_path(p, k, facts["step_m"], args.circle_m), d0, facts)
            rows.append({"scenario": args.scenario, "path": p, "slots": k,
                         "bearing_only_deg": num(genie), "all_unknown_deg": num(allu)})
    if args.json:
        for r in rows:
            print(json.dumps(r))
        return 0
    print(f"bearing bound on {args.scenario}: person {d0:.0f} m away, oracle {task.oracle_slots} slots; {header}")
    print(f"a search within 1.3 x the oracle has {math.floor(0.3 * task.oracle_slots)} slots beyond the oracle's "
          f"straight flight, which itself tells nothing about the bearing")
    print("| path | slots | bearing sd, bearing only (deg) | bearing sd, all unknown (deg) |")
    print("|---|---:|---:|---:|")
    for r in rows:
        print(f"| {r['path']} | {r['slots']} | {fmt(r['bearing_only_deg'])} | {fmt(r['all_unknown_deg'])} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
