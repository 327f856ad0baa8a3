"""Where the gradient goes (replicate/train/grad_groups.py, docs/agent.md §14): hand-computed norms and shares, the
groups' gradients adding up to the one PPO steps on, and an update that is bit for bit the same when measured."""

import math

import pytest
import torch
from test_ppo import filled_buffer, tiny

from replicate.config import PPOConfig
from replicate.train import grad_groups
from replicate.train.ppo import make_optimizer, ppo_update


def test_norms_and_shares_by_hand():
    """ppo = 3·Σv (gradient 3 on each of v's 4 elements: norm 6), aux = 2·Σv + 4·Σl (v: norm 4; l's 9 elements:
    norm 12; together √(16 + 144)), kl = a constant (norm 0). At the visual embedding the shares are 6/10 and
    4/10; at the LSTM aux has it all; the flow embedding gets no gradient: every share 0."""
    v = torch.zeros(4, requires_grad=True)
    lstm = torch.zeros(3, 3, requires_grad=True)
    flow = torch.zeros(2, requires_grad=True)
    named = [("visual_embed.0.weight", v), ("lstm.weight_hh_l0", lstm), ("flow_embed.0.weight", flow)]
    got = grad_groups.measure(named, {"ppo": 3 * v.sum(), "aux": 2 * v.sum() + 4 * lstm.sum(),
                                      "kl": torch.tensor(0.5)})
    assert got["grad_ppo"] == pytest.approx(6.0)
    assert got["grad_aux"] == pytest.approx(math.sqrt(16 + 144))
    assert got["grad_kl"] == 0.0
    assert (got["share_visual_ppo"], got["share_visual_aux"], got["share_visual_kl"]) == pytest.approx((0.6, 0.4, 0))
    assert (got["share_lstm_ppo"], got["share_lstm_aux"]) == pytest.approx((0.0, 1.0))
    assert [got[f"share_flow_{g}"] for g in grad_groups.GROUPS] == [0.0, 0.0, 0.0]
    assert sorted(got) == sorted(grad_groups.keys())


def test_clip_coef_is_the_factor_clip_grad_norm_scales_by():
    assert grad_groups.clip_coef(0.25, 0.5) == 1.0
    assert grad_groups.clip_coef(2.0, 0.5) == pytest.approx(0.25, rel=1e-6)


def test_the_three_groups_add_up_to_the_gradient_ppo_steps_on(monkeypatch):
    """On a real minibatch of the tiny IB + aux agent: the three groups' gradients, each taken alone, sum to the
    gradient of the total loss (its norm is the one the update logs, unclipped, in one process)."""
    policy = tiny()
    buf = filled_buffer(policy, T=3, N=2)
    cfg = PPOConfig(num_envs=2, num_steps=3, ppo_epochs=1, num_minibatches=1, max_grad_norm=1e9)
    sums, real = [], grad_groups.measure

    def spy(named, losses):  # the sum of the groups' gradients, beside what measure returns
        ps = [p for _, p in named]
        total = [torch.zeros_like(p) for p in ps]
        for g in grad_groups.GROUPS:
            if losses[g].requires_grad:
                for t, x in zip(total, torch.autograd.grad(losses[g], ps, retain_graph=True, allow_unused=True)):
                    if x is not None:
                        t += x
        sums.append(total)
        return real(named, losses)

    monkeypatch.setattr(grad_groups, "measure", spy)
    stats = ppo_update(policy, make_optimizer(policy, cfg), buf, cfg, policy.cfg, beta=10.0,
                       generator=torch.Generator().manual_seed(0), measure_grads=True)
    assert len(sums) == 1  # the first minibatch only
    norm_of_sum = math.sqrt(sum(float((g.double() ** 2).sum()) for g in sums[0]))
    assert stats["grad_norm"] == pytest.approx(norm_of_sum, rel=1e-4)
    assert min(stats["grad_ppo"], stats["grad_aux"], stats["grad_kl"]) > 0


def test_a_measured_update_steps_exactly_as_an_unmeasured_one():
    cfg = PPOConfig(num_envs=4, num_steps=4, ppo_epochs=2, num_minibatches=2)
    weights, logs = [], []
    for measure in (False, True):
        policy = tiny()
        buf = filled_buffer(policy)
        logs.append(ppo_update(policy, make_optimizer(policy, cfg), buf, cfg, policy.cfg, 10.0,
                               generator=torch.Generator().manual_seed(0), measure_grads=measure))
        weights.append(policy.state_dict())
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert set(logs[1]) - set(logs[0]) == set(grad_groups.keys())
    assert all(logs[0][k] == logs[1][k] for k in logs[0])
