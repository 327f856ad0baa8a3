"""PPO (Schulman et al. 2017) as in habitat-baselines `ppo.py`, plus the paper's IB and auxiliary losses.

Total loss per minibatch (docs/agent.md §4 "Total loss"):
  L = value_coef * value_loss + action_loss - entropy_coef * entropy + A
  action_loss = -mean(min(ratio * Â, clamp(ratio, 1 - clip, 1 + clip) * Â))          clipped surrogate, clip 0.2
  value_loss  = 0.5 * mean(max((V - R)^2, (V_clipped - R)^2)),
                V_clipped = V_old + clamp(V - V_old, -clip, clip)                       value_coef 0.5 -> weight 0.25
  A           = replicate.agent.losses.ib_aux_loss (beta * information + gps + compass + delta terms)
Adam lr 2.5e-4, eps 1e-5 over the trainable parameters only; grad-norm clip 0.5 (docs/agent.md §5).

DD-PPO (Wijmans et al. 2020) all-reduces gradients between backward and the optimizer step: `grad_hook`.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.distributions import Categorical

from replicate.agent.losses import ib_aux_loss
from replicate.config import PPOConfig
from replicate.errors import KitError
from replicate.train import grad_groups


def lr_at(cfg: PPOConfig, progress: float) -> float:
    """The learning rate for the next update; progress in [0, 1] is the used share of the run's budget."""
    if cfg.lr_decay == "linear":  # habitat-baselines use_linear_lr_decay: lr * (1 - progress)
        return cfg.lr * max(0.0, 1.0 - progress)
    return cfg.lr


def make_optimizer(policy: nn.Module, cfg: PPOConfig) -> torch.optim.Adam:
    """Adam over policy.trainable_parameters() only: the frozen backbone is never stepped (docs/agent.md §5 row 1).
    foreach: one op per step for all parameters instead of a loop over them, the same numbers bit for bit."""
    return torch.optim.Adam(policy.trainable_parameters(), lr=cfg.lr, eps=cfg.eps, foreach=True)


def ppo_losses(new_logp: torch.Tensor, old_logp: torch.Tensor, adv: torch.Tensor, values: torch.Tensor,
               old_values: torch.Tensor, returns: torch.Tensor, cfg: PPOConfig) -> dict[str, torch.Tensor]:
    """The PPO terms on same-shaped tensors: action_loss, value_loss (before value_coef), clip_fraction, approx_kl."""
    logratio = new_logp - old_logp
    ratio = torch.exp(logratio)  # pi_new(a|s) / pi_old(a|s)
    surr1 = ratio * adv
    surr2 = torch.clamp(ratio, 1.0 - cfg.clip, 1.0 + cfg.clip) * adv  # PPO clip (Schulman et al. 2017), eps 0.2
    action_loss = -torch.min(surr1, surr2).mean()
    if cfg.use_clipped_value_loss:  # habitat-baselines ppo.py: value clipped with the same 0.2
        v_clipped = old_values + torch.clamp(values - old_values, -cfg.clip, cfg.clip)
        value_loss = 0.5 * torch.max((values - returns) ** 2, (v_clipped - returns) ** 2).mean()
    else:
        value_loss = 0.5 * ((values - returns) ** 2).mean()
    with torch.no_grad():
        clip_fraction = ((ratio - 1.0).abs() > cfg.clip).float().mean()
        approx_kl = ((ratio - 1.0) - logratio).mean()  # k3 estimator of KL(old || new) (Schulman 2020; CleanRL)
    return {"action_loss": action_loss, "value_loss": value_loss, "clip_fraction": clip_fraction,
            "approx_kl": approx_kl}


def _check_finite(name: str, x, epoch: int, batch: int):
    v = float(x.detach()) if isinstance(x, torch.Tensor) else float(x)
    if not math.isfinite(v):
        raise KitError(f"PPO loss term '{name}' is {v} (epoch {epoch}, minibatch {batch}): check rewards, "
                       "observations and the learning rate")


def ppo_update(policy: nn.Module, optimizer: torch.optim.Optimizer, buffer, cfg: PPOConfig, agent_cfg, beta: float,
               steps: int | None = None, generator: torch.Generator | None = None, grad_hook=None,
               measure_grads: bool = False) -> dict[str, float]:
    """cfg.ppo_epochs passes over buffer.minibatches(cfg.num_minibatches); returns the mean of each logged term.

    `buffer` must hold returns/advantages (RolloutBuffer.compute_returns). `value_loss` is logged before
    value_coef (habitat-baselines convention); `total` is the full loss that was minimized; `clip_coef` the factor
    the grad-norm clip scaled the step by. measure_grads: also the loss groups' gradients on the update's first
    minibatch, before the all-reduce and the clip (grad_groups.py; the update itself is unchanged).
    """
    params = list(policy.trainable_parameters())
    measured: dict[str, float] = {}
    adv_mean = adv_std = None
    if cfg.normalize_advantages:  # habitat-baselines: over the whole rollout, once per update
        n = buffer.num_steps if steps is None else steps
        a = buffer.advantages[:n]
        adv_mean, adv_std = a.mean(), a.std()
    sums: dict[str, float] = {}
    count = 0
    policy.train()
    for epoch in range(cfg.ppo_epochs):
        for b, mb in enumerate(buffer.minibatches(cfg.num_minibatches, steps, generator)):
            out = policy(mb["obs"], mb["prev_actions"], mb["masks"], mb["state0"], generator)
            dist = Categorical(logits=out["logits"])
            new_logp = dist.log_prob(mb["actions"])
            entropy = dist.entropy().mean()
            adv = mb["advantages"]
            if adv_mean is not None:
                adv = (adv - adv_mean) / (adv_std + 1e-5)
            terms = ppo_losses(new_logp, mb["log_probs"], adv, out["value"], mb["values"], mb["returns"], cfg)
            aux, aux_terms = ib_aux_loss(out, mb["obs"], mb["masks"], agent_cfg, beta, generator)
            # docs/agent.md §4 "Total loss": value_coef * 0.5 * max(...) + clip loss - 0.01 * entropy + A
            rl = cfg.value_coef * terms["value_loss"] + terms["action_loss"] - cfg.entropy_coef * entropy
            total = rl + aux

            logged = {"value_loss": terms["value_loss"], "action_loss": terms["action_loss"], "entropy": entropy,
                      **{k: v for k, v in aux_terms.items() if k != "beta"}, "total": total}
            for name, x in logged.items():
                _check_finite(name, x, epoch, b)

            if measure_grads and not measured:  # docs/agent.md §14: the three groups of grad_groups.py
                trainable = {id(q) for q in params}
                measured = grad_groups.measure(
                    [(n, q) for n, q in policy.named_parameters() if id(q) in trainable],
                    {"ppo": rl, "aux": aux - beta * aux_terms["information"],
                     "kl": beta * aux_terms["information"]})
            optimizer.zero_grad(set_to_none=True)
            total.backward()
            if grad_hook is not None:
                grad_hook()  # DD-PPO: all-reduce the gradients across workers
            grad_norm = nn.utils.clip_grad_norm_(params, cfg.max_grad_norm)  # docs/agent.md §5 max grad norm 0.5
            _check_finite("grad_norm", grad_norm, epoch, b)
            optimizer.step()

            row = {k: float(v.detach()) for k, v in logged.items()}
            row.update(grad_norm=float(grad_norm), clip_coef=grad_groups.clip_coef(float(grad_norm), cfg.max_grad_norm),
                       clip_fraction=float(terms["clip_fraction"]),
                       approx_kl=float(terms["approx_kl"]), beta=float(aux_terms["beta"]))
            for k, v in row.items():
                sums[k] = sums.get(k, 0.0) + v
            count += 1
    return {**{k: v / count for k, v in sums.items()}, **measured}
