"""Where bayes believes the person is, slot by slot: the whole-area grid's position posterior
at a few slots of one seeded search, drawn over the area with the path flown so far and the
person, one row per option set (arm), so two settings can be compared by eye.

    python scripts/posterior_snapshots.py --search 2 --out out/posterior.png
    python scripts/posterior_snapshots.py --search 2 --slots 0,7,15,31 \\
        --arm "before=los_low_ground=false;predict_subcells=false" --arm "after=" --out out/posterior.png

The search is ``python -m policies eval``'s search ``--search`` of ``--seed`` (random start
bearing at the scenario's distance). The colour is log10 of each cell's posterior mass
(1e-5 and below black; one colour bar for all panels); the axes are in km (labelled on the
outer panels); the white cross and dashed circle are bayes's ``estimate()`` at that slot and
its 95 % radius, to scale; each panel's title gives the slot, the posterior's mass within
200 m of the person, the drone's distance to them and the 95 % radius.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from policies.cli.eval import parse_bayes_arm  # noqa: E402


def snapshots(scenario: str, seed: int, search: int, slots: list[int], options: dict,
              estimates: dict | None = None) -> tuple[list, object, int]:
    """Fly the search with bayes (``options``); (the whole-area grid, its posterior, the path
    so far and the slot) at each of ``slots`` the search reached, the task, the slots it took.
    ``estimates``, when given, gets ``slot -> policy.estimate()`` (an ``Estimate`` or None) at
    each of those slots."""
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
            if estimates is not None:
                estimates[slot] = pol.estimate()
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
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    fig, axes = plt.subplots(len(arms), len(slots), figsize=(3.1 * len(slots) + 1.2, 3.3 * len(arms) + 0.9),
                             squeeze=False, sharex=True, sharey=True, layout="constrained")
    km = FuncFormatter(lambda v, _: f"{v / 1000:g}")
    im = None
    for row, (name, opts) in enumerate(arms):
        ests: dict = {}
        taken, task, found_at = snapshots(args.scenario, args.seed, args.search, slots, opts, ests)
        person = np.asarray(task.person_en_m, dtype=float)
        for col, slot in enumerate(slots):
            ax = axes[row][col]
            ax.xaxis.set_major_formatter(km)
            ax.yaxis.set_major_formatter(km)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.yaxis.set_major_locator(MaxNLocator(4))
            ax.tick_params(labelsize=7)
            if row == len(arms) - 1:
                ax.set_xlabel("east (km)", fontsize=8)
            if col == 0:
                ax.set_ylabel(f"{name}\nnorth (km)", fontsize=8)
            hit = [t for t in taken if t[0] == slot]
            if not hit:
                ax.set_facecolor("0.92")
                ax.set_aspect("equal")
                ax.text(0.5, 0.5, f"slot {slot} not reached:\nfound at slot {found_at}", transform=ax.transAxes,
                        ha="center", va="center", fontsize=8)
                ax.set_title(f"{name}, slot {slot}", fontsize=8)
                continue
            _, g, post, path = hit[0]
            img = np.log10(np.maximum(post.reshape(g.shape), 1e-8))
            im = ax.imshow(img, origin="lower", extent=[g.e.min(), g.e.max(), g.n.min(), g.n.max()],
                           vmin=-5, vmax=0, cmap="magma")
            ax.plot(path[:, 0], path[:, 1], "-", color="cyan", lw=1.2)
            ax.plot(*path[-1], "o", color="cyan", ms=3)
            ax.plot(*person, "*", color="lime", ms=11, mec="k", mew=0.5)
            est = ests.get(slot)
            r95 = ""
            if est is not None:
                ax.plot(est.east_m, est.north_m, "+", color="white", ms=9, mew=1.6)
                ax.add_patch(Circle((est.east_m, est.north_m), est.radius95_m, fill=False, color="white", lw=1.0,
                                    ls="--"))
                r95 = f", r95 {est.radius95_m:.0f} m"
            ax.set(xlim=(g.e.min(), g.e.max()), ylim=(g.n.min(), g.n.max()), aspect="equal")  # (a circle is clipped)
            near = float(post[np.hypot(g.e - person[0], g.n - person[1]) < 200.0].sum())
            ax.set_title(f"{name}, slot {slot}: {near:.2f} within 200 m,\n"
                         f"{float(np.hypot(*(path[-1] - person))):.0f} m off{r95}", fontsize=8)
        print(f"{name}: found at slot {found_at}" if found_at <= task.max_slots else f"{name}: not found")
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.8, label="log10 posterior mass per cell (1e-5 and below: black)")
    keys = [Line2D([], [], color="cyan", lw=1.2, marker="o", ms=3, label="path flown, the drone"),
            Line2D([], [], ls="none", marker="*", color="lime", mec="k", ms=10, label="the person"),
            Line2D([], [], ls="--", marker="+", color="0.2", ms=9, label="estimate() and its 95 % radius (to scale)")]
    fig.legend(handles=keys, loc="outside lower center", ncol=3, fontsize=8)
    fig.suptitle(f"bayes's whole-area posterior, {args.scenario} search {args.search} of seed {args.seed}",
                 fontsize=9)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
