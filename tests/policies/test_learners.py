"""The learning rule's loss: plain REINFORCE and its clipped importance-ratio (PPO) form."""

from __future__ import annotations

import pytest
import torch

from policies.learned.learners import reinforce_loss


def _batch(n: int = 32, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(n, 5, generator=g)
    actions = torch.randint(0, 5, (n,), generator=g)
    adv = torch.randn(n, generator=g)
    values = torch.zeros(n)
    returns = torch.zeros(n)
    decision = torch.ones(n, dtype=torch.bool)
    return logits, actions, adv, values, returns, decision


def _pg_grad(logits, *rest, **kw):
    x = logits.clone().requires_grad_(True)
    loss, _ = reinforce_loss(x, *rest, ent_coef=0.0, vf_coef=0.0, **kw)
    (g,) = torch.autograd.grad(loss, x)
    return g


def test_clipped_surrogate_has_reinforce_gradient_where_the_policy_has_not_moved():
    logits, actions, adv, values, returns, decision = _batch()
    logp_old = torch.log_softmax(logits, -1).gather(1, actions[:, None]).squeeze(1)
    plain = _pg_grad(logits, actions, adv, values, returns, decision=decision)
    clipped = _pg_grad(logits, actions, adv, values, returns, decision=decision, logp_old=logp_old, clip=0.2)
    assert torch.allclose(plain, clipped, atol=1e-6)
    assert plain.abs().sum() > 0


def test_clipped_surrogate_stops_pushing_an_action_past_the_clip_range():
    logits, actions, adv, values, returns, decision = _batch()
    # the first half did far better than expected (positive even after the loss normalises
    # the advantages): the gradient raises their probability
    adv[:16] = 5.0 + adv[:16].abs()
    logp_now = torch.log_softmax(logits, -1).gather(1, actions[:, None]).squeeze(1)
    # the first half already got 1.5x likelier than when flown (ratio 1.5 > 1 + 0.2): no more push there
    logp_old = logp_now.clone()
    logp_old[:16] -= torch.log(torch.tensor(1.5))
    g = _pg_grad(logits, actions, adv, values, returns, decision=decision, logp_old=logp_old, clip=0.2)
    assert g[:16].abs().max() < 1e-7
    assert g[16:].abs().sum(dim=1).min() > 1e-4
    # without the clip every slot is still pushed
    g_plain = _pg_grad(logits, actions, adv, values, returns, decision=decision)
    assert g_plain[:16].abs().sum(dim=1).min() > 1e-4


def test_clip_without_the_flown_log_probabilities_is_an_error():
    logits, actions, adv, values, returns, decision = _batch()
    with pytest.raises(ValueError, match="logp_old"):
        reinforce_loss(logits, actions, adv, values, returns, 0.0, 0.0, decision, clip=0.2)
