"""bayes's option sets, paired, on other worlds of a scenario: other terrain geometries (the
scenario's seed; ``python -m policies eval`` flies one, the scenario file's) and, with
``--person-off-m``, the person moved off the place the generator put them (north, the terrain
unchanged: in the canyon, out of the canyon onto the plateau).

Every arm flies the same searches: per geometry, ``--episodes`` shadowing fields and random
start bearings at the scenario's start distance. An arm is ``NAME=KEY=VALUE;KEY=VALUE``
(bayes options, read like ``--set bayes.KEY=VALUE``; nothing after the name is the defaults).

    python scripts/other_worlds.py --geometries 1,2,3 --episodes 40 --arm "default=" --arm "uniform=low_ground_prior=0"
    python scripts/other_worlds.py --geometries 7,1 --person-off-m 300 --arm "default=" --arm "uniform=low_ground_prior=0"

Prints a markdown table: per geometry and pooled, each arm's found share, median and mean
slots, and its mean difference from the first arm with its standard error.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

from policies.cli.eval import parse_bayes_arm

parse_arm = parse_bayes_arm  # (NAME=KEY=VALUE;... -> (NAME, bayes options))


def world(scenario: str, geometry: int, person_off_m: float = 0.0):
    """The scenario's task on terrain geometry ``geometry``, the person ``person_off_m`` north
    of where the generator put them (the terrain and the radio unchanged)."""
    from policies.tasks import make_task
    from sitl.world.channel import Channel

    task = make_task(scenario, seed=geometry)
    if person_off_m:
        sc = task.scenario
        person = (task.person_en_m[0], task.person_en_m[1] + float(person_off_m))
        ch = Channel(task.channel.terrain, person, sc.radio, task.altitude_m, np.random.SeedSequence([sc.seed, 2]))
        peak = float(ch.mean_power_dbm(np.array([[person[0], person[1], task.altitude_m]]))[0])
        task = replace(task, channel=ch, person_en_m=person, peak_dbm=peak)
    return task


def _search(job: tuple) -> dict:
    from policies.registry import make
    from policies.rollout import run_episode

    scenario, geometry, off, i, arms = job
    task = world(scenario, geometry, off).with_shadow_seed(geometry * 100003 + i)
    row = {"geometry": geometry, "search": i,
           "oracle": run_episode(make("oracle"), task, seed=i, start_mode="bearing").slots}
    for name, opts in arms.items():
        row[name] = run_episode(make("bayes", **opts), task, seed=i, start_mode="bearing").slots
    return row


def table(rows: list[dict], arms: list[str], budget: int = 600) -> str:
    lines = ["| geometry | oracle median | " + " | ".join(arms) + " |", "|---|---:|" + "---|" * len(arms)]
    for g in sorted({r["geometry"] for r in rows}) + ["all"]:
        sel = [r for r in rows if g == "all" or r["geometry"] == g]
        first = np.array([r[arms[0]] for r in sel], dtype=float)
        cells = []
        for name in arms:
            s = np.array([r[name] for r in sel], dtype=float)
            cell = f"{np.mean(s <= budget) * 100:.0f} %, median {np.median(s):g}, mean {s.mean():.1f}"
            if name != arms[0] and len(s) > 1:
                d = s - first
                cell += f", Δ {d.mean():+.1f} ± {d.std(ddof=1) / math.sqrt(len(d)):.1f}"
            cells.append(cell)
        oracle = np.median([r["oracle"] for r in sel])
        lines.append(f"| {g} | {oracle:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="canyon")
    ap.add_argument("--geometries", default="1,2,3", help="comma list of scenario seeds (terrain geometries)")
    ap.add_argument("--episodes", type=int, default=40, help="searches per geometry (default 40)")
    ap.add_argument("--person-off-m", type=float, default=0.0, help="move the person this far north (m)")
    ap.add_argument("--arm", action="append", type=parse_arm, default=[], help="NAME=KEY=VALUE;... (repeatable)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--json", action="store_true", help="print one JSON row per search instead of the table")
    args = ap.parse_args(argv)
    arms = dict(args.arm) or {"default": {}}
    try:
        geometries = [int(g) for g in args.geometries.split(",") if g.strip()]
    except ValueError:
        ap.error(f"--geometries {args.geometries!r}: comma-separated whole numbers expected")
    if not geometries or args.episodes < 1:
        ap.error("at least one geometry and one search each")
    from policies.registry import make

    for name, opts in arms.items():
        try:
            make("bayes", **opts)
        except (TypeError, ValueError) as exc:
            ap.error(f"arm {name!r}: {exc}")
    jobs = [(args.scenario, g, args.person_off_m, i, arms) for g in geometries for i in range(args.episodes)]
    rows = []
    if args.jobs > 1:
        with Pool(args.jobs) as pool:
            for k, row in enumerate(pool.imap_unordered(_search, jobs)):
                rows.append(row)
                print(f"search {k + 1}/{len(jobs)}", file=sys.stderr, flush=True)
    else:
        for k, job in enumerate(jobs):
            rows.append(_search(job))
            print(f"search {k + 1}/{len(jobs)}", file=sys.stderr, flush=True)
    rows.sort(key=lambda r: (r["geometry"], r["search"]))
    if args.json:
        for row in rows:
            print(json.dumps(row))
        return 0
    print(f"{args.scenario}: geometries {','.join(map(str, geometries))}, {args.episodes} searches each"
          + (f", the person {args.person_off_m:g} m north of the generator's place" if args.person_off_m else "")
          + "\n")
    print(table(rows, list(arms)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
