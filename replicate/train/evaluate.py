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
from replicate.io import RUN_CHECKPOINT, atomic_write_json, atomic_write_text, load_checkpoint, load_error
from replicate.sim.world import World
from replicate.task.env import PRIVILEGED, VectorPointNavEnv
from replicate.task.episodes import split_episodes, spread_over_scenes
from replicate.task.metrics import EPISODE_KEYS, mean_ci
from replicate.task.odometry import dead_reckoning
from replicate.task.sensors import from_start_frame
from replicate.train.rollouts import to_torch


EVAL_SENSORS = ("depth", "pointgoal")  # all the policy sees at eval: no GPS, no compass (paper Sec. 3)


def eval_observation(obs: dict) -> dict:
    """The allowed sensors of an eval observation, and only those; a privileged key from the env is a kit bug."""
    leaked = [k for k in PRIVILEGED if k in obs]
    if leaked:
        raise RuntimeError(f"eval env returned privileged sensors {leaked}; eval must run with privileged=False")
    return {k: obs[k] for k in EVAL_SENSORS}


def policy_from_checkpoint(ckpt: dict, cfg, path) -> tuple[Policy, str]:
    if "policy" not in ckpt:
        what = "a pretrain run's encoder.pt (the backbone only)" if "backbone" in ckpt else "no policy weights in it"
        raise KitError(f"{path}: not a run checkpoint, {what}: {RUN_CHECKPOINT}")
    saved = ckpt.get("config", {})
    try:
        agent = from_dict(AgentConfig, saved.get("agent", {}), "agent")
    except KitError as e:
        raise KitError(f"{path}: incompatible checkpoint config ({e})") from None
    policy = Policy(agent, cfg.sim.height, cfg.sim.width)
    try:
        policy.load_state_dict(ckpt["policy"])
    except (KeyError, RuntimeError) as e:
        sim = saved.get("sim", {})
        size = (sim.get("width"), sim.get("height"))
        todo = (f"the run was trained at {size[0]}x{size[1]}: pass --set sim.width={size[0]} --set "
                f"sim.height={size[1]}" if None not in size and size != (cfg.sim.width, cfg.sim.height) else
                "its saved agent config does not match its weights: pass a checkpoint.pt as the run wrote it")
        raise KitError(f"{path}: checkpoint does not fit this model at {cfg.sim.width}x{cfg.sim.height} "
                       f"({load_error(e)}); {todo}") from None
    goal_sensor = saved.get("train", {}).get("goal_sensor", "pointgoal")
    return policy, goal_sensor


def _odometry(cfg, goal_sensor: str, checkpoint, num_envs: int):
    """eval.odometry: the VO tracker that replaces a GPS+Compass agent's sensor (docs/odometry.md §4), or None."""
    if not cfg.eval.odometry:
        return None
    if goal_sensor != "pointgoal_with_gps_compass":
        raise KitError(f"eval.odometry: {checkpoint} is not a GPS+Compass agent (a `replicate pretrain` run); the "
                       f"odometry estimate replaces that agent's sensor")
    from replicate.agent.vo import OdometryTracker, load_vo

    return OdometryTracker(load_vo(cfg.eval.odometry), num_envs)


def evaluate(cfg, checkpoint, out_dir=None, split: str | None = None, num_episodes: int | None = None,
             trace: int = 0, probe=None) -> dict:
    """Run `checkpoint` on num_episodes (0 = all) of the split, taken round-robin over its scenes; with out_dir, write
    the per-episode records and the summary (with the checkpoint's training frames) there. trace=K also returns,
    under "trajectories", the agent's (x, z) positions step by step in the split's first K episodes (the top-down
    figure, Fig. A8), the action taken at each step and whether it collided, and for an agent with the aux losses
    its belief: where its GPS head puts it at each step it acts from (one point fewer than the path: none for the
    end). probe(policy, seen, prev, masks, state, draw), called after each `act` with that step's inputs (the memory
    before it, the generator state its IB draw came from), returns one record per env; each traced episode keeps its
    steps' records under "probed" (the wall probe)."""
    torch.set_num_threads(max(1, cfg.train.threads))
    split = split or cfg.eval.split
    n = num_episodes if num_episodes is not None else cfg.eval.num_episodes
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise KitError(f"--episodes / eval.num_episodes must be an integer >= 0 (0 = the whole split), got {n!r}")
    ckpt = load_checkpoint(checkpoint)
    policy, goal_sensor = policy_from_checkpoint(ckpt, cfg, checkpoint)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    policy.to(device).eval()
    episodes = split_episodes(cfg.data.episodes_dir, split)
    if n and n < len(episodes):
        episodes = spread_over_scenes(episodes, n)
    num_envs = min(cfg.eval.num_envs, len(episodes))
    tracker = _odometry(cfg, goal_sensor, checkpoint, num_envs)
    env = VectorPointNavEnv(cfg, episodes, num_envs, cfg.seed, World(cfg.sim, cfg.data.scenes_dir),
                            privileged=False, shuffle=False, goal_sensor="pointgoal" if tracker else goal_sensor)
    gen = torch.Generator(device=device).manual_seed(cfg.seed)
    obs, _ = env.reset()
    if tracker:  # the GPS+Compass agent's goal from the VO estimate (all zeros: the start pose) in place of the sensor
        obs = {**obs, "pointgoal": tracker.pointgoal(obs["pointgoal"], cfg.task.goal_coords)}
    state = policy.initial_state(num_envs, device)
    prev = torch.zeros(num_envs, dtype=torch.long, device=device)
    masks = torch.zeros(num_envs, device=device)
    records = []
    by_key = {(e.scene_id, e.episode_id): e for e in episodes[:trace]}
    traced = set(by_key)
    paths = [[env.pos[i][[0, 2]].round(3).tolist()] for i in range(num_envs)]
    estimates = [list(p) for p in paths]  # with eval.odometry: the VO estimate of the position, step by step
    tracks_self = bool(traced) and policy.cfg.use_aux  # the trained GPS head: where the agent believes it is
    beliefs = [[] for _ in range(num_envs)]  # its predicted GPS at each step it acts on, as a world (x, z)
    taken = [[] for _ in range(num_envs)]  # per step: the action (0 STOP, 1 forward, 2 left, 3 right) and the hit
    hits = [[] for _ in range(num_envs)]
    records_of = [[] for _ in range(num_envs)]  # per step: the probe's record
    starts = [(env.start_pos[i].copy(), float(env.start_yaw[i])) for i in range(num_envs)]
    trajectories = []
    while env.active.any():
        seen, draw = to_torch(eval_observation(obs), device), gen.get_state() if probe else None
        with torch.no_grad():
            out = policy.act(seen, prev, masks, state, deterministic=cfg.eval.deterministic, generator=gen)
        probed = probe(policy, seen, prev, masks, state, draw) if probe else None
        state = out["state"]
        actions = out["actions"]
        if tracks_self:  # the prediction for the position the agent acts from (docs/grid.md §3: trajectories)
            gps = out["gps_pred"].cpu().numpy()
            for i in np.flatnonzero(env.active):
                beliefs[i].append(from_start_frame(*starts[i], gps[i])[[0, 2]].round(3).tolist())
        before = obs["depth"]
        obs, _, term, trunc, info = env.step(actions.cpu().numpy())
        done = term | trunc
        if tracker:
            a = actions.cpu().numpy()
            tracker.step(before, obs["depth"], a, ~done, dead_reckoning(a, cfg.sim.forward_step, cfg.sim.turn_angle))
            obs = {**obs, "pointgoal": tracker.pointgoal(obs["pointgoal"], cfg.task.goal_coords)}
        prev, masks = actions, torch.from_numpy((~done).astype(np.float32)).to(device)
        ended = info["_episode"] if "episode" in info else np.zeros(num_envs, bool)
        if traced:
            a = actions.cpu().numpy()
            for i in np.flatnonzero(info["active"] & ~ended):
                paths[i].append(info["position"][i][[0, 2]].round(3).tolist())
            for i in np.flatnonzero(info["active"] | ended):  # an ended env's last hit: its count less the ones before
                taken[i].append(int(a[i]))
                hits[i].append(bool(info["episode"]["collisions"][i] > sum(hits[i])) if ended[i]
                               else bool(info["is_collision"][i]))
                if probe:
                    records_of[i].append(probed[i])
            if tracker:
                for i in np.flatnonzero(info["active"] | ended):
                    estimates[i].append(from_start_frame(*starts[i], tracker.last[i])[[0, 2]].round(3).tolist())
        for i in np.flatnonzero(ended):
            rec = {k: float(info["episode"][k][i]) for k in EPISODE_KEYS}
            rec.update(episode_id=info["episode"]["episode_id"][i], scene_id=info["episode"]["scene_id"][i],
                       steps=int(info["episode"]["steps"][i]), collisions=int(info["episode"]["collisions"][i]),
                       path_length=float(info["episode"]["path_length"][i]))
            records.append(rec)
            if (rec["scene_id"], rec["episode_id"]) in traced:
                ep = by_key[(rec["scene_id"], rec["episode_id"])]
                trajectories.append({**rec, "start": list(ep.start_position), "goal": list(ep.goal_position),
                                     "agent": paths[i] + [info["episode"]["position"][i][[0, 2]].round(3).tolist()],
                                     "actions": taken[i], "collided": hits[i],
                                     **({"probed": records_of[i]} if probe else {}),
                                     **({"estimate": estimates[i]} if tracker else {}),
                                     **({"believed": beliefs[i]} if tracks_self else {})})
            paths[i] = [info["position"][i][[0, 2]].round(3).tolist()]  # the next episode's start
            estimates[i], starts[i] = list(paths[i]), (env.start_pos[i].copy(), float(env.start_yaw[i]))
            beliefs[i], taken[i], hits[i], records_of[i] = [], [], [], []
    if not records:
        raise KitError(f"split '{split}': no episodes were evaluated")
    order = {(e.scene_id, e.episode_id): i for i, e in enumerate(episodes)}
    records.sort(key=lambda r: order[(r["scene_id"], r["episode_id"])])  # the split's order, not finishing order
    summary = {"split": split, "checkpoint": str(checkpoint), "frames": int(ckpt.get("frames", 0)),  # its training
               "episodes": len(records),
               "setting": {"allow_sliding": cfg.sim.allow_sliding, "actuation": cfg.sim.actuation,
                           "redwood": cfg.sim.redwood},
               **({"odometry": cfg.eval.odometry} if cfg.eval.odometry else {}),
               **{k: mean_ci([r[k] for r in records]) for k in EPISODE_KEYS}}
    if trace:
        trajectories.sort(key=lambda r: order[(r["scene_id"], r["episode_id"])])
        summary["trajectories"] = trajectories
    if out_dir is not None:
        out_dir = Path(out_dir)
        atomic_write_text(out_dir / f"eval_{split}_episodes.jsonl", "".join(json.dumps(r) + "\n" for r in records))
        atomic_write_json(out_dir / f"eval_{split}.json", {k: v for k, v in summary.items() if k != "trajectories"})
    return summary


