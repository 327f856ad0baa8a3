"""The IB and auxiliary losses (docs/agent.md §4, §7; App. B of the paper). The PPO loss lives with the trainer.

  information   = reduce_kl( KL(N(mu, sigma) || N(0, 1)) )             weight beta
  gps           = reduce( mean_xy (GPS_pred - gps)^2 )                  weight 1
  compass       = reduce( angdist(compass_pred, compass) )              weight 1
  delta_gps     = reduce( mean_xy (dxy_pred - target)^2 ), t >= 1, mask_t = 1     weight 1
  delta_compass = reduce( angdist(dtheta_pred, c_t - c_{t-1}) ), same steps       weight 1
  egomotion_error = mean |(pointgoal - GPS_pred) - pointgoal_with_gps|            logged only
  gps_zero, compass_zero = the gps / compass loss of predicting the start pose (0), plain means   logged only
  A = sum weight * loss  (use_aux)   |   A = beta * information  (not use_aux)   (docs/agent.md §4 "Total loss")

`out` is Policy.forward's dict; `obs` the (T, N, ...) training observations; `masks` (T, N), 0 on an
episode's first step. `cfg` is an AgentConfig.
"""

from __future__ import annotations

import math

import torch

from replicate.agent.policy import rotate

AUX_WEIGHTS = {"gps": 1.0, "compass": 1.0, "delta_gps": 1.0, "delta_compass": 1.0, "egomotion_error": 0.0,
               "gps_zero": 0.0, "compass_zero": 0.0}  # §4; weight 0 = logged only


def subsampled_mean(x: torch.Tensor, frac: float = 0.2, generator: torch.Generator | None = None) -> torch.Tensor:
    """Mean of int(frac*n) elements of x (flattened) kept uniformly at random without replacement (docs/agent.md §4).

    Guards: an empty x gives 0 (x.sum(), still in the graph: nothing to average, e.g. no valid delta pairs);
    if int(frac*n) = 0 (the authors' code would give NaN) one random element is kept, which stays unbiased.
    frac = 1 (or int(frac*n) = n) is exactly x.mean().
    """
    assert 0.0 < frac <= 1.0, f"subsampled_mean frac must be in (0, 1], got {frac!r}"
    flat = x.reshape(-1)
    n = flat.numel()
    if n == 0:
        return flat.sum()
    k = int(frac * n)
    if k >= n:
        return flat.mean()
    k = max(k, 1)
    device = generator.device if generator is not None else flat.device
    idx = torch.randperm(n, generator=generator, device=device)[:k].to(flat.device)
    return flat[idx].mean()


def angdist(a: torch.Tensor, b: torch.Tensor, clamp: float = 0.99) -> torch.Tensor:
    """arccos(clamp(cos a cos b + sin a sin b, -clamp, clamp)) in radians; floor arccos(clamp) (docs/agent.md §4)."""
    return torch.arccos(torch.clamp(torch.cos(a) * torch.cos(b) + torch.sin(a) * torch.sin(b), -clamp, clamp))


def kl_standard_normal(mu: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
    """Element-wise KL(N(mu, sigma^2) || N(0, 1)) = 1/2 (sigma^2 + mu^2 - 1) - ln sigma
    (docs/agent.md §4 `information`)."""
    return 0.5 * (sigma * sigma + mu * mu - 1.0) - torch.log(sigma)


def delta_gps_target(gps_t: torch.Tensor, gps_prev: torch.Tensor, compass_prev: torch.Tensor,
                     mode: str = "agent_frame") -> torch.Tensor:
    """Delta-xy target (docs/agent.md §4, §11 row 12), M(c) = [[cos c, sin c], [-sin c, cos c]], c = compass_{t-1}.

    "agent_frame": M(-c)·dgps (the agent frame at t-1, kit default) | "opposite_rotation": M(+c)·dgps (the authors'
    code, likely a sign slip, = M(2c)·[f, r]) | "start_frame": dgps (the paper's text).
    """
    d = gps_t - gps_prev
    if mode == "agent_frame":
        return rotate(d, -compass_prev)
    if mode == "opposite_rotation":
        return rotate(d, compass_prev)
    if mode == "start_frame":
        return d
    raise AssertionError(f"delta_target {mode!r}")  # config.AgentConfig checks the value


def beta_at(frames: float, cfg, progress: float | None = None) -> float:
    """beta after `frames` global frames (docs/agent.md §7): constant, or start -> final log-linearly over [s0, s0+D].

    With cfg.beta_unit = "budget", s0 and D are fractions of the run's budget and `progress` (0..1, the trainer's
    max(frames / total_frames, minutes / max_minutes)) takes the place of the frame count."""
    if cfg.beta_schedule == "constant":
        return float(cfg.beta)
    if cfg.beta_unit == "budget":
        assert progress is not None, "agent.beta_unit=budget needs the run's progress (0..1)"
        frames = progress
    s0, d = cfg.beta_decay_start, cfg.beta_decay_steps
    if frames <= s0:
        return float(cfg.beta_start)
    if frames >= s0 + d:
        return float(cfg.beta_final)
    return float(cfg.beta_start * (cfg.beta_final / cfg.beta_start) ** ((frames - s0) / d))  # §7 log-linear


def _reduce(x: torch.Tensor, cfg, generator) -> torch.Tensor:
    """docs/agent.md §11 row 7: subsampled mean (code) or the plain mean of all elements."""
    if cfg.aux_reduction == "mean":
        return x.mean() if x.numel() else x.sum()
    return subsampled_mean(x, cfg.subsample_frac, generator)


def information_loss(mu: torch.Tensor, sigma: torch.Tensor, cfg, generator=None) -> torch.Tensor:
    """docs/agent.md §4 `information`; §11 row 6: "mean" subsampled mean of (T*N)x32 elements | "sum" over dims."""
    kl = kl_standard_normal(mu, sigma)
    if cfg.kl_reduction == "sum":
        return kl.sum(-1).mean()
    return subsampled_mean(kl, cfg.subsample_frac, generator)


def _masks(masks: torch.Tensor, shape) -> torch.Tensor:
    assert masks.numel() == shape[0] * shape[1], f"masks must be {tuple(shape[:2])}, got {tuple(masks.shape)}"
    return masks.reshape(shape[0], shape[1])


def aux_losses(out: dict, obs: dict, masks: torch.Tensor, cfg, generator=None) -> dict:
    """The separate aux terms (docs/agent.md §4 table): gps, compass, delta_gps, delta_compass, egomotion_error; and
    gps_zero, compass_zero (logged only: the losses of a head that always predicts the start pose)."""
    for key in ("gps", "compass", "pointgoal", "pointgoal_with_gps"):
        assert key in obs, f"aux losses need the train-time observation '{key}' (have {sorted(obs)})"
    gps, compass = obs["gps"].float(), obs["compass"].float()
    gps_pred, compass_pred, delta = out["gps_pred"], out["compass_pred"], out["delta_pred"]
    assert gps.shape == gps_pred.shape and compass.shape == compass_pred.shape, \
        f"gps/compass must be {tuple(gps_pred.shape)}/{tuple(compass_pred.shape)}"
    m = _masks(masks, gps.shape)
    valid = m[1:] > 0  # steps 1..T-1 whose previous step is in the same episode
    clamp = cfg.angular_clamp
    terms = {
        "gps": _reduce(((gps_pred - gps) ** 2).mean(-1), cfg, generator),  # §4 gps_loss
        "compass": _reduce(angdist(compass_pred, compass, clamp), cfg, generator),  # §4 compass_loss
    }
    target = delta_gps_target(gps[1:], gps[:-1], compass[:-1], cfg.delta_target)  # §4 delta frames
    terms["delta_gps"] = _reduce(((delta[1:, ..., :2] - target) ** 2).mean(-1)[valid], cfg, generator)
    dtheta = (compass[1:] - compass[:-1])[..., 0]
    terms["delta_compass"] = _reduce(angdist(delta[1:, ..., 2], dtheta, clamp)[valid], cfg, generator)
    err = (obs["pointgoal"].float() - gps_pred) - obs["pointgoal_with_gps"].float()
    terms["egomotion_error"] = torch.linalg.vector_norm(err, dim=-1).mean().detach()  # logged only
    # the chance level of the self-tracking heads: what a head that always predicts the start pose scores
    terms["gps_zero"] = (gps ** 2).mean().detach()
    terms["compass_zero"] = angdist(torch.zeros_like(compass), compass, clamp).mean().detach()
    return terms


def ib_aux_loss(out: dict, obs: dict, masks: torch.Tensor, cfg, beta: float, generator=None):
    """A of docs/agent.md §4 "Total loss": sum weight*loss with use_aux, else beta*information only.

    Returns (A, terms); terms has information, gps, compass, delta_gps, delta_compass, egomotion_error,
    gps_zero, compass_zero (the aux terms detached when use_aux is False, for logging) and beta.
    """
    assert isinstance(beta, (int, float)) and math.isfinite(beta) and beta >= 0, f"beta must be >= 0, got {beta!r}"
    info = information_loss(out["mu"], out["sigma"], cfg, generator)
    aux = aux_losses(out, obs, masks, cfg, generator)
    total = beta * info
    if cfg.use_aux:
        total = total + cfg.aux_scale * sum(AUX_WEIGHTS[k] * v for k, v in aux.items() if AUX_WEIGHTS[k])
    else:
        aux = {k: v.detach() for k, v in aux.items()}
    return total, {"information": info, **aux, "beta": float(beta)}
