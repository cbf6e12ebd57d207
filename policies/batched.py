"""``BatchedLoRaSAR``: N drones of the LoRa search stepped in one numpy call.

Same observation, action, reward and episode rules as ``LoRaSAR-v0`` /
``LoRaSARContinuous-v0`` (see :class:`policies.env.LoRaSAREnv`), for training and
statistics. Drones are grouped by task; each group draws its noise from its own
``numpy.random.Generator``, and every group's channel is sampled with one vectorised call.

Two ways to lay it out:
* one task per drone (``task_index=None`` with ``len(tasks) == n``, or ``share=False``): each
  drone is its own group, and drone ``i`` reset with ``seed=[s_0, ..., s_{n-1}]`` replays
  exactly the single environment reset with ``seed=s_i`` and fed the same actions;
* N drones sharing a few tasks (``task_index`` maps drone -> task): one channel call per
  task per slot, which is how the throughput target (>= 1e5 drone-slots/s) is met.

Finished drones reset in the same ``step`` call (their last observation is in
``info["final_obs"]``), keeping their task; ``info["episode_slots"]`` holds the length of
each finished episode (0 where none finished).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.utils import seeding

from policies import features as F
from policies.api import MOVE_EN, Move
from policies.env import HOVER_FRACTION_F32, REWARD_MODES, START_MODES, draw_start
from policies.tasks import Task, make_task


class BatchedLoRaSAR:
    """N drones, each on one of ``tasks`` (``task_index[i]``), stepped together."""

    def __init__(self, n_envs: int, tasks: Sequence[Task] | None = None, task_index: Sequence[int] | None = None,
                 scenario: Any = "plain", history_len: int = 8, reward_mode: str = "power",
                 start_mode: str = "scenario", discrete: bool = True, share: bool = True):
        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs!r}")
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode must be one of {REWARD_MODES}, got {reward_mode!r}")
        if start_mode not in START_MODES:
            raise ValueError(f"start_mode must be one of {START_MODES}, got {start_mode!r}")
        self.n = int(n_envs)
        self.tasks = list(tasks) if tasks else [make_task(scenario)]
        if task_index is None:
            task_index = np.arange(self.n) % len(self.tasks)
        self.task_index = np.asarray(task_index, dtype=int)
        if self.task_index.shape != (self.n,) or self.task_index.min() < 0 or \
                self.task_index.max() >= len(self.tasks):
            raise ValueError(f"task_index must be {self.n} indices into {len(self.tasks)} tasks")
        self.discrete = bool(discrete)
        self.history_len = int(history_len)
        self.reward_mode = reward_mode
        self.start_mode = start_mode
        share = share and not (len(self.tasks) == self.n and np.array_equal(self.task_index, np.arange(self.n)))
        # a group is (task, drones); each owns a generator
        if share:
            self.groups = [(t, np.flatnonzero(self.task_index == t)) for t in range(len(self.tasks))]
            self.groups = [(t, idx) for t, idx in self.groups if idx.size]
        else:
            self.groups = [(int(self.task_index[i]), np.array([i])) for i in range(self.n)]
        self.rngs: list[np.random.Generator] = []
        nf = F.n_features(self.discrete)
        self.rows = np.zeros((self.n, self.history_len, nf), dtype=np.float32)
        self.pos_en_m = np.zeros((self.n, 2))
        self.start_en_m = np.zeros((self.n, 2))
        self.slot = np.zeros(self.n, dtype=int)
        self._per_drone_constants()

    def _per_drone_constants(self) -> None:
        tk = [self.tasks[i] for i in self.task_index]
        self.speed_m_s = np.array([t.speed_m_s for t in tk])
        self.step_m = np.array([t.step_m for t in tk])
        self.found_radius_m = np.array([t.found_radius_m for t in tk])
        self.max_slots = np.array([t.max_slots for t in tk])
        self.floor_dbm = np.array([t.floor_dbm for t in tk])
        self.peak_dbm = np.array([t.peak_dbm for t in tk])
        self.person_en_m = np.array([t.person_en_m for t in tk])

    # -- reset ------------------------------------------------------------------------------------
    def reset(self, seed: int | Sequence[int] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every drone. ``seed``: an int (group g gets seed + g), or one seed per group."""
        if seed is None or np.isscalar(seed):
            seeds = [None if seed is None else int(seed) + g for g in range(len(self.groups))]
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != len(self.groups):
                raise ValueError(f"reset: got {len(seeds)} seeds for {len(self.groups)} drone groups")
        self.rngs = [seeding.np_random(s)[0] for s in seeds]
        rep = self._reset_drones(np.ones(self.n, dtype=bool))
        return self.rows.copy(), self._info(rep)

    def _reset_drones(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        rep = _empty_report(self.n)
        for g, (t, idx) in enumerate(self.groups):
            sel = idx[mask[idx]]
            if not sel.size:
                continue
            task, rng = self.tasks[t], self.rngs[g]
            for i in sel:
                self.start_en_m[i] = draw_start(task, self.start_mode, rng)
            self.pos_en_m[sel] = self.start_en_m[sel]
            r = task.observe(self.pos_en_m[sel], rng)
            for k in rep:
                rep[k][sel] = r[k]
        self.slot[mask] = 0
        self.rows[mask] = 0.0
        last = np.full(self.n, int(Move.H)) if self.discrete else np.zeros((self.n, 2))
        self._push(rep, last, mask)
        return rep

    # -- step -------------------------------------------------------------------------------------
    def decode(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(velocity (N, 2) m/s, hover (N,), last-action encoding) for a batch of actions."""
        if self.discrete:
            moves = np.asarray(actions)
            if moves.shape != (self.n,) or not np.issubdtype(moves.dtype, np.integer):
                raise ValueError(f"BatchedLoRaSAR: discrete actions must be an integer array of shape ({self.n},), "
                                 f"got shape {moves.shape}, dtype {moves.dtype}")
            bad = np.flatnonzero((moves < 0) | (moves > 4))
            if bad.size:
                raise ValueError(f"BatchedLoRaSAR: discrete actions must be in 0..4 (E, W, N, S, H), got "
                                 f"{moves[bad[:5]].tolist()} for drone(s) {bad[:5].tolist()}")
            moves = moves.astype(int)
            return MOVE_EN[moves] * self.speed_m_s[:, None], moves == Move.H, moves
        try:
            a = np.asarray(actions, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"BatchedLoRaSAR: continuous actions must be numbers (heading/pi, speed fraction), "
                             f"got {actions!r}") from None
        if a.shape != (self.n, 2):
            raise ValueError(f"BatchedLoRaSAR: continuous actions must have shape ({self.n}, 2) (heading/pi, speed "
                             f"fraction per drone), got shape {a.shape}")
        bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
        if bad.size:
            raise ValueError(f"BatchedLoRaSAR: continuous actions must be finite (heading/pi, speed fraction), got "
                             f"{a[bad[:5]].tolist()} for drone(s) {bad[:5].tolist()}; no drone was moved")
        heading = np.pi * np.clip(a[:, 0], -1.0, 1.0)
        frac = np.clip(a[:, 1], 0.0, 1.0)
        hover = frac <= HOVER_FRACTION_F32
        frac = np.where(hover, 0.0, frac)  # a hover holds the drone still, as in LoRaSARContinuous-v0
        unit = np.stack([np.cos(heading), np.sin(heading)], axis=1) * frac[:, None]
        return unit * self.speed_m_s[:, None], hover, unit

    def step(self, actions: np.ndarray):
        """One slot for every drone. The whole batch of actions is checked first (``decode``): a
        bad action raises ``ValueError`` before any drone moves, and the env stays usable. The
        new positions are committed only once every group's reports are in."""
        vel, hover, last = self.decode(actions)
        d_before = np.hypot(*(self.pos_en_m - self.person_en_m).T)
        rep = _empty_report(self.n)
        new_pos = self.pos_en_m.copy()
        for g, (t, idx) in enumerate(self.groups):
            task = self.tasks[t]
            new_pos[idx] = task.move(self.pos_en_m[idx], vel[idx])
            r = task.observe(new_pos[idx], self.rngs[g])
            for k in rep:
                rep[k][idx] = r[k]
        self.pos_en_m[:] = new_pos
        self.slot += 1
        self._push(rep, last, None)
        d_after = np.hypot(*(self.pos_en_m - self.person_en_m).T)
        terminated = hover & (d_after <= self.found_radius_m)
        truncated = ~terminated & (self.slot >= self.max_slots)
        reward = F.power_reward(rep["prx_dbm"], rep["received"], self.floor_dbm, self.peak_dbm)
        if self.reward_mode == "shaped":
            reward = F.shaped_reward(reward, d_before, d_after, self.step_m, terminated)
        info = self._info(rep)
        done = terminated | truncated
        info["episode_slots"] = np.where(done, self.slot, 0)
        if done.any():
            info["final_obs"] = self.rows[done].copy()
            info["final_index"] = np.flatnonzero(done)
            self._reset_drones(done)
        return self.rows.copy(), reward.astype(np.float32), terminated, truncated, info

    # -- internals --------------------------------------------------------------------------------
    def _push(self, rep: dict[str, np.ndarray], last: np.ndarray, mask: np.ndarray | None) -> None:
        rows = F.encode_rows(rep["prx_dbm"], rep["snr_db"], rep["received"], self.pos_en_m - self.start_en_m,
                             last, self.discrete)
        if mask is None:
            self.rows[:, :-1] = self.rows[:, 1:]
            self.rows[:, -1] = rows
        else:
            self.rows[mask, :-1] = self.rows[mask, 1:]
            self.rows[mask, -1] = rows[mask]

    def _info(self, rep: dict[str, np.ndarray]) -> dict[str, Any]:
        return {"slot": self.slot.copy(), "pos_en_m": self.pos_en_m.copy(),
                "distance_m": np.hypot(*(self.pos_en_m - self.person_en_m).T), **rep}


def _empty_report(n: int) -> dict[str, np.ndarray]:
    return {"received": np.zeros(n, dtype=bool), "rssi_dbm": np.full(n, np.nan),
            "snr_db": np.full(n, np.nan), "prx_dbm": np.full(n, np.nan)}
