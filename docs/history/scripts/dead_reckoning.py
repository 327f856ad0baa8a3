"""Can the agent's LSTM and GPS / compass heads learn dead reckoning from its actions? Supervised, no RL, no vision.

Random FORWARD / LEFT / RIGHT sequences with exact noise-free kinematics (0.25 m, 30 deg, no walls) give the GPS
and compass targets; the policy of a config (its LSTM, aux heads and ego-motion head; the visual map held at zero)
is trained on the aux losses of docs/agent.md §4 alone. Episodes of --episode-steps are cut into --chunk-step windows
with the LSTM state carried over without gradient, as PPO's rollouts do (--chunk-steps = --episode-steps: full BPTT).

  python docs/history/scripts/dead_reckoning.py --episode-steps 64 --chunk-steps 64     # full backprop through time
  python docs/history/scripts/dead_reckoning.py --episode-steps 256 --chunk-steps 32    # as a 32-step rollout sees it

Prints, every --every updates, the mean GPS error of the last chunk next to |GPS| (what predicting 0 gives) and
the compass error in radians.
"""

from __future__ import annotations

import argparse
import math
import time

import torch

from replicate.agent.losses import aux_losses
from replicate.agent.policy import Policy
from replicate.config import load_config


def episodes(steps: int, n: int, g: torch.Generator):
    """(gps (T, N, 2), compass (T, N, 1), prev_actions (T, N)): x forward, y right of the start pose."""
    actions = torch.randint(1, 4, (steps, n), generator=g)
    heading, pos = torch.zeros(n), torch.zeros(n, 2)
    gps, compass = [], []
    prev = torch.zeros(steps, n, dtype=torch.long)
    for t in range(steps):
        gps.append(pos.clone())
        compass.append(heading.clone())
        if t + 1 < steps:
            a = actions[t]
            heading = heading + math.radians(30) * ((a == 2).float() - (a == 3).float())
            forward = 0.25 * (a == 1).float()
            pos = pos + torch.stack([forward * torch.cos(heading), -forward * torch.sin(heading)], -1)
            prev[t + 1] = a
    c = torch.stack(compass)[..., None]
    return torch.stack(gps), torch.atan2(torch.sin(c), torch.cos(c)), prev


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", default="paper_configs/mini/semi_idealized/aux_ib.yaml")
    p.add_argument("--set", dest="sets", action="append", default=[], help="config override, e.g. agent.hidden=256")
    p.add_argument("--episode-steps", type=int, default=64)
    p.add_argument("--chunk-steps", type=int, default=64)
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--updates", type=int, default=1500)
    p.add_argument("--every", type=int, default=100)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--goal", action="store_true", help="feed a constant pointgoal of 1-5 m per episode (as in RL)")
    p.add_argument("--noisy-features", action="store_true",
                   help="feed |N(0,1)| backbone maps instead of zeros (vision the heads must learn to ignore)")
    args = p.parse_args()
    if args.episode_steps % args.chunk_steps:
        p.error("--episode-steps must be a multiple of --chunk-steps")
    torch.set_num_threads(args.threads)
    cfg = load_config(args.config, ["agent.encoder=pretrained", *args.sets])  # frozen: the visual map is an input
    torch.manual_seed(0)
    policy = Policy(cfg.agent, cfg.sim.height, cfg.sim.width)
    params = [q for name, q in policy.named_parameters() if not name.startswith("encoder.")]
    opt = torch.optim.Adam(params, lr=args.lr, eps=1e-5)
    feat = (cfg.agent.backbone_planes * 8, *policy.visual_shape[1:])
    T, N, g = args.chunk_steps, args.envs, torch.Generator().manual_seed(1)
    t0, update = time.time(), 0
    while update < args.updates:
        gps, compass, prev = episodes(args.episode_steps, N, g)
        goal = torch.zeros(N, 2)
        if args.goal:
            r, a = 1 + 4 * torch.rand(N, generator=g), 2 * math.pi * torch.rand(N, generator=g)
            goal = torch.stack([r * torch.cos(a), r * torch.sin(a)], -1)
        state = None
        for s in range(0, args.episode_steps, T):
            w = slice(s, s + T)
            obs = {"depth": torch.zeros(T, N, cfg.sim.height, cfg.sim.width, 1),
                   "backbone_features": (torch.randn(T, N, *feat, generator=g).abs() if args.noisy_features
                                         else torch.zeros(T, N, *feat)),
                   "pointgoal": goal.expand(T, N, 2),
                   "gps": gps[w], "compass": compass[w], "pointgoal_with_gps": goal - gps[w]}
            masks = torch.ones(T, N)
            masks[0] = 0.0 if s == 0 else 1.0
            out = policy(obs, prev[w], masks, state)
            state = {k: v.detach() for k, v in out["state"].items()}  # truncated BPTT, as in a PPO rollout
            terms = aux_losses(out, obs, masks, cfg.agent)
            loss = terms["gps"] + terms["compass"] + terms["delta_gps"] + terms["delta_compass"]  # §4 weights 1
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 0.5)
            opt.step()
            update += 1
            if update % args.every == 0:
                with torch.no_grad():
                    err = (out["gps_pred"] - obs["gps"]).norm(dim=-1).mean().item()
                    zero = obs["gps"].norm(dim=-1).mean().item()
                    cerr = torch.arccos(torch.cos(out["compass_pred"] - obs["compass"]).clamp(-1, 1)).mean().item()
                print(f"update {update}: GPS error {err:.3f} m (|GPS| {zero:.3f} m), compass error {cerr:.3f} rad, "
                      f"{time.time() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main()
