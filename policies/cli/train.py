"""``python -m policies train rl|meta``: train a learned policy and write its weights file."""

from __future__ import annotations

import argparse
import logging
import shlex
import sys
import tempfile
import time
from pathlib import Path

from policies.cli import HelpFormatter
from policies.train import TrainConfig


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train the rl or meta policy (writes a resumable weights file)",
                       description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("algo", choices=("rl", "meta"), help="rl: REINFORCE (Algorithm 1); meta: MAML-style (Algorithm 2)")
    p.add_argument("--scenarios", default=None,
                   help="comma-separated scenario names or TOML paths (default: rl plain,canyon; meta plain)")
    p.add_argument("--steps", type=int, default=TrainConfig.steps, help="total drone-slots to collect (rounded up to whole iterations of --n-envs x --chunk-len)")
    p.add_argument("--seed", type=int, default=TrainConfig.seed, help="seed of everything")
    p.add_argument("--out", required=True, help="weights file to write")
    p.add_argument("--resume", default=None, help="checkpoint (weights file) to resume from")
    p.add_argument("--n-envs", type=int, default=TrainConfig.n_envs, help="drones flown in parallel")
    p.add_argument("--chunk-len", type=int, default=TrainConfig.chunk_len, help="slots per drone per iteration")
    p.add_argument("--minibatches", type=int, default=TrainConfig.minibatches, help="minibatches per iteration")
    p.add_argument("--epochs", type=int, default=TrainConfig.epochs, help="passes over the memory per iteration")
    p.add_argument("--bc-fraction", type=float, default=TrainConfig.bc_fraction,
                   help="share of the training with the imitation warm start (0: pure REINFORCE)")
    p.add_argument("--lr", type=float, default=TrainConfig.lr, help="alpha_RL (rl) or alpha_2 (meta)")
    p.add_argument("--clip", type=float, default=TrainConfig.clip,
                   help="clip range of the importance-ratio surrogate (PPO), e.g. 0.2, for --epochs > 1; 0: plain REINFORCE")
    p.add_argument("--ent-coef", type=float, default=TrainConfig.ent_coef, help="entropy bonus")
    p.add_argument("--vf-coef", type=float, default=TrainConfig.vf_coef,
                   help="weight of the baseline (value) loss; the LSTM is shared, so a large value loss can drown the policy gradient under --max-grad-norm")
    p.add_argument("--max-grad-norm", type=float, default=TrainConfig.max_grad_norm, help="gradient norm clip")
    p.add_argument("--alpha1", type=float, default=TrainConfig.alpha1, help="meta: adaptation rate alpha_1")
    p.add_argument("--radio-variants", type=int, default=None,
                   help="radio variants per scenario (default: rl 0, meta 6)")
    p.add_argument("--reward-mode", choices=("shaped", "power"), default=TrainConfig.reward_mode,
                   help="power: the paper's reward (received power a slot); shaped: metres closed toward the person a "
                        "slot, a tenth of the power reward, a slot cost and a bonus on the find (training only: "
                        "it reads the person's simulated position)")
    p.add_argument("--curriculum-start-frac", type=float, default=TrainConfig.curriculum_start_frac,
                   help="start distances begin at this fraction of the scenario's")
    p.add_argument("--curriculum-success", type=float, default=TrainConfig.curriculum_success,
                   help="recent success rate at which the start range grows")
    p.add_argument("--max-distance-frac", type=float, default=TrainConfig.max_distance_frac,
                   help="largest start distance as a fraction of the scenario's")
    p.add_argument("--start-bearing-deg", type=float, default=None,
                   help="fixed bearing from the person to the start (deg from east); default random")
    p.add_argument("--shadow-seed", type=int, default=None,
                   help="one shadowing field for every task (with --start-bearing-deg and a fixed distance: "
                        "one radio geometry, the paper's fixed-environment setting); default: drawn per task")
    p.add_argument("--init-from", default=None,
                   help="weights file whose network starts this run (fine-tuning; unlike --resume, the optimizer "
                        "and step count start fresh)")
    p.add_argument("--max-slots", type=int, default=TrainConfig.max_slots, help="battery budget per episode")
    p.add_argument("--threads", type=int, default=TrainConfig.threads, help="torch CPU threads")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def recorded_command(argv: list[str]) -> str:
    """The command line to store in the weights file: ``python -m policies train`` and the
    subcommand's own arguments (global flags such as ``-v`` before ``train`` left out)."""
    tail = argv[argv.index("train") + 1:] if "train" in argv else list(argv)
    return shlex.join(["python", "-m", "policies", "train", *tail])


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    default_sc = "plain,canyon" if args.algo == "rl" else "plain"
    scenarios = tuple(s.strip() for s in (args.scenarios or default_sc).split(",") if s.strip())
    radio_variants = args.radio_variants if args.radio_variants is not None else (0 if args.algo == "rl" else 6)
    return TrainConfig(
        algo=args.algo, scenarios=scenarios, steps=args.steps, seed=args.seed, out=args.out, resume=args.resume,
        n_envs=args.n_envs, chunk_len=args.chunk_len, minibatches=args.minibatches, epochs=args.epochs,
        bc_fraction=args.bc_fraction, lr=args.lr, clip=args.clip, ent_coef=args.ent_coef,
        vf_coef=args.vf_coef, max_grad_norm=args.max_grad_norm, alpha1=args.alpha1,
        radio_variants=radio_variants, reward_mode=args.reward_mode,
        curriculum_start_frac=args.curriculum_start_frac, curriculum_success=args.curriculum_success,
        max_distance_frac=args.max_distance_frac,
        start_bearing_deg=args.start_bearing_deg, shadow_seed=args.shadow_seed, init_from=args.init_from,
        max_slots=args.max_slots,
        threads=args.threads, progress=not args.no_progress,
        extra_meta={"command": recorded_command(getattr(args, "argv", None) or sys.argv[1:])},
    )


def check_writable(path: str, option: str) -> None:
    """Raise ValueError naming ``option`` unless a file can be written at ``path`` (its folder
    made if missing): checked before the training, not at its first checkpoint."""
    target = Path(path)
    if target.is_dir():
        raise ValueError(f"{option} {path}: is a folder (a weights file is expected)")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=target.parent, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise ValueError(f"{option} {path}: cannot write there ({exc.strerror or exc})") from None


def run(args: argparse.Namespace) -> int:
    from policies.learned.net import WeightsError
    from policies.tasks import TaskError, make_task
    from policies.train import train
    from sitl.world import ScenarioError

    logging.getLogger("policies.train").setLevel(logging.INFO)
    try:
        cfg = config_from_args(args)
        for sc in cfg.scenarios:  # fail before any training if a scenario is unknown or broken
            make_task(sc, max_slots=cfg.max_slots)
        check_writable(cfg.out, "--out")
    except ValueError as exc:
        print(f"policies train: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    try:
        summary = train(cfg)
    except (WeightsError, TaskError, ScenarioError) as exc:
        print(f"policies train: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # (a disk that filled or a folder removed during the run)
        print(f"policies train: writing {cfg.out}: {exc}", file=sys.stderr)
        return 2
    if not summary["trained_steps"]:
        print(f"{cfg.algo}: {cfg.resume} already holds {summary['steps']} slots (--steps {cfg.steps}): "
              "nothing trained" + (f"; wrote {cfg.out}" if summary["wrote"] else ""))
        return 0
    print(f"{cfg.algo}: {summary['steps']} slots, {summary['episodes']} episodes in {time.perf_counter() - t0:.0f} s; "
          f"recent return {summary['recent_return']:.2f}, success {summary['recent_success']:.2f}; wrote {cfg.out}")
    return 0
