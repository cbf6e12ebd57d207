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

    python scripts/paper_protocol.py                          # 4 bearings, ~15 min on 2 cores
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


def plot(rows: list[dict], path: Path, scenario: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    colors = {"rl": "tab:orange", "meta": "tab:green", "rl+init": "tab:purple"}
    for algo in colors:
        geos = sorted({(r["bearing_deg"], r["shadow_seed"]) for r in rows if r["algo"] == algo})
        for j, g in enumerate(geos):
            rr = [r for r in rows if r["algo"] == algo and (r["bearing_deg"], r["shadow_seed"]) == g]
            ax.plot([r["train_slots"] / 1000 for r in rr], [r["slots_median"] for r in rr], "-o", ms=3,
                    color=colors[algo], alpha=0.7, label=algo if j == 0 else None)
    ax.axhline(oracle_slots(scenario), color="k", ls="--", lw=1, label="oracle")
    ax.set(xlabel="training slots on the new geometry (thousands)", ylabel="slots to find (median, 601 = not found)",
           title=f"{scenario}, one radio geometry per line: learning on its own searches")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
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
