"""Gymnasium environments of the LoRa search: ``LoRaSAR-v0`` and ``LoRaSARContinuous-v0``.

The environment steps the world model (``sitl.world``) directly, one slot per step, with no
wall clock. Its slot physics and channel cache live in :mod:`policies.tasks`; the
observation encoding in :mod:`policies.features`; the batched form in
:mod:`policies.batched`.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from policies import features as F
from policies.api import MOVE_EN, Move
from policies.tasks import HOVER_SPEED_FRACTION, Task, TaskError, make_task

REWARD_MODES = ("power", "shaped")
START_MODES = ("scenario", "bearing")
#: the continuous variant's hover threshold at its action space's float32 precision, so that
#: a speed fraction of ``float32(0.1)`` is a hover, as 10 % of the speed is in ``policies.rollout``
HOVER_FRACTION_F32 = float(np.float32(HOVER_SPEED_FRACTION))


def resolve_task(options: dict[str, Any] | None, default: Task | None, default_scenario: Any,
                 default_task_options: dict[str, Any]) -> Task:
    """The task an episode runs on, from ``reset(options=...)``."""
    options = dict(options or {})
    options.pop("start_mode", None)
    if "task" in options:
        task = options.pop("task")
        if not isinstance(task, Task):
            raise TaskError(f"reset option 'task': expected a policies.tasks.Task, got {type(task).__name__}")
        if options:
            raise TaskError(f"reset option 'task' excludes the other task options {sorted(options)}")
        return task
    if not options and default is not None:
        return default
    scenario = options.pop("scenario", default_scenario)
    merged = {**default_task_options, **options}
    return make_task(scenario, **merged)


#: bearings ``start_mode="bearing"`` draws before it falls back to the scenario's start
BEARING_TRIES = 32


def draw_start_checked(task: Task, mode: str, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """(the episode's start, whether a bearing start fell back to the scenario's start).

    ``"scenario"``: the task's start. ``"bearing"``: the task's start distance from the person
    on a uniform random bearing, redrawn while the point lies outside the geofence; after
    ``BEARING_TRIES`` draws outside it, the task's own start (see ``LoRaSAREnv``, "Starting state").
    """
    if mode == "scenario":
        return np.asarray(task.start_en_m, dtype=float), False
    if mode == "bearing":
        d = task.start_distance_m
        for _ in range(BEARING_TRIES):
            b = rng.uniform(0.0, 2.0 * math.pi)
            p = np.asarray(task.person_en_m) + d * np.array([math.cos(b), math.sin(b)])
            if math.dist(p, task.fence_center_en_m) <= task.fence_radius_m:
                return p, False
        return np.asarray(task.start_en_m, dtype=float), True
    raise TaskError(f"start_mode must be one of {START_MODES}, got {mode!r}")


def draw_start(task: Task, mode: str, rng: np.random.Generator) -> np.ndarray:
    """The episode's start: the scenario's, or the same range from the person at a random bearing
    (:func:`draw_start_checked`, which also says whether the bearing start fell back)."""
    return draw_start_checked(task, mode, rng)[0]


def discrete_move(action: Any, env_id: str = "LoRaSAR-v0") -> int:
    """The move of one ``Discrete(5)`` action: a Python or numpy integer (or a 0-d integer
    array) in 0..4. Anything else (a float, a bool, a string, a shape-(1,) array) is a
    ``ValueError`` naming the action, never a truncation."""
    a = action
    if isinstance(a, np.ndarray):
        if a.ndim != 0 or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"{env_id} action must be an integer in 0..4 (E, W, N, S, H), got {action!r} "
                             f"(an array of shape {a.shape}, dtype {a.dtype})")
        a = a.item()
    if isinstance(a, bool | np.bool_) or not isinstance(a, int | np.integer):
        raise ValueError(f"{env_id} action must be an integer in 0..4 (E, W, N, S, H), got {action!r} "
                         f"({type(action).__name__})")
    move = int(a)
    if not 0 <= move < 5:
        raise ValueError(f"{env_id} action must be in 0..4 (E, W, N, S, H), got {action!r}")
    return move


class LoRaSAREnv(gym.Env):
    """Fly a LoRa gateway drone to a lost person's beacon, one slot per step.

    ## Description
    A drone at a fixed altitude (300 m by default) carries a LoRa gateway; once per slot
    (τ = 2 s) the person's beacon transmits and the gateway reports RSSI and SNR, or nothing
    when the beacon was lost (below the demodulation floor, or dropped). The drone moves
    E, W, N, S at speed v (20 m/s: 40 m per slot) or hovers. The task: stand over the person.
    Terrain (plain, canyon, valley), radio and geometry come from a ``sitl`` scenario.

    ## Action space
    ``Discrete(5)``: the paper's moves as ``policies.api.Move``: 0 E, 1 W, 2 N, 3 S, 4 H (hover).

    ## Observation space
    ``Box(shape=(H, 11), float32)``: the last ``H`` slots, oldest first, newest in the last
    row; rows before the first slot are all zero (``valid`` = 0). One row:

    | col | quantity                           | unit / normalisation                  | bounds     |
    |-----|------------------------------------|---------------------------------------|------------|
    | 0   | received power P_rx (0 when lost)  | (P_rx_dBm + 110) / 20                 | [-4, 4]    |
    | 1   | beacon lost flag                   | 1 lost, 0 received                    | [0, 1]     |
    | 2   | SNR (0 when lost)                  | SNR_dB / 10                           | [-4, 4]    |
    | 3   | east of the start                  | km                                    | [-50, 50]  |
    | 4   | north of the start                 | km                                    | [-50, 50]  |
    | 5   | valid row                          | 1 for a real slot, 0 for padding      | [0, 1]     |
    | 6-10| last move (one-hot E, W, N, S, H)  | 1 for the move that led to this slot  | [0, 1]     |

    P_rx is the companion's formula ``RSSI − 10·log10(1 + 10^(−SNR/10))`` on the chip's
    quantised RSSI and SNR. The physical values (dBm, dB, metres) are also in ``info``.

    ## Rewards
    ``reward_mode="power"`` (the paper's): the received power of the slot, normalised to
    0 at the demodulation floor (and for a lost beacon) and 1 at the mean power straight
    above the person, clipped to [0, 1.5]. ``reward_mode="shaped"``: 0.1 × that, plus the
    metres closed towards the person divided by v·τ, minus 0.05 per slot, plus 10 on finding.

    ## Starting state
    The drone starts at the scenario's start position (``start_mode="scenario"``), or at the
    same distance from the person on a bearing drawn from ``np_random``
    (``start_mode="bearing"``). The first observation is the report at the start; last move H.

    A bearing start must lie inside the geofence: a bearing whose point falls outside is
    redrawn, up to 32 draws; when all 32 fall outside, the episode starts at the scenario's
    start instead (``info["start_fallback"]`` is True in ``reset``'s info). The fallback keeps
    the start distance, the episode's difficulty, with a bounded number of draws. So if a
    fraction ``f`` of the circle of that radius around the person lies inside the fence, a reset
    falls back with probability ``(1 - f)**32`` and otherwise starts uniformly on the arc inside
    the fence. For the built-in scenarios' own geometry a fallback is negligible (``f`` = 1 on
    plain and canyon, 0.63 on valley, 0.43 on plain_08r: below 1e-7). For a person and start
    near opposite edges of the fence, ``f`` is small and about half of the episodes can share
    the scenario start (person at (14900, 0) and start at (-14900, 0) on ``plain``: 48 % of
    the resets). ``policies.rollout`` and ``BatchedLoRaSAR`` draw the
    start the same way (``policies.env.draw_start``).

    ## Episode end
    *terminated*: the first slot at whose end the drone is within ``found_radius_m``
    (50 m, horizontal) of the person having commanded H in that slot: "slots to find" is
    the number of steps taken, counting that hover slot. *truncated*: ``max_slots`` (600,
    the 20-minute battery) steps without that.

    ## Slot dynamics
    The ideal move: v·τ metres along the command in each slot, no acceleration transient
    (see ``policies.tasks``; ``policies eval --dynamics multicopter`` flies the SITL
    vehicle's kinematics instead), position clipped to the geofence circle.

    ## Arguments
    ``gymnasium.make("LoRaSAR-v0", scenario="plain", history_len=8, reward_mode="power",
    start_mode="scenario", task_options=None)``; ``task_options`` are
    ``policies.tasks.make_task`` overrides (``seed``, ``person_en_m``, ``start_en_m``,
    ``radio``, ``loss_probability``, ...), each checked as the scenario loader checks a
    scenario file's key (a bad one is a ``ValueError`` naming it). ``reset(seed=..., options=...)`` takes the same
    keys plus ``scenario``, ``start_mode`` and ``task`` (a prebuilt ``Task``), so meta-RL
    can sample a task per episode; with no task keys the previous task is kept. Channel maps
    are cached per (scenario, seed, person, radio, altitude). ``reset(seed=s)`` seeds the
    episode's draws (start bearing, fading, noise, lost beacons), not the map: the terrain and
    its shadowing field stay the scenario's, so episodes differ only in those draws unless
    ``options={"shadow_seed": k}`` draws a fresh shadowing field on the same terrain (as
    ``policies eval`` does per search) or ``options={"seed": k}`` builds the scenario's world
    from another seed (another terrain geometry).

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns the search area from above as a
    ``(256, 256, 3)`` uint8 frame, north up, spanning the fence (``policies.render``): the
    terrain's hillshade, the fence (white), the person (red cross) and its found radius (red
    ring), the path flown (yellow) and the drone (blue; white-rimmed when the last slot's
    beacon was lost). ``render_mode=None`` (the default): ``render()`` returns None. Any other
    mode is a ``ValueError`` at construction. ``metadata["render_fps"]`` (4) is a playback rate:
    a slot is 2 s of flight.

    ## Version history
    * v0: initial version. (Under the same id: a discrete action that is not an integer, such
      as -0.5, 1.9, True or "3", was truncated to a move, and is now a ``ValueError``;
      ``render_mode`` is now checked. ``render_mode="rgb_array"`` added.)
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    discrete = True

    def __init__(self, scenario: Any = "plain", history_len: int = 8, reward_mode: str = "power",
                 start_mode: str = "scenario", task_options: dict[str, Any] | None = None,
                 render_mode: str | None = None):
        if reward_mode not in REWARD_MODES:
            raise ValueError(f"reward_mode must be one of {REWARD_MODES}, got {reward_mode!r}")
        if start_mode not in START_MODES:
            raise ValueError(f"start_mode must be one of {START_MODES}, got {start_mode!r}")
        if int(history_len) < 1:
            raise ValueError(f"history_len must be >= 1, got {history_len!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        self.history_len = int(history_len)
        self.reward_mode = reward_mode
        self.start_mode = start_mode
        self.render_mode = render_mode
        self._scenario = scenario
        self._task_options = dict(task_options or {})
        self.task: Task | None = None
        low, high = F.obs_bounds(self.discrete)
        shape = (self.history_len, low.shape[0])
        self.observation_space = spaces.Box(np.broadcast_to(low, shape).copy(),
                                            np.broadcast_to(high, shape).copy(), dtype=np.float32)
        self.action_space = self._make_action_space()
        self._rows = np.zeros(shape, dtype=np.float32)
        self.pos_en_m = np.zeros(2)
        self.slot = 0
        self._path: list[np.ndarray] = []
        self._received = True
        self._render_bg: tuple[Task, np.ndarray] | None = None

    def _make_action_space(self) -> spaces.Space:
        return spaces.Discrete(5)

    # -- action decoding -------------------------------------------------------------------------
    def _decode(self, action: Any) -> tuple[np.ndarray, bool, np.ndarray]:
        """(velocity east/north m/s, hover?, last-action encoding) for one action."""
        move = discrete_move(action)
        return MOVE_EN[move] * self.task.speed_m_s, move == Move.H, np.array(move)

    # -- gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.task = resolve_task(options, self.task, self._scenario, self._task_options)
        mode = (options or {}).get("start_mode", self.start_mode)
        self.start_en_m, fell_back = draw_start_checked(self.task, mode, self.np_random)
        self.pos_en_m = self.start_en_m.copy()
        self.slot = 0
        self._rows[:] = 0.0
        last = np.array(int(Move.H)) if self.discrete else np.zeros(2)
        rep = self.task.observe(self.pos_en_m[None], self.np_random)
        self._push(rep, last)
        self._path = [self.pos_en_m.copy()]
        self._received = bool(rep["received"][0])
        info = self._info(rep)
        info["start_fallback"] = fell_back
        return self._rows.copy(), info

    def render(self) -> np.ndarray | None:
        """The frame of the slot just flown (``render_mode="rgb_array"``), else None."""
        if self.render_mode is None:
            return None
        if self.task is None:
            raise RuntimeError("LoRaSAR: call reset() before render()")
        from policies import render as R

        if self._render_bg is None or self._render_bg[0] is not self.task:
            self._render_bg = (self.task, R.background(self.task))
        return R.frame(self.task, np.array(self._path), self._received, self._render_bg[1])

    def step(self, action: Any):
        if self.task is None:
            raise RuntimeError("LoRaSAR: call reset() before step()")
        vel, hover, last = self._decode(action)
        d_before = float(self.task.distance_m(self.pos_en_m))
        self.pos_en_m = self.task.move(self.pos_en_m[None], vel[None])[0]
        self.slot += 1
        rep = self.task.observe(self.pos_en_m[None], self.np_random)
        self._push(rep, last)
        self._path.append(self.pos_en_m.copy())
        self._received = bool(rep["received"][0])
        d_after = float(self.task.distance_m(self.pos_en_m))
        terminated = bool(hover and d_after <= self.task.found_radius_m)
        truncated = bool(not terminated and self.slot >= self.task.max_slots)
        r = F.power_reward(rep["prx_dbm"], rep["received"], self.task.floor_dbm, self.task.peak_dbm)
        if self.reward_mode == "shaped":
            r = F.shaped_reward(r, d_before, d_after, self.task.step_m, terminated)
        return self._rows.copy(), float(r[0]), terminated, truncated, self._info(rep)

    # -- internals -------------------------------------------------------------------------------
    def _push(self, rep: dict[str, np.ndarray], last: np.ndarray) -> None:
        rel = (self.pos_en_m - self.start_en_m)[None]
        row = F.encode_rows(rep["prx_dbm"], rep["snr_db"], rep["received"], rel, last[None], self.discrete)
        self._rows[:-1] = self._rows[1:]
        self._rows[-1] = row[0]

    def _info(self, rep: dict[str, np.ndarray]) -> dict[str, Any]:
        return {
            "slot": self.slot,
            "pos_en_m": self.pos_en_m.copy(),
            "received": bool(rep["received"][0]),
            "rssi_dbm": float(rep["rssi_dbm"][0]),
            "snr_db": float(rep["snr_db"][0]),
            "prx_dbm": float(rep["prx_dbm"][0]),
            "distance_m": float(self.task.distance_m(self.pos_en_m)),
        }


class LoRaSARContinuousEnv(LoRaSAREnv):
    """``LoRaSARContinuous-v0``: as ``LoRaSAR-v0`` with a free heading and speed.

    ## Action space
    ``Box([-1, 0], [1, 1], float32)``: ``a[0]`` is the heading as a fraction of π,
    counter-clockwise from east in the local east/north frame (0 east, 0.5 north, ±1 west,
    −0.5 south); ``a[1]`` is the speed as a fraction of v. A speed fraction ≤ 0.1 is a hover,
    as in ``LoRaSAR-v0`` and the evaluation loop (``policies.rollout``): the drone holds its
    position for the slot, and the hover ends the episode when within the found radius.

    ## Observation space
    ``Box(shape=(H, 8), float32)``: columns 0-5 as in ``LoRaSAR-v0``; columns 6-7 are the
    last commanded velocity east and north as fractions of v, in [-1, 1] (0, 0 after a hover).

    ## Version history
    * v0: initial version. (A hover first moved the drone its speed fraction × v·τ, up to
      4 m, unlike the documented hover and the evaluation loop; fixed under the same id.)
    """

    discrete = False

    def _make_action_space(self) -> spaces.Space:
        return spaces.Box(np.array([-1.0, 0.0], dtype=np.float32), np.array([1.0, 1.0], dtype=np.float32),
                          dtype=np.float32)

    def _decode(self, action: Any) -> tuple[np.ndarray, bool, np.ndarray]:
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape[0] != 2 or not np.all(np.isfinite(a)):
            raise ValueError(f"LoRaSARContinuous-v0 action must be (heading/pi, speed fraction), got {action!r}")
        heading = math.pi * float(np.clip(a[0], -1.0, 1.0))
        frac = float(np.clip(a[1], 0.0, 1.0))
        hover = frac <= HOVER_FRACTION_F32
        if hover:  # a hover holds the drone still, as policies.rollout flies it
            frac = 0.0
        unit = np.array([math.cos(heading), math.sin(heading)])
        return unit * frac * self.task.speed_m_s, hover, unit * frac
