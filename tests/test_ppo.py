"""Rollout buffer and PPO update against hand-computed and independently coded expectations (docs/agent.md §4, §5)."""

import math

import pytest
import torch

from replicate.agent.policy import Policy
from replicate.config import AgentConfig, PPOConfig
from replicate.errors import KitError
from replicate.train.ppo import make_optimizer, ppo_losses, ppo_update
from replicate.train.rollouts import RolloutBuffer

torch.set_num_threads(1)

H = W = 32
TINY = dict(backbone_planes=8, compression_channels="8", visual_dim=32, flow_hidden=16, flow_dim=16, hidden=32,
            aux_hidden=16, goal_embed_dim=8, ib_hidden=16, latent_dim=8, combine_dim=8, trunk_dim=16)
OBS_SHAPES = {"depth": (H, W, 1), "pointgoal": (2,), "gps": (2,), "compass": (1,), "pointgoal_with_gps": (2,)}


def tiny(encoder="scratch", seed=0) -> Policy:
    torch.manual_seed(seed)
    return Policy(AgentConfig(**TINY, encoder=encoder), H, W)


def random_obs(N, g) -> dict:
    obs = {"depth": torch.rand(N, H, W, 1, generator=g), "pointgoal": torch.randn(N, 2, generator=g) * 3,
           "gps": torch.randn(N, 2, generator=g), "compass": torch.rand(N, 1, generator=g) * 6 - 3}
    obs["pointgoal_with_gps"] = obs["pointgoal"] - obs["gps"]
    return obs


def filled_buffer(policy, T=4, N=4, seed=0, nan_reward=False) -> RolloutBuffer:
    """A rollout of the policy on random observations, with one episode boundary per env, GAE computed."""
    g = torch.Generator().manual_seed(seed)
    buf = RolloutBuffer(T, N, OBS_SHAPES, policy.initial_state(N))
    buf.set_first(random_obs(N, g), policy.initial_state(N))
    state = buf.state0
    for t in range(T):
        out = policy.act({k: v[t] for k, v in buf.obs.items()}, buf.prev_actions[t], buf.masks[t], state,
                         generator=g)
        state = out["state"]
        dones = torch.arange(N) == (t % N)
        rewards = torch.randn(N, generator=g)
        if nan_reward and t == 1:
            rewards[0] = float("nan")
        buf.insert(t, out["actions"], out["log_probs"], out["values"], rewards, dones, random_obs(N, g))
    nxt = policy.act({k: v[T] for k, v in buf.obs.items()}, buf.prev_actions[T], buf.masks[T], state, generator=g)
    buf.compute_returns(nxt["values"], 0.99, 0.95)
    return buf


def simple_buffer(T, N, state=None) -> RolloutBuffer:
    template = state if state is not None else {"h": torch.zeros(2, N, 3), "c": torch.zeros(2, N, 3),
                                                "prev_visual": torch.zeros(N, 2, 1, 1)}
    return RolloutBuffer(T, N, {"x": (1,)}, template)


# ---------------------------------------------------------------------------------------------- GAE
def test_gae_hand_example_with_boundary():
    # 3 steps, 1 env, gamma 0.9, lambda 0.5; the episode ends at step 1 (done_1 = 1 -> masks[2] = 0).
    # V = [0.5, 1.0, 1.5], bootstrap V_3 = 2.0, r = [1, 2, 3]
    # t=2: delta = 3 + 0.9*2.0*1 - 1.5 = 3.3                    A_2 = 3.3
    # t=1: delta = 2 + 0.9*1.5*0 - 1.0 = 1.0                    A_1 = 1.0 + 0.45*0*3.3 = 1.0
    # t=0: delta = 1 + 0.9*1.0*1 - 0.5 = 1.4                    A_0 = 1.4 + 0.45*1*1.0 = 1.85
    # R = A + V = [2.35, 2.0, 4.8]
    buf = simple_buffer(3, 1)
    buf.set_first({"x": torch.zeros(1, 1)})
    for t, (v, r, d) in enumerate([(0.5, 1.0, 0), (1.0, 2.0, 1), (1.5, 3.0, 0)]):
        buf.insert(t, torch.tensor([0]), torch.tensor([0.0]), torch.tensor([v]), torch.tensor([r]),
                   torch.tensor([bool(d)]), {"x": torch.zeros(1, 1)})
    assert buf.masks[:, 0].tolist() == [0.0, 1.0, 0.0, 1.0]
    buf.compute_returns(torch.tensor([2.0]), gamma=0.9, lam=0.5)
    assert torch.allclose(buf.advantages[:, 0], torch.tensor([1.85, 1.0, 3.3]), atol=1e-6)
    assert torch.allclose(buf.returns[:, 0], torch.tensor([2.35, 2.0, 4.8]), atol=1e-6)
    assert buf.values[3, 0].item() == 2.0  # the bootstrap is stored at index T


def reference_gae(rewards, values, masks, next_value, gamma, lam):
    """Forward double loop: A_t = sum_l (gamma*lam)^l delta_{t+l}, cut at the first episode end after t."""
    S, N = rewards.shape
    v = torch.cat([values[:S], next_value[None]], 0)
    adv = torch.zeros(S, N, dtype=torch.float64)
    for n in range(N):
        for t in range(S):
            total, coef = 0.0, 1.0
            for k in range(t, S):
                m = masks[k + 1, n].item()
                delta = rewards[k, n].item() + gamma * v[k + 1, n].item() * m - v[k, n].item()
                total += coef * delta
                coef *= gamma * lam * m
                if m == 0:
                    break
            adv[t, n] = total
    return adv


@pytest.mark.parametrize("steps", [None, 5])
def test_gae_matches_double_loop(steps):
    T, N, gamma, lam = 8, 3, 0.97, 0.9
    g = torch.Generator().manual_seed(4)
    buf = simple_buffer(T, N)
    buf.set_first({"x": torch.zeros(N, 1)})
    for t in range(T):
        buf.insert(t, torch.zeros(N, dtype=torch.long), torch.zeros(N), torch.randn(N, generator=g),
                   torch.randn(N, generator=g), torch.rand(N, generator=g) < 0.3, {"x": torch.zeros(N, 1)})
    S = T if steps is None else steps
    if steps is not None:
        buf.rewards[S:] = float("nan")  # beyond `steps` nothing may be read
        buf.values[S + 1:] = float("nan")
    next_value = torch.randn(N, generator=g)
    values_before = buf.values[:S].clone()
    buf.compute_returns(next_value, gamma, lam, steps=steps)
    ref = reference_gae(buf.rewards[:S].double(), values_before.double(), buf.masks[:S + 1].double(),
                        next_value.double(), gamma, lam)
    assert torch.allclose(buf.advantages[:S].double(), ref, atol=1e-5)
    assert torch.allclose(buf.returns[:S], buf.advantages[:S] + values_before, atol=1e-6)
    assert torch.equal(buf.values[S], next_value)
    assert torch.isfinite(buf.advantages[:S]).all()


# ---------------------------------------------------------------------------------------------- bookkeeping
def test_insert_and_after_update_bookkeeping():
    T, N = 3, 2
    buf = simple_buffer(T, N)
    buf.set_first({"x": torch.tensor([[10.0], [20.0]])})
    assert buf.masks[0].tolist() == [0.0, 0.0] and buf.prev_actions[0].tolist() == [0, 0]
    acts = [[1, 2], [3, 0], [2, 2]]
    dones = [[False, True], [True, False], [False, False]]
    for t in range(T):
        buf.insert(t, torch.tensor(acts[t]), torch.full((N,), -1.0 - t), torch.full((N,), 0.1 * t),
                   torch.full((N,), float(t)), torch.tensor(dones[t]), {"x": torch.tensor([[11.0 + t], [21.0 + t]])})
    assert buf.masks.tolist() == [[0, 0], [1, 0], [0, 1], [1, 1]]  # masks[t+1] = 1 - done_t
    assert buf.prev_actions.tolist() == [[0, 0], [1, 2], [3, 0], [2, 2]]  # prev_actions[t+1] = a_t
    assert buf.actions.tolist() == acts
    assert buf.obs["x"][:, :, 0].tolist() == [[10, 20], [11, 21], [12, 22], [13, 23]]
    assert buf.log_probs[:, 0].tolist() == [-1.0, -2.0, -3.0] and buf.rewards[:, 1].tolist() == [0.0, 1.0, 2.0]

    last = {"h": torch.ones(2, N, 3, requires_grad=True), "c": torch.full((2, N, 3), 2.0),
            "prev_visual": torch.full((N, 2, 1, 1), 3.0)}
    buf.after_update(last)
    assert buf.obs["x"][0, :, 0].tolist() == [13, 23]
    assert buf.prev_actions[0].tolist() == [2, 2] and buf.masks[0].tolist() == [1, 1]
    assert not buf.state0["h"].requires_grad and torch.equal(buf.state0["c"], last["c"])
    last["c"].add_(1.0)
    assert buf.state0["c"].max().item() == 2.0  # a copy, not a view

    # a preempted worker (steps = 2) continues from index 2
    buf.after_update(last, steps=2)
    assert buf.obs["x"][0, :, 0].tolist() == [12, 22]
    assert buf.prev_actions[0].tolist() == [3, 0] and buf.masks[0].tolist() == [0, 1]

    with pytest.raises(AssertionError):  # caller errors inside the trainer are asserts
        buf.insert(T, torch.zeros(N), torch.zeros(N), torch.zeros(N), torch.zeros(N), torch.zeros(N),
                   {"x": torch.zeros(N, 1)})
    with pytest.raises(AssertionError, match="lack"):
        buf.insert(0, torch.zeros(N), torch.zeros(N), torch.zeros(N), torch.zeros(N), torch.zeros(N), {})


# ---------------------------------------------------------------------------------------------- minibatches
def test_minibatches_split_by_env():
    T, N, L, Hd = 5, 6, 2, 3
    env = torch.arange(N, dtype=torch.float32)
    state = {"h": env.view(1, N, 1).expand(L, N, Hd).clone(), "c": -env.view(1, N, 1).expand(L, N, Hd).clone(),
             "prev_visual": env.view(N, 1, 1, 1).expand(N, 2, 1, 1).clone()}
    buf = simple_buffer(T, N, state)
    buf.set_first({"x": (100 * env).view(N, 1)}, state)
    for t in range(T):
        buf.insert(t, torch.arange(N) % 4, 1000 * env + t, 10 * env + t, env - t, torch.zeros(N, dtype=torch.bool),
                   {"x": (100 * env + t + 1).view(N, 1)})
    buf.compute_returns(torch.zeros(N), 0.99, 0.95)
    orders = set()
    for seed in range(4):
        for steps in (None, 3):
            S = T if steps is None else steps
            seen = []
            for mb in buf.minibatches(3, steps=steps, generator=torch.Generator().manual_seed(seed)):
                ids = mb["obs"]["x"][0, :, 0].div(100).long()
                seen += ids.tolist()
                assert mb["obs"]["x"].shape == (S, 2, 1)
                ts = torch.arange(S, dtype=torch.float32)[:, None]
                assert torch.equal(mb["obs"]["x"][..., 0], 100 * ids[None].float() + ts)  # time order kept
                assert torch.equal(mb["log_probs"], 1000 * ids[None].float() + ts)
                assert torch.equal(mb["values"], 10 * ids[None].float() + ts)
                for key in ("prev_actions", "masks", "actions", "returns", "advantages"):
                    assert mb[key].shape == (S, 2)
                    assert torch.equal(mb[key], getattr(buf, key)[:S, ids])
                assert torch.equal(mb["state0"]["h"], state["h"][:, ids])
                assert torch.equal(mb["state0"]["c"], state["c"][:, ids])
                assert torch.equal(mb["state0"]["prev_visual"], state["prev_visual"][ids])
            assert sorted(seen) == list(range(N))  # every env exactly once per call
            orders.add(tuple(seen))
    assert len(orders) > 1  # the env order is shuffled


def test_minibatches_need_divisible_envs():
    buf = simple_buffer(2, 6)
    with pytest.raises(AssertionError, match="divisible"):
        next(buf.minibatches(4))
    with pytest.raises(KitError, match="divisible"):  # the user-facing check: at config loading
        PPOConfig(num_envs=6, num_minibatches=4)


# ---------------------------------------------------------------------------------------------- PPO losses
def test_ppo_losses_hand_computed():
    cfg = PPOConfig()  # clip 0.2
    ratios = torch.tensor([0.5, 1.0, 1.5, 1.1])
    adv = torch.tensor([1.0, -1.0, 1.0, -2.0])
    old = torch.tensor([-1.0, -2.0, -0.5, -1.5])
    # surr1 = r*A = [0.5, -1, 1.5, -2.2]; clamp(r, 0.8, 1.2)*A = [0.8, -1, 1.2, -2.2]
    # min = [0.5, -1, 1.2, -2.2], mean = -0.375 -> action_loss = 0.375
    # clip fraction: |r - 1| > 0.2 for 0.5 and 1.5 -> 0.5
    # approx_kl = mean((r-1) - ln r) = (0.193147 + 0 + 0.094535 + 0.004690) / 4 = 0.073093
    # values V = [1, 0, 2], V_old = [0.5, 0, 1], R = [0, 1, 3]
    # (V-R)^2 = [1, 1, 1]; V_clipped = [0.7, 0, 1.2], (V_c-R)^2 = [0.49, 1, 3.24]
    # value_loss = 0.5 * mean(max) = 0.5 * (1 + 1 + 3.24) / 3 = 0.873333; unclipped 0.5 * 1 = 0.5
    V, V_old, R = torch.tensor([1.0, 0.0, 2.0]), torch.tensor([0.5, 0.0, 1.0]), torch.tensor([0.0, 1.0, 3.0])
    out = ppo_losses(old + torch.log(ratios), old, adv, V, V_old, R, cfg)
    assert out["action_loss"].item() == pytest.approx(0.375, abs=1e-6)
    assert out["clip_fraction"].item() == pytest.approx(0.5)
    assert out["approx_kl"].item() == pytest.approx(0.073093, abs=1e-5)
    assert out["value_loss"].item() == pytest.approx(0.873333, abs=1e-5)
    plain = ppo_losses(old, old, adv, V, V_old, R, PPOConfig(use_clipped_value_loss=False))
    assert plain["value_loss"].item() == pytest.approx(0.5, abs=1e-6)
    assert plain["action_loss"].item() == pytest.approx(-adv.mean().item(), abs=1e-6)  # ratio 1: -mean(A)



def test_ppo_losses_lower_clip_side_hand_computed():
    """The lower side of both clamps (docs/agent.md §4 "Total loss"; PPO clip 0.2)."""
    cfg = PPOConfig()  # clip 0.2
    ratios = torch.tensor([0.5, 0.7, 0.5, 0.9])
    adv = torch.tensor([-1.0, -3.0, 2.0, -1.0])
    old = torch.tensor([-1.0, -0.5, -2.0, -1.5])
    new_logp = (old + torch.log(ratios)).requires_grad_()
    # surr1 = r*A = [-0.5, -2.1, 1.0, -0.9]; clamp(r, 0.8, 1.2) = [0.8, 0.8, 0.8, 0.9]
    # -> surr2 = [-0.8, -2.4, 1.6, -0.9]
    # min = [-0.8 (clipped, A < 0, r < 0.8), -2.4 (clipped), 1.0 (unclipped: A > 0, r < 0.8), -0.9 (inside)]
    # mean = -3.1 / 4 = -0.775 -> action_loss = 0.775
    # (without the lower bound: min = [-0.5, -2.1, 1.0, -0.9] -> 0.625)
    # clip fraction: |r - 1| > 0.2 for 0.5, 0.7, 0.5 -> 0.75
    # approx_kl = mean((r-1) - ln r) = (0.193147 + 0.056675 + 0.193147 + 0.005361) / 4 = 0.112082
    # values: V = [0.5, -1.0], V_old = [1.0, 0.0], R = [0.0, 0.5]; V - V_old = [-0.5, -1.0] both below -0.2
    # V_clipped = V_old + clamp(V - V_old, -0.2, 0.2) = [0.8, -0.2]
    # (V-R)^2 = [0.25, 2.25]; (V_c-R)^2 = [0.64, 0.49]; max = [0.64 (clipped), 2.25 (unclipped)]
    # value_loss = 0.5 * (0.64 + 2.25) / 2 = 0.7225   (without the lower bound: 0.5 * (0.25 + 2.25) / 2 = 0.625)
    V = torch.tensor([0.5, -1.0], requires_grad=True)
    V_old, R = torch.tensor([1.0, 0.0]), torch.tensor([0.0, 0.5])
    out = ppo_losses(new_logp, old, adv, V, V_old, R, cfg)
    assert out["action_loss"].item() == pytest.approx(0.775, abs=1e-6)
    assert out["clip_fraction"].item() == pytest.approx(0.75)
    assert out["approx_kl"].item() == pytest.approx(0.112082, abs=1e-5)
    assert out["value_loss"].item() == pytest.approx(0.7225, abs=1e-6)
    # gradients: a clipped element's term is constant in new_logp (and in V); an unclipped one's
    # d/dlogp of -(r*A)/4 is -r*A/4: element 3 -> -(0.5*2)/4 = -0.25, element 4 -> -(0.9*-1)/4 = 0.225
    # value: only element 2 (unclipped) moves: d/dV of 0.5*(V-R)^2/2 = (V - R)/2 = (-1 - 0.5)/2 = -0.75
    (out["action_loss"] + out["value_loss"]).backward()
    assert torch.allclose(new_logp.grad, torch.tensor([0.0, 0.0, -0.25, 0.225]), atol=1e-6)
    assert torch.allclose(V.grad, torch.tensor([0.0, -0.75]), atol=1e-6)

def test_config_defaults():
    c = PPOConfig()
    assert (c.lr, c.eps, c.gamma, c.gae_lambda, c.clip, c.ppo_epochs, c.num_minibatches) == \
        (2.5e-4, 1e-5, 0.99, 0.95, 0.2, 4, 2)
    assert (c.value_coef, c.entropy_coef, c.max_grad_norm, c.num_steps, c.num_envs) == (0.5, 0.01, 0.5, 96, 6)
    assert c.use_clipped_value_loss and not c.normalize_advantages


# ---------------------------------------------------------------------------------------------- PPO update
def _action_prob(policy, buf, action, seed=7):
    with torch.no_grad():
        out = policy({k: v[:-1] for k, v in buf.obs.items()}, buf.prev_actions[:-1], buf.masks[:-1], buf.state0,
                     torch.Generator().manual_seed(seed))
    return torch.softmax(out["logits"], -1)[..., action].mean().item()


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_update_moves_probability_with_advantage(sign):
    policy = tiny()
    buf = filled_buffer(policy)
    action = 1
    # A = +1 where action 1 was taken, -1 elsewhere (sign = +1: action 1 favoured; -1: disfavoured)
    buf.advantages.copy_(sign * torch.where(buf.actions == action, 1.0, -1.0))
    before = _action_prob(policy, buf, action)
    cfg = PPOConfig(num_envs=4, num_steps=4, ppo_epochs=4, lr=5e-3)
    stats = ppo_update(policy, make_optimizer(policy, cfg), buf, cfg, policy.cfg, beta=0.01,
                       generator=torch.Generator().manual_seed(1))
    after = _action_prob(policy, buf, action)
    assert sign * (after - before) > 0.01  # about 0.025 with these seeds
    expected = {"value_loss", "action_loss", "entropy", "total", "grad_norm", "clip_fraction", "approx_kl",
                "information", "gps", "compass", "delta_gps", "delta_compass", "egomotion_error", "beta",
                "gps_zero", "compass_zero", "clip_coef"}
    assert set(stats) == expected
    assert all(isinstance(v, float) and math.isfinite(v) for v in stats.values())
    assert stats["beta"] == 0.01 and 0 < stats["entropy"] <= math.log(4) + 1e-6
    # docs/agent.md §4 "Total loss" (linear, so it holds for the means too): 0.5 * value_loss + action_loss
    # - 0.01 * entropy + A, with A = beta * information + gps + compass + delta_gps + delta_compass (use_aux)
    A = 0.01 * stats["information"] + stats["gps"] + stats["compass"] + stats["delta_gps"] + stats["delta_compass"]
    total = 0.5 * stats["value_loss"] + stats["action_loss"] - 0.01 * stats["entropy"] + A
    assert stats["total"] == pytest.approx(total, rel=1e-5, abs=1e-6)


def test_frozen_backbone_unchanged_trainable_changed():
    policy = tiny(encoder="pretrained")
    buf = filled_buffer(policy)
    cfg = PPOConfig(num_envs=4, num_steps=4, ppo_epochs=1)
    opt = make_optimizer(policy, cfg)
    opt_ids = {id(p) for group in opt.param_groups for p in group["params"]}
    backbone = dict(policy.encoder.backbone.named_parameters())
    assert not opt_ids & {id(p) for p in backbone.values()}
    assert opt_ids == {id(p) for p in policy.trainable_parameters()}
    assert opt.defaults["lr"] == 2.5e-4 and opt.defaults["eps"] == 1e-5
    frozen_before = {k: v.detach().clone() for k, v in backbone.items()}
    train_before = {k: v.detach().clone() for k, v in policy.named_parameters()
                    if not k.startswith("encoder.backbone.")}
    ppo_update(policy, opt, buf, cfg, policy.cfg, beta=10.0, generator=torch.Generator().manual_seed(0))
    for k, v in policy.encoder.backbone.named_parameters():
        assert torch.equal(v, frozen_before[k]), k
    params = dict(policy.named_parameters())
    for k in ("actor.weight", "critic.weight", "lstm.weight_hh_l0", "encoder.compression.block2.conv1.weight",
              "gps_head.0.weight", "ib.1.weight"):
        assert not torch.equal(params[k], train_before[k]), k


def test_nan_reward_raises_naming_the_loss():
    policy = tiny()
    buf = filled_buffer(policy, nan_reward=True)
    cfg = PPOConfig(num_envs=4, num_steps=4, ppo_epochs=1)
    before = {k: v.detach().clone() for k, v in policy.named_parameters()}
    with pytest.raises(KitError, match=r"loss term '(action_loss|value_loss|total)'"):
        ppo_update(policy, make_optimizer(policy, cfg), buf, cfg, policy.cfg, beta=10.0)
    for k, v in policy.named_parameters():  # raised before any step
        assert torch.equal(v, before[k]), k


def test_grad_hook_called_once_per_minibatch():
    policy = tiny()
    buf = filled_buffer(policy, T=3, N=4)
    cfg = PPOConfig(num_envs=4, num_steps=3, ppo_epochs=2, num_minibatches=2)
    calls = []

    def hook():
        # gradients exist (after backward) and have not been clipped yet: the DD-PPO all-reduce point
        calls.append(sum(p.grad is not None for p in policy.trainable_parameters()))

    ppo_update(policy, make_optimizer(policy, cfg), buf, cfg, policy.cfg, beta=1.0, grad_hook=hook,
               generator=torch.Generator().manual_seed(0))
    assert len(calls) == cfg.ppo_epochs * cfg.num_minibatches == 4
    assert all(c > 0 for c in calls)


def _global_norm(grads) -> float:
    return math.sqrt(sum(float((g.double() ** 2).sum()) for g in grads))


def test_grad_norm_is_clipped_to_half_before_the_step():
    """docs/agent.md §5: max grad norm 0.5. The gradients the optimizer steps with are the backward's gradients
    scaled by 0.5 / (norm + 1e-6) (torch clip_grad_norm_), whose norm is 0.5; `grad_norm` logs the norm before."""
    policy = tiny()
    buf = filled_buffer(policy, T=3, N=2)
    buf.advantages.mul_(50.0)  # large advantages: the unclipped norm is well above 0.5
    cfg = PPOConfig(num_envs=2, num_steps=3, ppo_epochs=2, num_minibatches=2)
    params = policy.trainable_parameters()
    before, after = [], []

    def grad_hook():  # called between backward and the clip (the DD-PPO all-reduce point)
        before.append([p.grad.detach().clone() if p.grad is not None else torch.zeros_like(p) for p in params])

    opt = make_optimizer(policy, cfg)
    opt.register_step_pre_hook(lambda o, args, kwargs: after.append(
        [p.grad.detach().clone() if p.grad is not None else torch.zeros_like(p) for p in params]))
    stats = ppo_update(policy, opt, buf, cfg, policy.cfg, beta=1.0, grad_hook=grad_hook,
                       generator=torch.Generator().manual_seed(0))
    assert len(before) == len(after) == 4  # 2 epochs x 2 minibatches
    pre = [_global_norm(g) for g in before]
    post = [_global_norm(g) for g in after]
    assert min(pre) > 1.0  # the clip binds on every minibatch
    for n_pre, n_post, g_pre, g_post in zip(pre, post, before, after):
        assert n_post <= 0.5 + 1e-6 and n_post == pytest.approx(0.5, abs=1e-5)
        scale = 0.5 / (n_pre + 1e-6)
        for a, b in zip(g_pre, g_post):  # same direction: every gradient scaled by one factor
            assert torch.allclose(b, a * scale, rtol=1e-4, atol=1e-9)
    assert stats["grad_norm"] == pytest.approx(sum(pre) / len(pre), rel=1e-4)  # the mean pre-clip norm


@pytest.mark.parametrize("normalize", [True, False])
def test_advantage_normalisation_over_the_whole_rollout(monkeypatch, normalize):
    """ppo.normalize_advantages (habitat-baselines): Â = (A - mean) / (std + 1e-5) over the first `steps` rows of
    the whole rollout (all envs), computed once per update, not per minibatch."""
    import replicate.train.ppo as ppo_module

    policy = tiny()
    buf = filled_buffer(policy, T=3, N=2)
    # rows used (steps = 2): A = [[1, 3], [5, 7]] (time x env); row 2 is beyond `steps` and must not be read
    buf.advantages.copy_(torch.tensor([[1.0, 3.0], [5.0, 7.0], [100.0, -100.0]]))
    # mean 4; sample std sqrt((9 + 1 + 1 + 9) / 3) = sqrt(20/3) = 2.581989; + 1e-5 -> 2.581999
    # Â = [-3, -1, 1, 3] / 2.581999 = [-1.161891, -0.387297, 0.387297, 1.161891]
    # per env these are env 0 (A = 1, 5) -> [-1.161891, 0.387297], env 1 (A = 3, 7) -> [-0.387297, 1.161891]
    # (per-minibatch normalisation of env 0 alone would give [-0.707, 0.707]; without the std [-3, 1])
    seen = []
    real = ppo_module.ppo_losses

    def spy(new_logp, old_logp, adv, *rest):
        seen.append(adv.detach().clone())
        return real(new_logp, old_logp, adv, *rest)

    monkeypatch.setattr(ppo_module, "ppo_losses", spy)
    cfg = PPOConfig(num_envs=2, num_steps=3, ppo_epochs=2, num_minibatches=2, normalize_advantages=normalize)
    ppo_update(policy, make_optimizer(policy, cfg), buf, cfg, policy.cfg, beta=1.0, steps=2,
               generator=torch.Generator().manual_seed(0))
    assert len(seen) == 4 and all(a.shape == (2, 1) for a in seen)  # 2 epochs x 2 minibatches of one env
    if normalize:
        expect = [[-1.161891, 0.387297], [-0.387297, 1.161891]]
    else:
        expect = [[1.0, 5.0], [3.0, 7.0]]
    for epoch in (seen[:2], seen[2:]):  # each epoch sees both envs once, whatever the shuffle
        cols = sorted((a[:, 0].tolist() for a in epoch), key=lambda c: c[0])
        assert torch.allclose(torch.tensor(cols), torch.tensor(expect), atol=2e-6), cols


# ---------------------------------------------------------------------------------------------- speed-ups, exact
def test_the_foreach_adam_steps_exactly_as_the_per_parameter_loop():
    """make_optimizer's Adam(foreach=True) (docs/performance.md §3): the same weights bit for bit after updates."""
    cfg = PPOConfig(num_envs=4, num_steps=4, ppo_epochs=2, num_minibatches=2)
    results = []
    for make in (lambda p: make_optimizer(p, cfg),
                 lambda p: torch.optim.Adam(p.trainable_parameters(), lr=cfg.lr, eps=cfg.eps, foreach=False)):
        policy = tiny()
        buf = filled_buffer(policy)
        ppo_update(policy, make(policy), buf, cfg, policy.cfg, 10.0, generator=torch.Generator().manual_seed(0))
        ppo_update(policy, make(policy), buf, cfg, policy.cfg, 10.0, generator=torch.Generator().manual_seed(1))
        results.append(policy.state_dict())
    assert make_optimizer(tiny(), cfg).defaults["foreach"] is True
    assert all(torch.equal(results[0][k], results[1][k]) for k in results[0])


def test_minibatches_leave_out_depth_only_where_the_frozen_map_is_stored():
    """With obs["backbone_features"] in the rollout the policy never reads depth: minibatches skip gathering it,
    and the policy's outputs on them are the same bit for bit as with depth."""
    policy = tiny(encoder="pretrained")
    g = torch.Generator().manual_seed(0)
    shapes = {**OBS_SHAPES, "backbone_features": (64, 1, 1)}
    buf = RolloutBuffer(4, 4, shapes, policy.initial_state(4))
    for v in buf.obs.values():
        v.copy_(torch.rand(v.shape, generator=g))
    mb = next(buf.minibatches(2, generator=torch.Generator().manual_seed(0)))
    assert "depth" not in mb["obs"] and "backbone_features" in mb["obs"]
    perm = torch.randperm(4, generator=torch.Generator().manual_seed(0))[:2]
    full = {k: v[:4, perm] for k, v in buf.obs.items()}  # the same envs, depth included
    assert torch.equal(mb["obs"]["pointgoal"], full["pointgoal"])
    with torch.no_grad():
        a = policy(mb["obs"], mb["prev_actions"], mb["masks"], mb["state0"], torch.Generator().manual_seed(3))
        b = policy(full, mb["prev_actions"], mb["masks"], mb["state0"], torch.Generator().manual_seed(3))
    assert torch.equal(a["logits"], b["logits"]) and torch.equal(a["value"], b["value"])
    no_map = RolloutBuffer(4, 4, OBS_SHAPES, policy.initial_state(4))  # a trained backbone needs the depth
    assert "depth" in next(no_map.minibatches(2))["obs"]
