"""The learning rules: REINFORCE (the paper's Algorithm 1) and the MAML adaptation step
(the paper's Algorithm 2), shared by training (``policies.train``) and by the policies
when they learn online during a mission.

* ``observable_reward`` is the paper's reward, received power per slot, normalised with
  what a real drone knows (the demodulation floor from the radio facts): it is the only
  signal available in flight, so online training and the MAML inner step use it.
* ``adapt_phi`` is the adaptation step ``phi' = phi - alpha_1 * grad L_in(phi)`` of
  Algorithm 2, batched over independent support sets (one per drone and adaptation point),
  differentiable with respect to ``phi`` (second order) for meta-training.
* ``reinforce_loss`` is the policy-gradient loss with a learned baseline and an entropy bonus.
"""

from __future__ import annotations

import numpy as np
import torch

#: received power span (dB above the floor) that maps to observable reward 1
OBS_REWARD_SPAN_DB = 60.0


def observable_reward(prx_dbm: np.ndarray, received: np.ndarray, floor_dbm: np.ndarray | float) -> np.ndarray:
    """Received power above the demodulation floor, in units of 60 dB, clipped to [0, 1.5]; 0 when lost."""
    r = (np.nan_to_num(np.asarray(prx_dbm, dtype=float), nan=-1e9) - np.asarray(floor_dbm)) / OBS_REWARD_SPAN_DB
    return np.where(np.asarray(received, dtype=bool), np.clip(r, 0.0, 1.5), 0.0)


def support_advantage(reward: torch.Tensor, gamma: float) -> torch.Tensor:
    """Advantages for support sets (S, K) of observable rewards, ``reward[:, k]`` being the
    reward of the slot *reached* by action k: the discounted mean of the rewards from k on,
    centred and scaled per set."""
    s, k = reward.shape
    g = torch.zeros(s)
    norm = torch.zeros(())
    out = torch.zeros(s, k)
    for j in range(k - 1, -1, -1):
        g = reward[:, j] + gamma * g
        norm = 1.0 + gamma * norm
        out[:, j] = g / norm
    out = out - out.mean(dim=1, keepdim=True)
    return out / (out.std(dim=1, keepdim=True) + 1e-3)


def inner_loss_per_set(logits: torch.Tensor, actions: torch.Tensor, adv: torch.Tensor,
                       weight: torch.Tensor | None = None) -> torch.Tensor:
    """REINFORCE surrogate per support set: logits (S, K, A), actions (S, K), adv (S, K) -> (S,);
    ``weight`` (S, K) 1 for slots where the policy decided, 0 for held moves."""
    logp = torch.log_softmax(logits, dim=-1).gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    if weight is None:
        return -(logp * adv).mean(dim=1)
    return -(logp * adv * weight).sum(dim=1) / weight.sum(dim=1).clamp(min=1.0)


def adapt_phi(net, phi: dict[str, torch.Tensor], feat: torch.Tensor, actions: torch.Tensor, adv: torch.Tensor,
              alpha: float, steps: int = 1, create_graph: bool = False,
              weight: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Algorithm 2's adaptation step for S support sets at once.

    ``phi``: unbatched fast parameters; ``feat`` (S, K, hidden) LSTM outputs of the support
    slots, ``actions`` (S, K), ``adv`` (S, K). Returns batched ``phi'`` with leading dim S.
    """
    s = feat.shape[0]
    cur = {k: v.unsqueeze(0).expand(s, *v.shape) for k, v in phi.items()}
    if not create_graph:
        cur = {k: v.detach().clone().requires_grad_(True) for k, v in cur.items()}
    for _ in range(steps):
        if not create_graph:
            cur = {k: v.detach().requires_grad_(True) for k, v in cur.items()}
        lw = {"out_w": cur["out_w"].unsqueeze(1).expand(s, feat.shape[1], *cur["out_w"].shape[1:]),
              "out_b": cur["out_b"].unsqueeze(1).expand(s, feat.shape[1], cur["out_b"].shape[-1])}
        loss = inner_loss_per_set(net.logits(feat, lw), actions, adv, weight).sum()
        grads = torch.autograd.grad(loss, list(cur.values()), create_graph=create_graph)
        cur = {k: v - alpha * g for (k, v), g in zip(cur.items(), grads, strict=True)}
    if not create_graph:
        cur = {k: v.detach() for k, v in cur.items()}
    return cur


def gae(rewards: np.ndarray, values: np.ndarray, dones: np.ndarray, last_value: np.ndarray,
        gamma: float, lam: float) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns for a rollout (L, B): ``dones[t]`` true when slot t ended its
    episode (terminated or truncated; no bootstrap across it)."""
    n = rewards.shape[0]
    adv = np.zeros_like(rewards)
    last = np.zeros(rewards.shape[1])
    for t in range(n - 1, -1, -1):
        nxt = last_value if t == n - 1 else values[t + 1]
        nonterm = 1.0 - dones[t]
        delta = rewards[t] + gamma * nxt * nonterm - values[t]
        last = delta + gamma * lam * nonterm * last
        adv[t] = last
    return adv, adv + values


def reinforce_loss(logits: torch.Tensor, actions: torch.Tensor, adv: torch.Tensor, values: torch.Tensor,
                   returns: torch.Tensor, ent_coef: float, vf_coef: float,
                   decision: torch.Tensor, logp_old: torch.Tensor | None = None,
                   clip: float = 0.0) -> tuple[torch.Tensor, dict[str, float]]:
    """Policy-gradient loss over a minibatch of slots (flattened), with advantages normalised
    over the slots where the policy decided (``decision``; held moves carry no gradient).

    ``clip`` > 0 (with ``logp_old``, the log-probability of each action when it was flown)
    replaces the plain surrogate ``logp * adv`` by the clipped importance-ratio surrogate
    ``min(r * adv, clip(r, 1 - clip, 1 + clip) * adv)``, ``r = exp(logp - logp_old)`` (PPO):
    the memory can then be reused for several epochs without one minibatch pushing the
    policy far from the one that collected it. At the first step of an iteration r = 1 and
    the gradient is REINFORCE's."""
    d = decision.float()
    nd = d.sum().clamp(min=1.0)
    mu = (adv * d).sum() / nd
    sd = torch.sqrt((((adv - mu) * d) ** 2).sum() / nd) + 1e-6
    adv = (adv - mu) / sd
    logp_all = torch.log_softmax(logits, dim=-1)
    logp = logp_all.gather(-1, actions.unsqueeze(-1)).squeeze(-1)
    entropy = (-(logp_all.exp() * logp_all).sum(-1) * d).sum() / nd
    if clip > 0.0:
        if logp_old is None:
            raise ValueError("reinforce_loss: clip > 0 needs logp_old")
        ratio = torch.exp(logp - logp_old)
        surr = torch.minimum(ratio * adv, torch.clamp(ratio, 1.0 - clip, 1.0 + clip) * adv)
        pg = -(surr * d).sum() / nd
    else:
        pg = -(logp * adv * d).sum() / nd
    vf = 0.5 * ((values - returns) ** 2).mean()
    loss = pg + vf_coef * vf - ent_coef * entropy
    return loss, {"pg_t": pg, "pg": float(pg.detach()), "vf": float(vf.detach()), "entropy": float(entropy.detach())}
