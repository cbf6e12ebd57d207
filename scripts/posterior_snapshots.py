"""Where bayes believes the person is, slot by slot: the whole-area grid's position posterior
at a few slots of one seeded search, drawn over the area with the path flown so far and the
person, one row per option set (arm), so two settings can be compared by eye.

    python scripts/posterior_snapshots.py --search 2 --out out/posterior.png
    python scripts/posterior_snapshots.py --search 2 --slots 0,7,15,31 \\
        --arm "before=los_low_ground=false;predict_subcells=false" --arm "after=" --out out/posterior.png

The search is ``python -m policies eval``'s search ``--search`` of ``--seed`` (random start
bearing at the scenario's distance). The colour is log10 of each cell's posterior mass
(1e-5 and below black); each panel's title gives the slot, the posterior's mass within 200 m
of the person and the drone's distance to them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from policies.cli.eval import parse_bayes_arm  # noqa: E402


def snapshots(scenario: str, seed: int, search: int, slots: list[int], options: dict) -> tuple[list, object, int]:
    """Fly the search with bayes (``options``); (the whole-area grid, its posterior, the path
    so far and the slot) at each of ``slots`` the search reached, the task, the slots it took."""
    from policies.bayes import BayesPolicy
    from policies.evaluation import episode_task
    from policies.rollout import run_episode
    from policies.tasks import make_task

    task = episode_task(make_task(scenario), seed, search)
    pol = BayesPolicy(seed=0, **options)
    want, taken, path = set(slots), [], []
    orig = pol.act

    def act(history):
        cmd = orig(history)
        path.append(history[-1].pos_enu_m[:2])
        slot = len(history) - 1
        if slot in want:
            post = pol._post if pol.grid is pol.coarse else pol.coarse.position_posterior()
            taken.append((slot, pol.coarse, post.copy(), np.array(path)))
        return cmd

    pol.act = act
    res = run_episode(pol, task, seed=seed + search, start_mode="bearing")
    return taken, task, res.slots


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="canyon")
    ap.add_argument("--seed", type=int, default=0, help="the evaluation's seed")
    ap.add_argument("--search", type=int, default=2, help="which of its searches (0-based)")
    ap.add_argument("--slots", default="0,7,15,31", help="comma list of slots to draw")
    ap.add_argument("--arm", action="append", type=parse_bayes_arm, default=None,
                    help="NAME=KEY=VALUE;... bayes options, one row each (repeatable; default: the defaults)")
    ap.add_argument("--out", type=Path, required=True, help="PNG to write")
    args = ap.parse_args(argv)
    try:
        slots = sorted({int(s) for s in args.slots.split(",") if s.strip()})
    except ValueError:
        ap.error(f"--slots {args.slots!r}: a comma list of whole numbers expected")
    if not slots or slots[0] < 0:
        ap.error("--slots: at least one slot, none negative")
    arms = args.arm or [("defaults", {})]

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(arms), len(slots), figsize=(3.3 * len(slots), 3.5 * len(arms)), squeeze=False)
    for row, (name, opts) in enumerate(arms):
        taken, task, found_at = snapshots(args.scenario, args.seed, args.search, slots, opts)
        person = np.asarray(task.person_en_m, dtype=float)
        for col, slot in enumerate(slots):
            ax = axes[row][col]
            ax.set_xticks([])
            ax.set_yticks([])
            hit = [t for t in taken if t[0] == slot]
            if not hit:
                ax.set_title(f"{name}: found at slot {found_at}", fontsize=8)
                continue
            _, g, post, path = hit[0]
            img = np.log10(np.maximum(post.reshape(g.shape), 1e-8))
            ax.imshow(img, origin="lower", extent=[g.e.min(), g.e.max(), g.n.min(), g.n.max()],
                      vmin=-5, vmax=0, cmap="magma")
            ax.plot(path[:, 0], path[:, 1], "-", color="cyan", lw=1.2)
            ax.plot(*path[-1], "o", color="cyan", ms=3)
            ax.plot(*person, "*", color="lime", ms=11)
            near = float(post[np.hypot(g.e - person[0], g.n - person[1]) < 200.0].sum())
            ax.set_title(f"{name}, slot {slot}: {near:.2f} within 200 m, "
                         f"{float(np.hypot(*(path[-1] - person))):.0f} m off", fontsize=8)
        print(f"{name}: found at slot {found_at}" if found_at <= task.max_slots else f"{name}: not found")
    fig.suptitle(f"bayes's whole-area posterior (log10 mass), {args.scenario} search {args.search} "
                 f"of seed {args.seed}; star: the person", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.95), h_pad=2.0)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=80)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
