"""Training of the learned policies: ``train(TrainConfig)`` for ``rl`` and ``meta``.

Reads top to bottom, CleanRL style: config -> tasks and env -> network -> loop.

* ``rl`` (the paper's Algorithm 1): REINFORCE on the LSTM policy. Each iteration flies
  ``n_envs`` drones for ``chunk_len`` slots into the experience memory, then takes
  minibatch gradient steps (minibatches of drones, BPTT over the chunk) with a learned
  baseline (GAE advantages, normalised) and an entropy bonus, at rate ``lr`` (alpha_RL).
  The memory is passed over ``epochs`` times; so that later passes do not push the policy
  far from the one that flew the slots, the surrogate is PPO's clipped importance ratio
  (``clip``; at the first pass it is REINFORCE's gradient exactly, ``clip = 0`` gives
  plain REINFORCE).
* ``meta`` (the paper's Algorithm 2, MAML-style): the same loop over tasks drawn from the
  meta-train scenarios with varied radio parameters, seeds, start bearings and distances;
  drones fly with heads adapted every ``adapt_every`` slots on their own recent data
  (rate ``alpha1``, observable power reward), and the meta step (rate ``lr`` = alpha_2)
  differentiates through that adaptation (second order in ``phi``).

What made it learn (2026-12-14): the value loss's weight. The value head shares the LSTM
and its loss is in squared return units; at ``vf_coef = 0.5`` its gradient filled the
clipped gradient norm and the policy stayed near uniform for millions of slots. At 0.05,
with the clipped surrogate over 4 epochs, the same network learns one fixed geometry in
a few hundred thousand slots and the canyon at random bearings in 3 M.

Warm start by imitation (ours, not the paper's; off by default since the fix above): for
the first ``bc_fraction`` of the training the loss also holds a cross-entropy term pulling
the softmax toward a privileged teacher's move (the axis move straight at the person, read
from the simulator), on the drone's own history (DAgger-style: drones fly a mixture of the
teacher and the policy, the teacher's share decaying from ``teacher_prob`` to 0). The
policy still sees only what a drone sees; the teacher only labels. The policy gradient
uses only the slots the policy itself chose.

Training tasks draw their shadowing fields from seeds that the evaluation never uses
(``TRAIN_SHADOW_SEED0``).

Curriculum: start distances are drawn from a range whose upper end starts at
``curriculum_start_frac`` of each scenario's start distance and grows by
``curriculum_growth`` (up to ``max_distance_frac``) each time the recent success rate
reaches ``curriculum_success``; training episodes are truncated at a few times the
oracle's slots so that short tasks do not wait out a 600-slot battery.

Checkpoints (``out``, every ``checkpoint_every`` iterations and at the end) hold the whole
training state: network, optimizer, both generators, the step, iteration and episode
counts, the curriculum (``frac_hi`` and the outcomes since its last change) and the window
of recent episodes. Tasks are resampled and checkpoints written at the same *run*
iterations however often the run was stopped, so resuming at a checkpoint that falls on a
task resample (every periodic checkpoint with the defaults: ``checkpoint_every`` a multiple
of ``resample_every``) continues the same seeded run exactly. Elsewhere (e.g. the end of a
shorter run) the drones in flight are not in the checkpoint, and the resumed run starts
them afresh on newly drawn tasks. A checkpoint that already holds ``steps`` trains nothing.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from policies.batched import BatchedLoRaSAR
from policies.learned.collect import Chunk, Collector
from policies.learned.learners import adapt_phi, gae, reinforce_loss
from policies.learned.net import NetConfig, PolicyNet, WeightsError, read_blob, save_weights
from policies.tasks import Task, make_task

log = logging.getLogger(__name__)

#: training draws its 64 shadowing fields from seeds starting here, far from the seeds the
#: evaluation uses (``seed * 7919 + episode``), so no policy is judged on a field it trained on
TRAIN_SHADOW_SEED0 = 1_000_000_000


@dataclass(frozen=True)
class TrainConfig:
    """Every knob of a training run (``python -m policies train --help`` lists them)."""

    algo: str = "rl"
    """'rl' (REINFORCE, Algorithm 1) or 'meta' (MAML-style, Algorithm 2)"""
    scenarios: tuple[str, ...] = ("plain", "canyon")
    """scenario names (or TOML paths) the training tasks are drawn from"""
    steps: int = 2_000_000
    """total drone-slots to collect"""
    seed: int = 0
    """seeds random, numpy, torch and the environments, once, up front"""
    out: str = "policies/weights/rl.pt"
    """weights file to write (also the checkpoint, resumable)"""
    resume: str | None = None
    """checkpoint to resume from (a weights file written by this function)"""
    n_envs: int = 256
    """drones flown in parallel"""
    chunk_len: int = 64
    """slots per drone per iteration (the experience memory holds one chunk)"""
    minibatches: int = 4
    """minibatches of drones per iteration"""
    epochs: int = 4
    """passes over the memory per iteration"""
    lr: float = 1e-3
    """Adam rate: alpha_RL for rl, the meta rate alpha_2 for meta"""
    gamma: float = 0.98
    """discount"""
    gae_lambda: float = 0.95
    """GAE lambda of the baseline-corrected returns"""
    ent_coef: float = 0.003
    """entropy bonus"""
    vf_coef: float = 0.05
    """weight of the baseline (value) loss. The value head shares the LSTM, and its loss is
    in squared return units (returns reach ~40): at 0.5 its gradient filled the clipped
    gradient norm and the policy barely moved (entropy stayed near uniform)"""
    max_grad_norm: float = 1.0
    """gradient clipping"""
    clip: float = 0.2
    """> 0: clipped importance-ratio surrogate (PPO) with this clip range, so ``epochs`` > 1 reuse the memory safely; 0: plain REINFORCE"""
    reward_mode: str = "shaped"
    """env reward: 'shaped' (progress + find bonus) or 'power' (the paper's)"""
    max_slots: int = 600
    """battery budget per episode"""
    tasks_per_env: int = 8
    """distinct tasks in one batched env (drones are spread over them)"""
    resample_every: int = 10
    """iterations between task resamples (new start distances, radios, shadowing)"""
    curriculum_start_frac: float = 0.15
    """start distance range begins at this fraction of a scenario's start distance"""
    max_distance_frac: float = 1.0
    """... and grows to this fraction"""
    curriculum_success: float = 0.45
    """the range grows (x curriculum_growth) once the recent success rate reaches this"""
    curriculum_growth: float = 1.3
    """growth factor of the upper end of the start-distance range"""
    slot_budget_factor: float = 4.0
    """training episodes are truncated at this many times the oracle's slots (min 60), at most max_slots"""
    start_bearing_deg: float | None = None
    """fixed bearing (deg, counter-clockwise from east) from the person to every start; None: random per episode"""
    shadow_seed: int | None = None
    """fixed shadowing field for every task (with a fixed bearing and distance: one radio geometry); None: drawn"""
    init_from: str | None = None
    """weights file whose network (not optimizer or progress) starts the run: fine-tuning, e.g. adapting to one geometry"""
    bc_fraction: float = 0.0
    """share of the training with the imitation term (DAgger-style warm start, see module doc)"""
    bc_coef: float = 1.0
    """initial weight of the imitation (cross-entropy to the teacher's move) term; decays to 0"""
    teacher_prob: float = 0.5
    """initial probability that a drone flies the teacher's move; decays to 0 with the imitation term"""
    radio_variants: int = 0
    """meta-train radio variants per scenario (n_los, tx power, sigma drawn); 0 = scenario radio only"""
    adapt_every: int = 16
    """meta: slots between adaptation steps (and support set size)"""
    alpha1: float = 0.5
    """meta: adaptation rate alpha_1"""
    inner_gamma: float = 0.9
    """meta: discount of the observable reward in the support advantage"""
    lstm_hidden: int = 64
    """LSTM state size"""
    fc_hidden: int = 64
    """hidden FC + sigmoid width"""
    window: int = 64
    """slots of history summarised into the network's derived inputs"""
    action_repeat: int = 1
    """T: slots a chosen move is held, open loop (hover: one slot)"""
    threads: int = 1
    """torch CPU threads"""
    checkpoint_every: int = 20
    """iterations between checkpoints"""
    progress: bool = True
    """show the tqdm bar"""
    extra_meta: dict[str, Any] = field(default_factory=dict)
    """free-form notes stored in the weights file (command line, ...)"""

    def __post_init__(self):
        if self.algo not in ("rl", "meta"):
            raise ValueError(f"train: algo must be 'rl' or 'meta', got {self.algo!r}")
        if self.steps < 1 or self.n_envs < 1 or self.chunk_len < 1:
            raise ValueError("train: steps, n_envs and chunk_len must be >= 1")
        if self.seed < 0:
            raise ValueError(f"train: seed must be >= 0, got {self.seed}")
        if self.minibatches < 1 or self.n_envs % self.minibatches:
            raise ValueError(f"train: n_envs {self.n_envs} must split into {self.minibatches} minibatches")
        whole = {"epochs": 1, "threads": 1, "max_slots": 1, "tasks_per_env": 1, "resample_every": 1,
                 "adapt_every": 1, "action_repeat": 1, "checkpoint_every": 1, "window": 1,
                 "lstm_hidden": 1, "fc_hidden": 1, "radio_variants": 0}
        for key, lo in whole.items():
            if getattr(self, key) < lo:
                raise ValueError(f"train: {key} must be a whole number >= {lo}, got {getattr(self, key)!r}")

        def number(key: str, ok, what: str) -> None:
            x = getattr(self, key)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and ok(x)):
                raise ValueError(f"train: {key} must be {what}, got {x!r}")

        number("lr", lambda x: x >= 0, "a finite number >= 0")  # (0: a run that must end where it began)
        for key in ("clip", "ent_coef", "vf_coef", "alpha1", "bc_coef"):
            number(key, lambda x: x >= 0, "a finite number >= 0")
        number("max_grad_norm", lambda x: x > 0, "a finite number > 0")
        for key in ("gamma", "gae_lambda", "inner_gamma"):
            number(key, lambda x: 0 <= x <= 1, "in [0, 1]")
        for key in ("bc_fraction", "teacher_prob", "curriculum_success"):
            number(key, lambda x: 0 <= x <= 1, "in [0, 1]")
        for key in ("curriculum_start_frac", "max_distance_frac"):
            number(key, lambda x: x > 0, "a finite number > 0")
        number("curriculum_growth", lambda x: x >= 1, "a finite number >= 1")
        number("slot_budget_factor", lambda x: x > 0, "a finite number > 0")


# -- tasks ------------------------------------------------------------------------------------------
def _radio_pool(cfg: TrainConfig, rng: np.random.Generator) -> dict[str, list[dict[str, float] | None]]:
    pool: dict[str, list[dict[str, float] | None]] = {}
    for sc in cfg.scenarios:
        variants: list[dict[str, float] | None] = [None]
        for _ in range(cfg.radio_variants):
            variants.append({"n_los": float(rng.uniform(2.0, 2.6)), "tx_power_dbm": float(rng.uniform(10.0, 17.0)),
                             "sigma_los_db": float(rng.uniform(4.5, 7.5))})
        pool[sc] = variants
    return pool


def _inside_fence_m(task: Task, u: np.ndarray) -> float:
    """How far from the person along the unit bearing ``u`` a start stays a slot's flight inside
    the task's fence (the person's own side of it: 0 for a person in the margin)."""
    p = np.asarray(task.person_en_m, dtype=float) - np.asarray(task.fence_center_en_m, dtype=float)
    r = max(task.fence_radius_m - task.step_m, 0.0)
    b = float(p @ u)
    disc = b * b - (float(p @ p) - r * r)
    return max(-b + math.sqrt(disc), 0.0) if disc >= 0.0 else 0.0


def sample_tasks(cfg: TrainConfig, rng: np.random.Generator, frac_hi: float,
                 radios: dict[str, list[dict[str, float] | None]]) -> list[Task]:
    """``tasks_per_env`` tasks: scenario, radio variant, shadowing and a start distance."""
    tasks = []
    for _ in range(cfg.tasks_per_env):
        sc = cfg.scenarios[int(rng.integers(len(cfg.scenarios)))]
        variants = radios[sc]
        radio = variants[int(rng.integers(len(variants)))]
        base = make_task(sc, radio=radio, max_slots=cfg.max_slots)
        frac = rng.uniform(min(cfg.curriculum_start_frac, frac_hi), frac_hi)
        d = max(frac * base.start_distance_m, 2.0 * base.found_radius_m)
        b = rng.uniform(0.0, 2.0 * math.pi) if cfg.start_bearing_deg is None else math.radians(cfg.start_bearing_deg)
        u = np.array([math.cos(b), math.sin(b)])
        d = min(d, _inside_fence_m(base, u))  # (a start beyond the fence was moved onto it in one slot)
        start = np.asarray(base.person_en_m) + d * u
        oracle = int(math.ceil(max(d - base.found_radius_m, 0.0) / base.step_m)) + 1
        budget = int(min(cfg.max_slots, max(60, cfg.slot_budget_factor * oracle)))
        tasks.append(make_task(sc, radio=radio, max_slots=budget, start_en_m=tuple(start),
                               shadow_seed=TRAIN_SHADOW_SEED0 + int(rng.integers(0, 64)) if cfg.shadow_seed is None
                               else cfg.shadow_seed))
    return tasks


def make_collector(net: PolicyNet, cfg: TrainConfig, tasks: list[Task], seed: int, gen: torch.Generator) -> Collector:
    mode = "bearing" if cfg.start_bearing_deg is None else "scenario"
    env = BatchedLoRaSAR(cfg.n_envs, tasks=tasks, reward_mode=cfg.reward_mode, start_mode=mode,
                         history_len=net.cfg.window)
    return Collector(net, env, seed, cfg.algo == "meta", cfg.adapt_every, cfg.alpha1, cfg.inner_gamma, gen)


def evaluate_net(net: PolicyNet, cfg: TrainConfig, episodes: int, seed: int, frac: float | None = None) -> dict[str, float]:
    """Mean training-reward return, success and median slots to find of ``net`` over
    ``episodes`` drones' first episodes, on tasks drawn as in training (start range upper
    end ``frac``, default ``max_distance_frac``); seeded, so two networks see the same tasks.

    Every drone's first episode counts, however long it lasts: taking the first episodes
    to *finish* instead would over-count the short (successful) ones."""
    rng = np.random.default_rng(seed)
    tasks = sample_tasks(cfg, rng, cfg.max_distance_frac if frac is None else frac,
                         _radio_pool(cfg, np.random.default_rng(cfg.seed + 7919)))
    col = make_collector(net, dataclasses.replace(cfg, n_envs=episodes, minibatches=1), tasks, seed,
                         torch.Generator().manual_seed(seed))
    while any(e is None for e in col.first_episode):
        col.collect(cfg.chunk_len)
    fin = [e for e in col.first_episode if e is not None]
    budget = max(t.max_slots for t in tasks)
    # slots to find, a search that did not find counting as one slot past the budget (censored median)
    slots = [n if f else max(n, budget) + 1 for _, f, n in fin]
    return {"return": float(np.mean([r for r, _, _ in fin])), "success": float(np.mean([f for _, f, _ in fin])),
            "episodes": len(fin), "slots_median": float(np.median(slots))}


# -- one gradient iteration -------------------------------------------------------------------------
def pg_share_gap(bc_coef: float, cfg: TrainConfig) -> float:
    """How much of the policy-gradient term is switched off while imitating (1 at the start)."""
    return min(1.0, bc_coef / cfg.bc_coef) if cfg.bc_coef > 0 else 0.0


def update(net: PolicyNet, opt: torch.optim.Optimizer, chunk: Chunk, cfg: TrainConfig,
           gen: torch.Generator, bc_coef: float = 0.0) -> dict[str, float]:
    adv, ret = gae(chunk.rewards, chunk.values, chunk.dones, chunk.last_value, cfg.gamma, cfg.gae_lambda)
    adv_t, ret_t = torch.from_numpy(adv).float(), torch.from_numpy(ret).float()
    n = chunk.rows.shape[1]
    size = n // cfg.minibatches
    stats: dict[str, float] = {}
    for _ in range(cfg.epochs):
        perm = torch.randperm(n, generator=gen)
        for m in range(cfg.minibatches):
            idx = perm[m * size:(m + 1) * size]
            feat = net.unroll(chunk.rows[:, idx], (chunk.state0[0][idx], chunk.state0[1][idx]), chunk.starts[:, idx])
            if cfg.algo == "meta" and chunk.sup_feat.shape[0]:
                phi = adapt_phi(net, net.phi(), chunk.sup_feat, chunk.sup_actions, chunk.sup_adv, cfg.alpha1,
                                create_graph=True, weight=chunk.sup_weight)
                w_all = torch.cat([net.out_w.unsqueeze(0), phi["out_w"]])
                b_all = torch.cat([net.out_b.unsqueeze(0), phi["out_b"]])
                sid = chunk.seg_id[:, idx] + 1
                logits = net.logits(feat, {"out_w": w_all[sid], "out_b": b_all[sid]})
            else:
                logits = net.logits(feat)
            values = net.value(feat)
            loss, stats = reinforce_loss(logits.reshape(-1, logits.shape[-1]), chunk.actions[:, idx].reshape(-1),
                                         adv_t[:, idx].reshape(-1), values.reshape(-1), ret_t[:, idx].reshape(-1),
                                         cfg.ent_coef, cfg.vf_coef, chunk.decision[:, idx].reshape(-1),
                                         chunk.logp[:, idx].reshape(-1), cfg.clip)
            if bc_coef > 0.0:
                lab = chunk.labels[:, idx].reshape(-1)
                ok = lab >= 0
                ce = torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1])[ok], lab[ok])
                # the imitation term fades in place of the policy-gradient term
                loss = loss - pg_share_gap(bc_coef, cfg) * stats["pg_t"] + bc_coef * ce
                stats["bc"] = float(ce.detach())
            stats.pop("pg_t", None)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.max_grad_norm)
            opt.step()
    return stats


# -- the loop ---------------------------------------------------------------------------------------
def train(cfg: TrainConfig) -> dict[str, Any]:
    """Train and write ``cfg.out``; returns a summary (steps, episodes, wall time, last stats)."""
    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(cfg.threads)
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)

    net = PolicyNet(NetConfig(window=cfg.window, action_repeat=cfg.action_repeat, lstm_hidden=cfg.lstm_hidden, fc_hidden=cfg.fc_hidden))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, eps=1e-5)
    done_steps, episodes, wall_before = 0, 0, 0.0
    per_iter = cfg.n_envs * cfg.chunk_len
    frac_hi = cfg.curriculum_start_frac
    since_change: list[bool] = []
    recent: list[tuple[float, bool, int]] = []
    prog: dict[str, Any] = {}
    if cfg.resume:
        blob = _load_into(net, cfg.resume, "resume")
        if blob.get("kind") != cfg.algo:
            raise WeightsError(f"resume {cfg.resume}: holds a {blob.get('kind')!r} run, this is {cfg.algo!r}")
        if "optimizer" in blob:
            opt.load_state_dict(blob["optimizer"])
        prog = blob.get("progress", {})
        done_steps, episodes = int(prog.get("steps", 0)), int(prog.get("episodes", 0))
        wall_before = float(prog.get("wall_s", 0.0))
        if "rng" in blob:
            rng.bit_generator.state = blob["rng"]["numpy"]
            gen.set_state(blob["rng"]["torch"])
        frac_hi = float(prog.get("frac_hi", cfg.curriculum_start_frac))
        if "since_change" in prog and "recent" in prog:
            since_change = [bool(f) for f in prog["since_change"]]
            recent = [(float(r), bool(f), int(n)) for r, f, n in prog["recent"]]
        else:
            log.warning("resume %s: an older checkpoint without the curriculum's outcomes and the recent "
                        "episodes; both start empty, so this run does not continue the stopped one exactly",
                        cfg.resume)
        log.info("resumed %s at %d steps", cfg.resume, done_steps)
    if cfg.init_from and not cfg.resume:
        blob = _load_into(net, cfg.init_from, "init_from")
        log.info("network initialised from %s (a %r run)", cfg.init_from, blob.get("kind"))
    radios = _radio_pool(cfg, np.random.default_rng(cfg.seed + 7919))

    # iterations of the run so far: the resample and checkpoint schedules count them, not this call's
    done_iter = int(prog.get("iterations", done_steps // per_iter))
    n_iter = max(0, math.ceil((cfg.steps - done_steps) / per_iter))
    stats: dict[str, float] = {}
    t0 = time.perf_counter()
    wrote = n_iter > 0
    if n_iter == 0:
        log.info("%s: %s already holds %d slots (steps %d): nothing to train", cfg.algo, cfg.resume, done_steps,
                 cfg.steps)
        if Path(cfg.out).resolve() != Path(cfg.resume).resolve():  # the finished run, copied where asked
            _save(cfg, net, opt, rng, gen, prog, recent)
            wrote = True
    bar = None
    if cfg.progress and n_iter:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=min(done_steps, cfg.steps), unit="slot", desc=f"train {cfg.algo}")
    collector = None
    for it in range(done_iter, done_iter + n_iter):
        if collector is None or it % cfg.resample_every == 0:
            if len(since_change) >= 2 * cfg.n_envs // 4 and np.mean(since_change) >= cfg.curriculum_success:
                frac_hi = min(cfg.max_distance_frac, frac_hi * cfg.curriculum_growth)
                since_change = []
            tasks = sample_tasks(cfg, rng, frac_hi, radios)
            collector = make_collector(net, cfg, tasks, int(rng.integers(2**31)), gen)
        bc_left = max(0.0, 1.0 - done_steps / max(1.0, cfg.bc_fraction * cfg.steps)) if cfg.bc_fraction > 0 else 0.0
        chunk = collector.collect(cfg.chunk_len, teacher_prob=cfg.teacher_prob * bc_left)
        stats = update(net, opt, chunk, cfg, gen, bc_coef=cfg.bc_coef * bc_left)
        done_steps += per_iter
        fin = collector.pop_finished()
        episodes += len(fin)
        recent = (recent + fin)[-200:]
        since_change = (since_change + [f for _, f, _ in fin])[-400:]
        if bar is not None:
            bar.update(per_iter)
            if recent:
                bar.set_postfix(episodes=episodes, ret=f"{np.mean([r for r, _, _ in recent]):.2f}",
                                success=f"{np.mean([f for _, f, _ in recent]):.2f}", dmax=f"{frac_hi:.2f}")
        last = it == done_iter + n_iter - 1
        if last or (it + 1) % cfg.checkpoint_every == 0:
            progress = {"steps": done_steps, "iterations": it + 1, "episodes": episodes, "frac_hi": frac_hi,
                        "since_change": [bool(f) for f in since_change],
                        "recent": [[float(r), bool(f), int(n)] for r, f, n in recent],
                        "wall_s": wall_before + time.perf_counter() - t0}
            _save(cfg, net, opt, rng, gen, progress, recent)
            log.info("%s: %d slots, %d episodes, return %.2f, success %.2f, start range <= %.2f, %s",
                     cfg.algo, done_steps, episodes, np.mean([r for r, _, _ in recent]) if recent else math.nan,
                     np.mean([f for _, f, _ in recent]) if recent else math.nan, frac_hi, stats)
    if bar is not None:
        bar.close()
    wall = wall_before + time.perf_counter() - t0
    return {"steps": done_steps, "trained_steps": n_iter * per_iter, "wrote": wrote, "episodes": episodes,
            "wall_s": wall, "stats": stats, "frac_hi": frac_hi,
            "recent_return": float(np.mean([r for r, _, _ in recent])) if recent else math.nan,
            "recent_success": float(np.mean([f for _, f, _ in recent])) if recent else math.nan}


def _load_into(net: PolicyNet, path: str, what: str) -> dict[str, Any]:
    """Load a weights file's network into ``net`` (same shape required); returns the file's contents."""
    blob = read_blob(path)
    if blob["net_config"] != dataclasses.asdict(net.cfg):
        raise WeightsError(f"{what} {path}: net_config {blob['net_config']} differs from {net.cfg}")
    net.load_state_dict(blob["state_dict"])
    return blob


def _save(cfg: TrainConfig, net: PolicyNet, opt, rng, gen, progress: dict, recent: list) -> None:
    meta = {"train_config": {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(cfg).items()},
            "recent_return": float(np.mean([r for r, _, _ in recent])) if recent else None,
            "recent_success": float(np.mean([f for _, f, _ in recent])) if recent else None}
    if cfg.algo == "meta":
        meta["adapt"] = {"adapt_every": cfg.adapt_every, "alpha1": cfg.alpha1, "inner_gamma": cfg.inner_gamma}
    save_weights(Path(cfg.out), net, cfg.algo, meta=meta,
                 extra={"optimizer": opt.state_dict(), "progress": progress,
                        "rng": {"numpy": rng.bit_generator.state, "torch": gen.get_state()}})
