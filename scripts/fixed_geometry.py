"""The paper's fixed-environment setting for the learned policies: train (or fine-tune) on ONE
radio geometry - one scenario, one start bearing and distance, one shadowing field - and
evaluate on that same geometry (fresh fading and beacon losses per episode).

The paper trains its deep RL "in a fixed search environment including a fixed radio
geometry" and adapts meta-RL to the canyon from its own data; our main evaluation
(`python -m policies eval`) instead draws a new start bearing every episode and never lets a
policy train on the searches it is judged on. This script measures the easier setting:

    python scripts/fixed_geometry.py --algo rl --steps 600000
    python scripts/fixed_geometry.py --algo meta --init-from policies/weights/meta.pt --steps 600000

It prints the training log every 20 k slots and, at the end, the success rate over
``--eval-episodes`` searches of the same geometry with the full battery.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time

from policies.learned.net import load_weights
from policies.train import TrainConfig, evaluate_net, train


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", choices=("rl", "meta"), default="rl")
    ap.add_argument("--scenario", default="canyon")
    ap.add_argument("--bearing-deg", type=float, default=30.0, help="from the person to the start, deg from east")
    ap.add_argument("--shadow-seed", type=int, default=5)
    ap.add_argument("--steps", type=int, default=600_000, help="training drone-slots")
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--reward-mode", choices=("shaped", "power"), default="shaped")
    ap.add_argument("--init-from", default=None, help="weights to start from (default: a fresh network)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--eval-episodes", type=int, default=128)
    ap.add_argument("--out", default="out/fixed_geometry.pt")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    cfg = TrainConfig(algo=args.algo, scenarios=(args.scenario,), steps=args.steps, seed=args.seed, out=args.out,
                      n_envs=128, chunk_len=32, minibatches=4, epochs=2, bc_fraction=0.0, lr=args.lr,
                      reward_mode=args.reward_mode, curriculum_start_frac=1.0, max_distance_frac=1.0,
                      start_bearing_deg=args.bearing_deg, shadow_seed=args.shadow_seed, init_from=args.init_from,
                      radio_variants=0, progress=False, checkpoint_every=5, slot_budget_factor=6.0)
    t0 = time.perf_counter()
    summary = train(cfg)
    print(f"trained {summary['steps']} slots, {summary['episodes']} episodes in {time.perf_counter() - t0:.0f} s; "
          f"last 200 episodes: success {summary['recent_success']:.2f}")
    net, _ = load_weights(args.out)
    # the same geometry with the whole battery (budget factor x the oracle's slots, capped at max_slots)
    ev = evaluate_net(net, dataclasses.replace(cfg, slot_budget_factor=100.0), args.eval_episodes, 123, 1.0)
    print(f"evaluation on the same geometry: success {ev['success']:.3f} over {ev['episodes']} episodes, "
          f"mean return {ev['return']:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
