"""Where the gradient goes: the gradient of each loss group before clipping, and each group's share of the
gradient that reaches the visual embedding, the flow embedding and the LSTM (docs/agent.md §14).

The total loss of docs/agent.md §4 splits into three groups whose gradients add up to the one PPO steps on:
  ppo  value_coef * value_loss + action_loss - entropy_coef * entropy     (the RL objective)
  aux  the self-tracking terms, sum w_k * L_k (gps, compass, delta_gps, delta_compass)
  kl   beta * information                                                 (the IB, paper Eq. 2)
`measure` takes each group's gradient by itself with torch.autograd.grad on the minibatch's graph (kept for the
update's own backward, which then runs unchanged: the training is bit for bit the same with or without it). It
costs about one backward pass per group, so the trainer measures every train.grad_log_every updates.

Logged per measured update (log.jsonl, TensorBoard grads/):
  grad_ppo, grad_aux, grad_kl         L2 norm of the group's gradient over the trainable parameters
  share_<module>_<group>              the group's norm restricted to <module> (visual, flow, lstm) over the sum of
                                      the three groups' norms there: 0..1, the three shares of a module sum to 1
The clip factor of every update, min(1, max_grad_norm / norm) of the total norm, is `clip_coef` (ppo.py).
"""

from __future__ import annotations

import torch

GROUPS = ("ppo", "aux", "kl")
MODULES = {"visual": "visual_embed.", "flow": "flow_embed.", "lstm": "lstm."}  # log name -> parameter prefix


def keys() -> list[str]:
    """Every key `measure` returns, in a fixed order (the same on every DD-PPO worker)."""
    return [f"grad_{g}" for g in GROUPS] + [f"share_{m}_{g}" for m in MODULES for g in GROUPS]


def measure(named_params: list[tuple[str, torch.nn.Parameter]], losses: dict[str, torch.Tensor]) -> dict[str, float]:
    """Per-group gradient norms and module shares (module docstring) of `losses` (GROUPS -> scalar tensor) with
    respect to `named_params`; the graph is retained for the caller's backward. A group that does not depend on the
    parameters (No Both's detached aux terms, its constant KL) has norm 0."""
    names = [n for n, _ in named_params]
    params = [p for _, p in named_params]
    norms, at = {}, {m: {} for m in MODULES}
    for g in GROUPS:
        loss = losses[g]
        grads = (torch.autograd.grad(loss, params, retain_graph=True, allow_unused=True)
                 if loss.requires_grad else [None] * len(params))
        sq = [float(x.double().pow(2).sum()) if x is not None else 0.0 for x in grads]
        norms[g] = sum(sq) ** 0.5
        for m, prefix in MODULES.items():
            at[m][g] = sum(s for n, s in zip(names, sq) if n.startswith(prefix)) ** 0.5
    out = {f"grad_{g}": norms[g] for g in GROUPS}
    for m in MODULES:
        total = sum(at[m].values())
        out.update({f"share_{m}_{g}": (at[m][g] / total if total > 0 else 0.0) for g in GROUPS})
    return out


def clip_coef(norm: float, max_norm: float) -> float:
    """The factor clip_grad_norm_ scales the gradient by (docs/agent.md §5, max grad norm): 1 when not clipped."""
    return min(1.0, max_norm / (norm + 1e-6))
