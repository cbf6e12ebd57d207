"""The ``rl`` and ``meta`` Policy objects: the trained network flying from a
``SlotObservation`` history, in the environment's rollout and in the companion alike.

Each call to :meth:`LearnedPolicy.act` encodes the slots it has not seen yet with
:func:`policies.features.encode_rows` (the env's own encoding; positions relative to
``ctx.start_enu_m``), steps the LSTM once per slot, and samples the next move from the
softmax with the policy's own generator (deterministic under the ``reset`` seed). A call
that brings no new slot (a repeated call with the same history) ingests nothing and
returns the decision the first call with that history made; a shorter history restarts.

Learning during the mission:
* ``meta`` (Algorithm 2, on by default): every ``adapt_every`` slots the output layer is
  re-adapted from the meta-trained ``phi_0`` with one gradient step of rate ``alpha1`` on
  the mission's last ``adapt_every`` transitions, scored by the observable reward
  (received power above the demodulation floor). Same rule, same numbers as in
  meta-training (``adapt_phi``), computed here in closed form in numpy: a 64x5 layer over
  16 stored LSTM outputs, tens of microseconds, every 16 slots.
* ``rl`` (Algorithm 1's online phase, off by default for reproducible missions): with
  probability ``online_xi`` per slot, one SGD step of rate ``online_lr`` on the output
  layer over a minibatch of ``online_batch`` transitions drawn uniformly from the
  mission's experience memory. The LSTM and hidden layer stay frozen in flight.

Moves are held for ``action_repeat`` (T) slots, open loop, as in training; a hover lasts
one slot.

Declaring found (the paper's ``R_target``): a hover whose newest received power is at
least the free-space power at the slant range over the found radius minus
``target_margin_db`` carries ``Command.found``; other hovers are looks.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch

from policies import features as F
from policies.api import Command, Estimate, Move, SearchContext, SlotObservation
from policies.learned.learners import observable_reward, support_advantage
from policies.learned.net import NumpyStepper, PolicyNet, WeightsError, encode_input, load_weights

WEIGHTS_DIR = Path(__file__).resolve().parent.parent / "weights"
DEFAULT_WEIGHTS = {"rl": WEIGHTS_DIR / "rl.pt", "meta": WEIGHTS_DIR / "meta.pt"}
#: demodulation floor assumed when the context carries no radio facts (SF9, 125 kHz, NF 6 dB)
DEFAULT_FLOOR_DBM = -129.5

#: loaded weights files, keyed by (resolved path, mtime): a relative and an absolute name of
#: one file share an entry, and a rewritten file is read again
_NET_CACHE: dict[tuple[str, float], tuple[PolicyNet, dict[str, Any], NumpyStepper]] = {}


def _load(path: Path, kind: str) -> tuple[PolicyNet, dict[str, Any], NumpyStepper]:
    if path.exists() and not path.is_file():
        raise WeightsError(f"policy {kind!r}: weights file {path} is not a file (a folder?)")
    if not path.is_file():
        raise WeightsError(f"policy {kind!r}: weights file {path} does not exist "
                           f"(train it: python -m policies train {kind} --out {path})")
    key = (str(path.resolve()), path.stat().st_mtime)
    if key not in _NET_CACHE:
        net, blob = load_weights(path, kind=kind)
        _NET_CACHE[key] = (net, blob, NumpyStepper(net))
    entry = _NET_CACHE[key]
    # the kind is checked on every load: the entry may have been made for the other kind
    if entry[1].get("kind") != kind:
        raise WeightsError(f"weights file {path}: holds a {entry[1].get('kind')!r} policy, expected {kind!r}")
    return entry


def free_space_dbm(radio: dict[str, float], slant_m: float) -> float:
    """Free-space received power (dipoles both ends) at ``slant_m``: the found target's base."""
    tx = radio.get("tx_power_dbm", 14.0)
    lam = 299_792_458.0 / (radio.get("freq_mhz", 433.0) * 1e6)
    return tx + 2 * 2.15 - 20.0 * math.log10(4.0 * math.pi * slant_m / lam)


class LearnedPolicy:
    """The network policy; ``kind`` 'rl' or 'meta'. See the module docstring."""

    def __init__(self, kind: str, weights: str | Path | None = None, seed: int | None = 0, online_xi: float = 0.0,
                 online_lr: float = 0.05, online_batch: int = 32, adapt: bool | None = None,
                 target_margin_db: float = 6.0):
        if kind not in DEFAULT_WEIGHTS:
            raise ValueError(f"LearnedPolicy: kind must be 'rl' or 'meta', got {kind!r}")
        if not 0.0 <= online_xi <= 1.0:
            raise ValueError(f"{kind}: online_xi must be in [0, 1], got {online_xi!r}")
        self.name = kind
        self.weights_path = Path(weights) if weights is not None else DEFAULT_WEIGHTS[kind]
        self.net, blob, self.stepper = _load(self.weights_path, kind)
        adapt_cfg = blob.get("meta", {}).get("adapt", {})
        self.adapt = (kind == "meta") if adapt is None else bool(adapt)
        self.adapt_every = int(adapt_cfg.get("adapt_every", 16))
        self.alpha1 = float(adapt_cfg.get("alpha1", 0.5))
        self.inner_gamma = float(adapt_cfg.get("inner_gamma", 0.9))
        self.online_xi, self.online_lr, self.online_batch = float(online_xi), float(online_lr), int(online_batch)
        self.target_margin_db = float(target_margin_db)
        self._seed = seed
        self.reset(SearchContext(), seed)

    # -- Policy API ------------------------------------------------------------------------------
    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.ctx = ctx
        self.rng = np.random.default_rng(self._seed if seed is None else seed)
        self.floor_dbm = float(ctx.radio.get("floor_dbm", DEFAULT_FLOOR_DBM))
        slant = math.hypot(ctx.altitude_m, ctx.found_radius_m)
        self.target_dbm = free_space_dbm(ctx.radio, slant) - self.target_margin_db
        self._clear()

    def _clear(self) -> None:
        w = self.net.cfg.window
        self.window = np.zeros((1, w, self.net.cfg.n_obs), dtype=np.float32)
        self.h = np.zeros(self.net.cfg.lstm_hidden)
        self.c = np.zeros(self.net.cfg.lstm_hidden)
        self.phi0 = {k: v.detach().clone() for k, v in self.net.phi().items()}
        self._set_phi({k: v.clone() for k, v in self.phi0.items()})
        self.seen = 0
        self.last_cmd: Command | None = None
        self.feats: list[np.ndarray] = []
        self.actions: list[int] = []
        self.rewards: list[float] = []
        self.pending: tuple[np.ndarray, int, bool] | None = None
        self.decided: list[float] = []
        self.hold_left = 0
        self.prev_move = int(Move.H)
        self.since_adapt = 0
        self.n_updates = 0

    def _set_phi(self, phi: dict[str, torch.Tensor]) -> None:
        self.phi = phi
        self._phi_np = (phi["out_w"].double().numpy(), phi["out_b"].double().numpy())
        self._phi0_np = (self.phi0["out_w"].double().numpy(), self.phi0["out_b"].double().numpy())

    def estimate(self) -> Estimate | None:
        return None

    def act(self, history: list[SlotObservation]) -> Command:
        if not history:
            raise ValueError(f"{self.name}: act() needs at least the first slot's observation")
        if len(history) < self.seen:
            self._clear()
        feat = None
        for obs in history[self.seen:]:
            feat = self._ingest(obs)
        if feat is None:
            # no new slot (a repeated call): every slot is already ingested, none is again, and
            # this history has had its decision: give the same one, leaving the state (the
            # generator, the hold, the stored transition) as the first call left it
            if self.last_cmd is not None:
                return copy.deepcopy(self.last_cmd)
            feat = self.h  # (not reached through act: the newest slot's LSTM output)
        logits = self.stepper.logits(feat, *self._phi_np)
        probs = np.exp(logits - logits.max())
        probs /= probs.sum()
        sampled = int(self.rng.choice(len(probs), p=probs / probs.sum()))
        held = self.hold_left > 0
        move = self.prev_move if held else sampled
        self.hold_left = self.hold_left - 1 if held else (self.net.cfg.action_repeat - 1 if move != Move.H else 0)
        self.prev_move = move
        self.pending = (feat, move, not held)
        newest = history[-1]
        found = move == Move.H and newest.received and math.isfinite(newest.prx_dbm) and \
            newest.prx_dbm >= self.target_dbm
        self.last_cmd = Command.from_move(move, self.ctx.speed_m_s, found=bool(found),
                                          p=[round(float(p), 4) for p in probs], updates=self.n_updates)
        return copy.deepcopy(self.last_cmd)

    # -- internals -------------------------------------------------------------------------------
    def _ingest(self, obs: SlotObservation) -> np.ndarray:
        start = self.ctx.start_enu_m
        rel = np.array([[obs.pos_enu_m[0] - start[0], obs.pos_enu_m[1] - start[1]]])
        last = obs.last_move if 0 <= int(obs.last_move) < 5 else int(Move.H)
        row = F.encode_rows(np.array([obs.prx_dbm]), np.array([obs.snr_db]), np.array([obs.received]), rel,
                            np.array([last]), True)
        self.window = np.concatenate([self.window[:, 1:], row[None]], axis=1)
        self.h, self.c = self.stepper.step(encode_input(self.window)[0].astype(np.float64), self.h, self.c)
        feat = self.h
        self.seen += 1
        if self.pending is not None:
            r = float(observable_reward(np.array([obs.prx_dbm]), np.array([obs.received]), self.floor_dbm)[0])
            self.feats.append(self.pending[0])
            self.actions.append(self.pending[1])
            self.decided.append(1.0 if self.pending[2] else 0.0)
            self.rewards.append(r)
            self.pending = None
            self.since_adapt += 1
            self._learn()
        return feat

    def _learn(self) -> None:
        if self.adapt and self.since_adapt >= self.adapt_every:
            k = self.adapt_every
            adv = self._advantage(self.rewards[-k:])
            w, b = self.stepper.adapt(*self._phi0_np, np.stack(self.feats[-k:]), np.array(self.actions[-k:]), adv,
                                      np.array(self.decided[-k:]), self.alpha1)
            self._set_phi_np(w, b)
            self.since_adapt = 0
            self.n_updates += 1
        if self.online_xi > 0.0 and self.rng.random() < self.online_xi and len(self.actions) >= 2:
            n = len(self.actions)
            adv_all = self._advantage(self.rewards)
            pick = self.rng.integers(0, n, size=min(self.online_batch, n))
            w, b = self.stepper.adapt(*self._phi_np, np.stack(self.feats)[pick], np.array(self.actions)[pick],
                                      adv_all[pick], np.array(self.decided)[pick], self.online_lr)
            self._set_phi_np(w, b)
            self.n_updates += 1

    def _advantage(self, rewards: list[float]) -> np.ndarray:
        return support_advantage(torch.tensor([rewards], dtype=torch.float32), self.inner_gamma)[0].double().numpy()

    def _set_phi_np(self, w: np.ndarray, b: np.ndarray) -> None:
        self._phi_np = (w, b)
        self.phi = {"out_w": torch.from_numpy(w).float(), "out_b": torch.from_numpy(b).float()}


def make_rl(**kwargs: Any) -> LearnedPolicy:
    return LearnedPolicy("rl", **kwargs)


def make_meta(**kwargs: Any) -> LearnedPolicy:
    return LearnedPolicy("meta", **kwargs)
