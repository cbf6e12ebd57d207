"""The paper's own protocol for deep RL vs deep meta-RL: a new search environment with a
fixed radio geometry, where each policy learns on that environment's own searches, judged
by how many slots it needs to find the person after a given number of training searches.

For each geometry (the canyon, one start bearing, one shadowing field):

* ``rl``   - a fresh network trained on the geometry (the paper's Algorithm 1);
* ``meta`` - the shipped meta-trained network (trained on plains only, Algorithm 2's
  meta-training) adapted on the geometry with Algorithm 2's inner step inside each search
  and meta steps on the geometry's own searches;

* ``rl+init`` (with ``--rl-init FILE``, an ablation) - an ``rl`` network pre-trained on the
  same plains without meta-learning, fine-tuned like ``rl``: it separates what meta-learning
  adds from what any pre-training on plains adds;

all with the same learner and budget (PPO-clipped REINFORCE, see ``policies.train``), and
every ``--eval-every`` training slots both are judged on ``--eval-episodes`` fresh searches
of that geometry (new fading and beacon losses, the whole 600-slot battery).

    python scripts/paper_protocol.py                          # 4 bearings, rl and meta: ~27 min on 2 cores
    python scripts/paper_protocol.py --bearings 30 --steps 300000 --eval-every 100000

Prints one table row per geometry, algorithm and checkpoint, writes the rows as JSON lines
and a PNG of slots-to-find against training searches (``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from policies.learned.net import load_weights
from policies.train import TrainConfig, evaluate_net, train


def recipe(algo: str, bearing: float, shadow: int, seed: int, out: str, init_from: str | None, args) -> TrainConfig:
    return TrainConfig(algo=algo, scenarios=(args.scenario,), steps=args.steps, seed=seed, out=out, n_envs=128,
                       chunk_len=32, minibatches=4, epochs=4, clip=0.2, lr=args.lr, vf_coef=0.05, ent_coef=0.003,
                       bc_fraction=0.0, reward_mode="shaped", curriculum_start_frac=1.0, max_distance_frac=1.0,
                       start_bearing_deg=bearing, shadow_seed=shadow, init_from=init_from, radio_variants=0,
                       progress=False, checkpoint_every=1000, slot_budget_factor=6.0)


def one_geometry(job: tuple) -> list[dict]:
    arm, bearing, shadow, args = job
    logging.basicConfig(level=logging.WARNING)
    out = str(Path(args.out) / f"{arm.replace('+', '_')}_b{int(bearing)}_s{shadow}.pt")
    init = {"meta": args.meta_weights, "rl+init": args.rl_init}.get(arm)
    algo = "meta" if arm == "meta" else "rl"
    base = recipe(algo, bearing, shadow, args.seed, out, init, args)
    rows = []
    done, episodes, wall = 0, 0, 0.0
    marks = list(range(args.eval_every, args.steps + 1, args.eval_every))
    for i, mark in enumerate([0] + marks):
        if mark > 0:
            cfg = dataclasses.replace(base, steps=mark, resume=out if done > 0 else None)
            t0 = time.perf_counter()
            summary = train(cfg)
            wall += time.perf_counter() - t0
            done, episodes = summary["steps"], summary["episodes"]
            net, _ = load_weights(out)
        else:
            if init:
                net, _ = load_weights(init)
            else:
                import torch

                from policies.learned.net import NetConfig, PolicyNet

                torch.manual_seed(args.seed)
                net = PolicyNet(NetConfig(window=base.window, action_repeat=base.action_repeat))
        ev = evaluate_net(net, dataclasses.replace(base, slot_budget_factor=100.0), args.eval_episodes, 1000 + i, 1.0)
        rows.append({"algo": arm, "bearing_deg": bearing, "shadow_seed": shadow, "train_slots": done,
                     "train_episodes": episodes, "train_wall_s": round(wall, 1), "success": ev["success"],
                     "slots_median": ev["slots_median"], "eval_episodes": ev["episodes"]})
        print(f"{arm:7s} bearing {bearing:5.0f} shadow {shadow:2d}: {done:7d} slots, {episodes:5d} searches -> "
              f"success {ev['success']:.2f}, median {ev['slots_median']:.0f} slots", file=sys.stderr, flush=True)
    return rows


def oracle_slots(scenario: str) -> int:
    from policies.tasks import make_task

    return make_task(scenario).oracle_slots


GEOMETRY_STYLES = [("-", "o"), ("--", "s"), ("-.", "^"), (":", "D"), ((0, (5, 1, 1, 1)), "v"), ((0, (1, 2)), "P")]
"""Line style and marker of the i-th geometry (start bearing, shadowing field), cycled."""


def plot(rows: list[dict], path: Path, scenario: str) -> None:
    """Slots to find against training slots: a colour per arm (``policies.figures``'s policy
    colours), a line style and marker per geometry, both in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from policies.figures import policy_colour

    fig, ax = plt.subplots(figsize=(8, 4.6))
    arms = [a for a in ("rl", "meta", "rl+init") if any(r["algo"] == a for r in rows)]
    arms += [a for a in dict.fromkeys(r["algo"] for r in rows) if a not in arms]
    geos = sorted({(r["bearing_deg"], r["shadow_seed"]) for r in rows})
    style = {g: GEOMETRY_STYLES[j % len(GEOMETRY_STYLES)] for j, g in enumerate(geos)}
    for algo in arms:
        for g in geos:
            rr = sorted((r for r in rows if r["algo"] == algo and (r["bearing_deg"], r["shadow_seed"]) == g),
                        key=lambda r: r["train_slots"])
            if rr:
                ls, mk = style[g]
                ax.plot([r["train_slots"] / 1000 for r in rr], [r["slots_median"] for r in rr], ls=ls, marker=mk,
                        ms=4.5, lw=1.3, color=policy_colour(algo), alpha=0.85)
    oracle = oracle_slots(scenario)
    ax.axhline(oracle, color=policy_colour("oracle"), ls=(0, (1, 1)), lw=1.6)
    handles = [Line2D([], [], color=policy_colour(a), lw=2.5, label=a) for a in arms]
    handles.append(Line2D([], [], color=policy_colour("oracle"), ls=(0, (1, 1)), lw=1.6,
                          label=f"oracle ({oracle} slots)"))
    shadows = {g[1] for g in geos}
    handles += [Line2D([], [], color="0.35", ls=style[g][0], marker=style[g][1], ms=4.5,
                       label=f"bearing {g[0]:g}°" + ("" if len(shadows) == 1 else f", shadow {g[1]}")) for g in geos]
    shadow = f", shadow field {next(iter(shadows))}" if len(shadows) == 1 else ""
    ax.set(xlabel="training slots on the new geometry (thousands)", ylabel="slots to find (median, 601 = not found)",
           title=f"{scenario}{shadow}: each arm learning on one geometry's own searches\n"
                 "colour: the arm; line style and marker: the geometry (start bearing)")
    ax.grid(alpha=0.3)
    ax.legend(handles=handles, fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=" ".join(__doc__.split("\n\n")[0].split()),
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    ap.add_argument("--scenario", default="canyon")
    ap.add_argument("--bearings", default="30,120,210,300", help="start bearings, deg from east (one geometry each)")
    ap.add_argument("--shadow-seed", type=int, default=5, help="shadowing field of every geometry")
    ap.add_argument("--steps", type=int, default=600_000, help="training slots per geometry and algorithm")
    ap.add_argument("--eval-every", type=int, default=150_000, help="training slots between evaluations")
    ap.add_argument("--eval-episodes", type=int, default=64)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--meta-weights", default="policies/weights/meta.pt")
    ap.add_argument("--rl-init", default=None, help="weights of an rl network pre-trained on plains (adds the arm rl+init)")
    ap.add_argument("--algos", default="rl,meta", help="arms: rl, meta, rl+init (needs --rl-init)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2, help="geometries trained at once (one core each)")
    ap.add_argument("--out", default="out/paper_protocol", help="folder for weights, rows.jsonl and the PNG")
    ap.add_argument("--from-rows", nargs="+", type=Path, default=None,
                    help="train nothing: print the table and draw the PNG from these rows.jsonl files (merged)")
    args = ap.parse_args(argv)
    Path(args.out).mkdir(parents=True, exist_ok=True)
    arms = args.algos.split(",")
    bad = [a for a in arms if a not in ("rl", "meta", "rl+init")]
    if bad or ("rl+init" in arms and not args.rl_init):
        ap.error(f"--algos: unknown arm(s) {bad}" if bad else "--algos rl+init needs --rl-init FILE")
    if args.from_rows:
        rows = [json.loads(line) for f in args.from_rows for line in f.read_text().splitlines() if line.strip()]
        arms = list(dict.fromkeys(r["algo"] for r in rows))
    else:
        jobs = [(a, float(b), args.shadow_seed, args) for b in args.bearings.split(",") for a in arms]
        with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            rows = [r for rr in pool.map(one_geometry, jobs) for r in rr]
        (Path(args.out) / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    plot(rows, Path(args.out) / "learning_curves.png", args.scenario)
    print("| algo | bearing | training searches | training slots | success | slots median |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['algo']} | {r['bearing_deg']:.0f}° | {r['train_episodes']} | {r['train_slots']} | "
              f"{r['success']:.2f} | {r['slots_median']:.0f} |")
    finals = {a: [r for r in rows if r["algo"] == a and r["train_slots"] == max(x["train_slots"] for x in rows)]
              for a in arms}
    for a, rr in finals.items():
        if rr:
            med = statistics.median(r["slots_median"] for r in rr)
            print(f"{a}: after {rr[0]['train_slots']} slots, median over geometries of the median slots to find: "
                  f"{med:g}; success {sum(r['success'] for r in rr) / len(rr):.2f}")
    print(f"wrote {'' if args.from_rows else str(Path(args.out) / 'rows.jsonl') + ' and '}"
          f"{Path(args.out) / 'learning_curves.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
