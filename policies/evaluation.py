"""The paper's evaluation: many seeded searches per scenario, every policy on the same ones.

Episode ``i`` of a run seeded ``S`` on a scenario uses the world seed ``S + i`` (start
bearing, fading, noise, losses) and a fresh shadowing field from ``shadow_seed = S * 7919
+ i`` on the scenario's map; each policy's own draws come from a stream of their own
(``policies.rollout.policy_seed_for(S + i)``); every policy flies exactly the same episodes,
and the oracle always flies them too (it defines the ratio and the trajectory gap).

Metrics per policy and scenario:
* ``success_rate``: found within ``max_slots``;
* ``slots_median`` / ``slots_p90``: slots to find, a failure counted as ``max_slots + 1``;
* ``oracle_ratio_median``: median over episodes of slots / oracle slots (same censoring);
* ``trajectory_gap_m``: mean over episodes of the mean distance between the policy's and
  the oracle's drone at equal slots (after its search ends a drone stays where it ended);
* ``estimate_error_m``: median distance from the final ``estimate()`` to the person, over
  the episodes whose policy gave an estimate (null when none did: a policy that gives none);
* ``decision_p99_ms``: 99th percentile of the wall time of ``act``.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from policies.registry import make
from policies.rollout import EpisodeResult, run_episode
from policies.tasks import Task, make_task

log = logging.getLogger(__name__)


@dataclass
class PolicyRun:
    policy: str
    scenario: str
    episodes: list[EpisodeResult] = field(default_factory=list)
    oracle_slots: list[int] = field(default_factory=list)


def episode_task(base: Task, seed: int, i: int) -> Task:
    return base.with_shadow_seed(seed * 7919 + i)


def evaluate_scenario(policies: Sequence[str], scenario: str, episodes: int, seed: int = 0,
                      loss_probability: float | None = None, start_mode: str = "bearing",
                      policy_kwargs: dict[str, dict] | None = None,
                      progress: Callable[[int], None] | None = None, dynamics: str = "ideal",
                      prebuilt: dict[str, Any] | None = None,
                      ) -> tuple[Task, dict[str, PolicyRun], PolicyRun]:
    """Fly every policy (and the oracle) on ``episodes`` seeded searches of ``scenario``
    (``dynamics``: the slot move, see :func:`policies.rollout.run_episode`). ``prebuilt``: policy
    objects to fly under the names given (variants the registry does not know), reset per search
    like the registry's."""
    opts = {} if loss_probability is None else {"loss_probability": loss_probability}
    base = make_task(scenario, **opts)
    names = list(dict.fromkeys(["oracle", *policies]))
    prebuilt = prebuilt or {}
    built = {n: prebuilt[n] if n in prebuilt else make(n, **(policy_kwargs or {}).get(n, {})) for n in names}
    runs = {n: PolicyRun(n, scenario) for n in names}
    for i in range(episodes):
        task = episode_task(base, seed, i)
        for n in names:
            res = run_episode(built[n], task, seed=seed + i, start_mode=start_mode, dynamics=dynamics)
            runs[n].episodes.append(res)
            runs[n].oracle_slots.append(0)
            if progress:
                progress(1)
        o = runs["oracle"].episodes[-1].slots
        for n in names:
            runs[n].oracle_slots[-1] = o
    return base, {n: runs[n] for n in names if n in policies}, runs["oracle"]


def trajectory_gap_m(a: np.ndarray, b: np.ndarray) -> float:
    t = max(len(a), len(b))
    pa = np.concatenate([a, np.repeat(a[-1:], t - len(a), axis=0)])
    pb = np.concatenate([b, np.repeat(b[-1:], t - len(b), axis=0)])
    return float(np.hypot(*(pa - pb).T).mean())


def summarise(run: PolicyRun, oracle: PolicyRun) -> dict:
    eps = run.episodes
    slots = np.array([e.slots for e in eps], dtype=float)
    ratio = slots / np.maximum(np.array(run.oracle_slots, dtype=float), 1.0)
    gaps = [trajectory_gap_m(e.pos_en_m, o.pos_en_m) for e, o in zip(eps, oracle.episodes, strict=True)]
    errs = np.array([e.estimate_error_m for e in eps])
    dec = np.concatenate([e.decision_s for e in eps]) if eps else np.zeros(0)
    # episodes without an estimate (nan) are left out, not allowed to turn the median into nan
    est = float(np.nanmedian(errs)) if np.isfinite(errs).any() else None
    return {
        "policy": run.policy,
        "scenario": run.scenario,
        "episodes": len(eps),
        "success_rate": float(np.mean([e.found for e in eps])),
        "slots_median": float(np.median(slots)),
        "slots_p90": float(np.percentile(slots, 90)),
        "oracle_ratio_median": float(np.median(ratio)),
        "trajectory_gap_m": float(np.mean(gaps)),
        "estimate_error_m": None if est is None or not math.isfinite(est) else est,
        "oracle_slots_median": float(np.median(run.oracle_slots)),
        "decision_p99_ms": float(np.percentile(dec, 99) * 1e3) if dec.size else None,
    }


def format_table(rows: list[dict]) -> str:
    cols = [("policy", "policy", "{}"), ("success", "success_rate", "{:.1%}"),
            ("slots med", "slots_median", "{:.0f}"), ("slots p90", "slots_p90", "{:.0f}"),
            ("÷oracle", "oracle_ratio_median", "{:.2f}"), ("gap m", "trajectory_gap_m", "{:.0f}"),
            ("est err m", "estimate_error_m", "{:.0f}"), ("act p99 ms", "decision_p99_ms", "{:.2f}")]
    cells = [[h for h, _, _ in cols]]
    for r in rows:
        cells.append([("-" if r[k] is None else f.format(r[k])) for _, k, f in cols])
    widths = [max(len(c[i]) for c in cells) for i in range(len(cols))]
    lines = ["  ".join(c[i].rjust(widths[i]) if i else c[i].ljust(widths[i]) for i in range(len(cols)))
             for c in cells]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)
