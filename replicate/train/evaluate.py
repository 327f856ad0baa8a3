"""`replicate eval`: run a checkpoint on an episode split with no privileged sensors; per-episode records and a
summary (mean and 95 % CI of Success, SPL, SoftSPL, DistanceToGoal).

The policy is rebuilt from the agent config stored in the checkpoint; the task setting (sim, task) comes from the
config given now, so an agent trained in one setting can be evaluated in another. Without `pointgoal_with_gps`
in the observations the IB latent is drawn from the prior at every step (docs/agent.md §3).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from replicate.agent.policy import Policy
from replicate.config import AgentConfig, from_dict
from replicate.errors import KitError
from replicate.io import atomic_write_json, atomic_write_text, load_checkpoint
from replicate.sim.world import World
from replicate.task.env import VectorPointNavEnv
from replicate.task.episodes import split_episodes
from replicate.task.metrics import EPISODE_KEYS, mean_ci
from replicate.train.rollouts import to_torch


def policy_from_checkpoint(ckpt: dict, cfg, path) -> tuple[Policy, str]:
    saved = ckpt.get("config", {})
    try:
        agent = from_dict(AgentConfig, saved.get("agent", {}), "agent")
    except KitError as e:
        raise KitError(f"{path}: incompatible checkpoint config ({e})") from None
    policy = Policy(agent, cfg.sim.height, cfg.sim.width)
    try:
        policy.load_state_dict(ckpt["policy"])
    except (KeyError, RuntimeError) as e:
        raise KitError(f"{path}: checkpoint does not fit this model at {cfg.sim.width}x{cfg.sim.height} "
                       f"({str(e).splitlines()[0][:160]})") from None
    goal_sensor = saved.get("train", {}).get("goal_sensor", "pointgoal")
    return policy, goal_sensor


def evaluate(cfg, checkpoint, out_dir=None, split: str | None = None, num_episodes: int | None = None) -> dict:
    torch.set_num_threads(max(1, cfg.train.threads))
    split = split or cfg.eval.split
    ckpt = load_checkpoint(checkpoint)
    policy, goal_sensor = policy_from_checkpoint(ckpt, cfg, checkpoint)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    policy.to(device).eval()
    episodes = split_episodes(cfg.data.episodes_dir, split)
    n = num_episodes if num_episodes is not None else cfg.eval.num_episodes
    if n:
        episodes = episodes[:n]
    num_envs = min(cfg.eval.num_envs, len(episodes))
    env = VectorPointNavEnv(cfg, episodes, num_envs, cfg.seed, World(cfg.sim, cfg.data.scenes_dir),
                            privileged=False, shuffle=False, goal_sensor=goal_sensor)
    gen = torch.Generator(device=device).manual_seed(cfg.seed)
    obs, _ = env.reset()
    state = policy.initial_state(num_envs, device)
    prev = torch.zeros(num_envs, dtype=torch.long, device=device)
    masks = torch.zeros(num_envs, device=device)
    records = []
    while env.active.any():
        with torch.no_grad():
            out = policy.act(to_torch(obs, device), prev, masks, state, deterministic=cfg.eval.deterministic,
                             generator=gen)
        state = out["state"]
        actions = out["actions"]
        obs, _, term, trunc, info = env.step(actions.cpu().numpy())
        done = term | trunc
        prev, masks = actions, torch.from_numpy((~done).astype(np.float32)).to(device)
        if "episode" in info:
            for i in np.flatnonzero(info["_episode"]):
                rec = {k: float(info["episode"][k][i]) for k in EPISODE_KEYS}
                rec.update(episode_id=info["episode"]["episode_id"][i], scene_id=info["episode"]["scene_id"][i],
                           steps=int(info["episode"]["steps"][i]), collisions=int(info["episode"]["collisions"][i]),
                           path_length=float(info["episode"]["path_length"][i]))
                records.append(rec)
    if not records:
        raise KitError(f"split '{split}': no episodes were evaluated")
    summary = {"split": split, "checkpoint": str(checkpoint), "episodes": len(records),
               "setting": {"allow_sliding": cfg.sim.allow_sliding, "actuation": cfg.sim.actuation,
                           "redwood": cfg.sim.redwood},
               **{k: mean_ci([r[k] for r in records]) for k in EPISODE_KEYS}}
    if out_dir is not None:
        out_dir = Path(out_dir)
        atomic_write_text(out_dir / f"eval_{split}_episodes.jsonl", "".join(json.dumps(r) + "\n" for r in records))
        atomic_write_json(out_dir / f"eval_{split}.json", summary)
    return summary


