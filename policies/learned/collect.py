"""Experience collection for training: N drones of :class:`policies.batched.BatchedLoRaSAR`
flown by the network, one chunk of slots at a time, into an experience memory.

The collector keeps each drone's LSTM state across chunks (zeroed when its episode ends)
and, for the meta policy, flies every drone with its own adapted head ``phi'``: every
``adapt_every`` slots of an episode the drone's head is re-adapted from ``phi_0`` on the
drone's last ``adapt_every`` transitions (observable power reward), exactly as
:class:`policies.learned.agent.LearnedPolicy` does in a mission. Each such adaptation is a
*segment*: its support set is kept (detached) so the meta step can differentiate through
the adaptation again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from policies.batched import BatchedLoRaSAR
from policies.learned.learners import adapt_phi, observable_reward, support_advantage
from policies.learned.net import encode_input


@dataclass
class Chunk:
    """One chunk of experience, (L, B) arrays, ready for minibatches over drones."""

    rows: torch.Tensor
    """(L, B, n_in) network input (:func:`~policies.learned.net.encode_input`) the action was taken on"""
    starts: torch.Tensor
    """(L, B) bool: an episode begins at this row (LSTM state zeroed before it)"""
    state0: tuple[torch.Tensor, torch.Tensor]
    """LSTM state of every drone before the chunk's first row"""
    actions: torch.Tensor
    rewards: np.ndarray
    values: np.ndarray
    dones: np.ndarray
    last_value: np.ndarray
    decision: torch.Tensor
    """(L, B) bool: the policy chose this slot's action (false: a held move)"""
    logp: torch.Tensor
    """(L, B) log-probability of the flown action under the head that flew it (clipped surrogate)"""
    labels: torch.Tensor
    """(L, B) long: the teacher's move (straight at the person; H inside the found radius) - training only"""
    seg_id: torch.Tensor
    """(L, B) long: which adapted head flew this slot (-1: phi_0)"""
    sup_feat: torch.Tensor
    """(S, K, hidden) support LSTM outputs of each segment (detached)"""
    sup_actions: torch.Tensor
    sup_adv: torch.Tensor
    sup_weight: torch.Tensor


class Collector:
    """Flies the network on a batched env; ``collect(L)`` returns one :class:`Chunk`."""

    def __init__(self, net, env: BatchedLoRaSAR, seed: int, meta: bool, adapt_every: int, alpha1: float,
                 inner_gamma: float, torch_gen: torch.Generator):
        self.net, self.env, self.meta = net, env, meta
        self.k, self.alpha1, self.inner_gamma = int(adapt_every), float(alpha1), float(inner_gamma)
        self.gen = torch_gen
        obs, _ = env.reset(seed=seed)
        self.rows = torch.from_numpy(encode_input(obs))
        n = env.n
        self.state = net.initial_state(n)
        self.starts = torch.ones(n, dtype=torch.bool)
        self.ep_return = np.zeros(n)
        self.finished: list[tuple[float, bool, int]] = []
        """(return, found, slots) of every episode finished since the last ``pop_finished``"""
        self.first_episode: list[tuple[float, bool, int] | None] = [None] * n
        """(return, found, slots) of each drone's first episode, None until it ends (unbiased evaluation)"""
        hid = net.cfg.lstm_hidden
        self.buf_feat = torch.zeros(n, self.k, hid)
        self.buf_act = torch.zeros(n, self.k, dtype=torch.long)
        self.buf_rew = torch.zeros(n, self.k)
        self.buf_dec = torch.zeros(n, self.k)
        self.buf_len = np.zeros(n, dtype=int)
        self.repeat = int(net.cfg.action_repeat)
        self.hold_left = np.zeros(n, dtype=int)
        self.prev_action = np.full(n, 4)
        self.phi_w = net.out_w.detach().unsqueeze(0).repeat(n, 1, 1)
        self.phi_b = net.out_b.detach().unsqueeze(0).repeat(n, 1)
        self.cur_seg = np.full(n, -1)
        self.cur_seg_data: dict[int, tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = {}

    def pop_finished(self) -> list[tuple[float, bool, int]]:
        out, self.finished = self.finished, []
        return out

    def _reset_heads(self, mask: np.ndarray) -> None:
        idx = torch.from_numpy(np.flatnonzero(mask))
        self.phi_w[idx] = self.net.out_w.detach()
        self.phi_b[idx] = self.net.out_b.detach()
        self.cur_seg[mask] = -1
        self.buf_len[mask] = 0

    def teacher(self) -> np.ndarray:
        """The privileged teacher's move per drone: the axis move that closes most distance,
        H within the found radius (it reads the person's position: training only)."""
        env = self.env
        d = env.person_en_m - env.pos_en_m
        move = np.where(np.abs(d[:, 0]) >= np.abs(d[:, 1]), np.where(d[:, 0] >= 0, 0, 1), np.where(d[:, 1] >= 0, 2, 3))
        return np.where(np.hypot(d[:, 0], d[:, 1]) <= env.found_radius_m, 4, move)

    @torch.no_grad()
    def collect(self, length: int, teacher_prob: float = 0.0) -> Chunk:
        net, env, n = self.net, self.env, self.env.n
        # segments alive at the chunk start are carried into this chunk's segment list
        seg_feat, seg_act, seg_adv = [], [], []
        remap = {}
        seg_w = []
        for i in np.flatnonzero(self.cur_seg >= 0):
            f, a, adv, w = self.cur_seg_data[int(i)]
            remap[int(i)] = len(seg_feat)
            seg_feat.append(f), seg_act.append(a), seg_adv.append(adv), seg_w.append(w)
        self.cur_seg = np.array([remap.get(i, -1) for i in range(n)])
        if self.meta:
            # heads in flight must stay those of their (carried) segments; phi_0 may have moved
            self._refresh_carried(seg_feat, seg_act, seg_adv, seg_w)
        else:
            self.phi_w[:] = net.out_w.detach()
            self.phi_b[:] = net.out_b.detach()
        state0 = (self.state[0].clone(), self.state[1].clone())
        rows_l, starts_l, act_l, rew_l, val_l, done_l, seg_l, dec_l, lab_l = [], [], [], [], [], [], [], [], []
        logp_l = []
        rng = np.random.default_rng(int(torch.randint(0, 2**31, (1,), generator=self.gen)))
        floor = env.floor_dbm
        for _ in range(length):
            keep = (~self.starts).float().unsqueeze(1)
            feat, self.state = net.step(self.rows, (self.state[0] * keep, self.state[1] * keep))
            logits = net.logits(feat, {"out_w": self.phi_w, "out_b": self.phi_b})
            sampled = torch.multinomial(torch.softmax(logits, -1), 1, generator=self.gen).squeeze(1).numpy()
            label = self.teacher()
            if teacher_prob > 0.0:
                sampled = np.where(rng.random(n) < teacher_prob, label, sampled)
                by_teacher = sampled == label
            else:
                by_teacher = np.zeros(n, dtype=bool)
            held = self.hold_left > 0
            act_np = np.where(held, self.prev_action, sampled)
            self.hold_left = np.where(held, self.hold_left - 1, np.where(act_np != 4, self.repeat - 1, 0))
            self.prev_action = act_np
            action = torch.from_numpy(act_np)
            logp_l.append(torch.log_softmax(logits, -1).gather(1, action.unsqueeze(1)).squeeze(1))
            decided = torch.from_numpy(~held)
            lab_l.append(torch.from_numpy(np.where(held, -1, label)))
            on_policy = torch.from_numpy(~held & ~(by_teacher & (teacher_prob > 0.0)))
            value = net.value(feat)
            obs, reward, term, trunc, info = env.step(act_np)
            done = term | trunc
            self.hold_left[done] = 0
            self.prev_action[done] = 4
            dec_l.append(on_policy)
            rows_l.append(self.rows), starts_l.append(self.starts), act_l.append(action)
            rew_l.append(reward.astype(np.float64)), val_l.append(value.numpy().astype(np.float64))
            done_l.append(done.astype(np.float64)), seg_l.append(torch.from_numpy(self.cur_seg.copy()))
            self.ep_return += reward
            if self.meta:
                obs_r = observable_reward(info["prx_dbm"], info["received"], floor)
                j = torch.from_numpy(self.buf_len)
                ar = torch.arange(n)
                self.buf_feat[ar, j] = feat
                self.buf_act[ar, j] = action
                self.buf_rew[ar, j] = torch.from_numpy(obs_r).float()
                self.buf_dec[ar, j] = decided.float()
                self.buf_len += 1
                ready = (self.buf_len >= self.k) & ~done
                if ready.any():
                    self._adapt(np.flatnonzero(ready), seg_feat, seg_act, seg_adv, seg_w)
            for i in np.flatnonzero(done):
                ep = (float(self.ep_return[i]), bool(term[i]), int(info["episode_slots"][i]))
                self.finished.append(ep)
                if self.first_episode[i] is None:
                    self.first_episode[i] = ep
            self.ep_return[done] = 0.0
            if done.any():
                self._reset_heads(done)
            self.rows = torch.from_numpy(encode_input(obs))
            self.starts = torch.from_numpy(done.copy())
        keep = (~self.starts).float().unsqueeze(1)
        feat, _ = net.step(self.rows, (self.state[0] * keep, self.state[1] * keep))
        last_value = net.value(feat).numpy().astype(np.float64)
        hid = net.cfg.lstm_hidden
        return Chunk(
            rows=torch.stack(rows_l), starts=torch.stack(starts_l), state0=state0, actions=torch.stack(act_l),
            rewards=np.stack(rew_l), values=np.stack(val_l), dones=np.stack(done_l), last_value=last_value,
            decision=torch.stack(dec_l), logp=torch.stack(logp_l), labels=torch.stack(lab_l).long(), seg_id=torch.stack(seg_l).long(),
            sup_feat=torch.stack(seg_feat) if seg_feat else torch.zeros(0, self.k, hid),
            sup_actions=torch.stack(seg_act) if seg_act else torch.zeros(0, self.k, dtype=torch.long),
            sup_adv=torch.stack(seg_adv) if seg_adv else torch.zeros(0, self.k),
            sup_weight=torch.stack(seg_w) if seg_w else torch.zeros(0, self.k),
        )

    def _adapt(self, idx: np.ndarray, seg_feat: list, seg_act: list, seg_adv: list, seg_w: list) -> None:
        t = torch.from_numpy(idx)
        feat, act, w = self.buf_feat[t].clone(), self.buf_act[t].clone(), self.buf_dec[t].clone()
        adv = support_advantage(self.buf_rew[t], self.inner_gamma)
        with torch.enable_grad():
            phi = adapt_phi(self.net, {"out_w": self.net.out_w.detach(), "out_b": self.net.out_b.detach()},
                            feat, act, adv, self.alpha1, weight=w)
        self.phi_w[t] = phi["out_w"]
        self.phi_b[t] = phi["out_b"]
        for j, i in enumerate(idx):
            self.cur_seg[i] = len(seg_feat)
            self.cur_seg_data[int(i)] = (feat[j], act[j], adv[j], w[j])
            seg_feat.append(feat[j]), seg_act.append(act[j]), seg_adv.append(adv[j]), seg_w.append(w[j])
        self.buf_len[idx] = 0

    def _refresh_carried(self, seg_feat: list, seg_act: list, seg_adv: list, seg_w: list) -> None:
        live = np.flatnonzero(self.cur_seg >= 0)
        if live.size:
            f = torch.stack([seg_feat[self.cur_seg[i]] for i in live])
            a = torch.stack([seg_act[self.cur_seg[i]] for i in live])
            adv = torch.stack([seg_adv[self.cur_seg[i]] for i in live])
            w = torch.stack([seg_w[self.cur_seg[i]] for i in live])
            with torch.enable_grad():
                phi = adapt_phi(self.net, {"out_w": self.net.out_w.detach(), "out_b": self.net.out_b.detach()},
                                f, a, adv, self.alpha1, weight=w)
            t = torch.from_numpy(live)
            self.phi_w[t] = phi["out_w"]
            self.phi_b[t] = phi["out_b"]
        dead = torch.from_numpy(np.flatnonzero(self.cur_seg < 0))
        self.phi_w[dead] = self.net.out_w.detach()
        self.phi_b[dead] = self.net.out_b.detach()
