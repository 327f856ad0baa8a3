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
from replicate.intervals import interval
from replicate.io import RUN_CHECKPOINT, atomic_write_json, atomic_write_text, load_checkpoint, load_error
from replicate.sim.world import World
from replicate.task.env import PRIVILEGED, VectorPointNavEnv
from replicate.task.episodes import split_episodes, spread_over_scenes
from replicate.task.metrics import EPISODE_KEYS
from replicate.task.odometry import dead_reckoning
from replicate.train.recorder import Recorder
from replicate.train.rollouts import to_torch
from replicate.train.runs import code_hash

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


def _setup(cfg, checkpoint, split: str, n):
    """(checkpoint dict, policy on its device, its goal sensor, the episodes, the env, the odometry tracker or None)."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 0:
        raise KitError(f"--episodes / eval.num_episodes must be an integer >= 0 (0 = the whole split), got {n!r}")
    ckpt = load_checkpoint(checkpoint)
    policy, goal_sensor = policy_from_checkpoint(ckpt, cfg, checkpoint)
    policy.to(torch.device("cuda" if torch.cuda.is_available() else "cpu")).eval()
    episodes = split_episodes(cfg.data.episodes_dir, split)
    if n and n < len(episodes):
        episodes = spread_over_scenes(episodes, n)
    num_envs = min(cfg.eval.num_envs, len(episodes))
    tracker = _odometry(cfg, goal_sensor, checkpoint, num_envs)
    env = VectorPointNavEnv(cfg, episodes, num_envs, cfg.seed, World(cfg.sim, cfg.data.scenes_dir),
                            privileged=False, shuffle=False, goal_sensor="pointgoal" if tracker else goal_sensor)
    return ckpt, policy, episodes, env, tracker


def evaluate(cfg, checkpoint, out_dir=None, split: str | None = None, num_episodes: int | None = None,
             trace=0, probe=None, depth: bool = False, until_traced: bool = False) -> dict:
    """Run `checkpoint` on num_episodes (0 = all) of the split, taken round-robin over its scenes; with out_dir, write
    the per-episode records and the summary (with the checkpoint's training frames) there.

    trace=K (or a list of indices into the evaluated episodes) also returns, under "trajectories", what happened
    step by step in those episodes (train/recorder.py: the path, actions, collisions, an aux agent's belief; with
    `depth` the frames too). probe(policy, seen, prev, masks, state, draw), called after each `act` with that step's
    inputs (the memory before it, the generator state its IB draw came from), returns one record per env, kept per
    traced step under "probed" (the wall probe). until_traced: stop once the traced episodes have ended (`replicate
    video`; no records are written). Every episode runs as in the whole eval, whatever is traced: the same envs,
    the same draws (docs/grid.md §3)."""
    torch.set_num_threads(max(1, cfg.train.threads))
    split = split or cfg.eval.split
    ckpt, policy, episodes, env, tracker = _setup(cfg, checkpoint, split, num_episodes if num_episodes is not None
                                                  else cfg.eval.num_episodes)
    device = next(policy.parameters()).device
    picked = range(trace) if isinstance(trace, int) else trace
    gen = torch.Generator(device=device).manual_seed(cfg.seed)
    obs = _odometry_goal(env.reset()[0], tracker, cfg)
    rec = Recorder(env, {(e.scene_id, e.episode_id): e for e in (episodes[k] for k in picked if k < len(episodes))},
                   policy.cfg.use_aux, tracker, probe is not None, depth)
    state, prev = policy.initial_state(env.num_envs, device), torch.zeros(env.num_envs, dtype=torch.long, device=device)
    masks = torch.zeros(env.num_envs, device=device)
    while env.active.any() and not (until_traced and rec.traced_done()):
        seen, draw = to_torch(eval_observation(obs), device), gen.get_state() if probe else None
        with torch.no_grad():
            out = policy.act(seen, prev, masks, state, deterministic=cfg.eval.deterministic, generator=gen)
        rec.act(obs, out, probe(policy, seen, prev, masks, state, draw) if probe else None)
        before, actions = obs["depth"], out["actions"].cpu().numpy()
        obs, _, term, trunc, info = env.step(actions)
        done = term | trunc
        if tracker:  # the GPS+Compass agent's goal from the VO estimate in place of its sensor (docs/odometry.md §4)
            tracker.step(before, obs["depth"], actions, ~done, dead_reckoning(actions, cfg.sim.forward_step,
                                                                            cfg.sim.turn_angle))
            obs = _odometry_goal(obs, tracker, cfg)
        state, prev = out["state"], out["actions"]
        masks = torch.from_numpy((~done).astype(np.float32)).to(device)
        rec.step(info)
    return _summary(cfg, checkpoint, ckpt, split, episodes, rec, trace, out_dir if not until_traced else None)


def _odometry_goal(obs: dict, tracker, cfg) -> dict:
    """With eval.odometry: the goal from the VO estimate (all zeros at the start pose) in place of the sensor's."""
    return {**obs, "pointgoal": tracker.pointgoal(obs["pointgoal"], cfg.task.goal_coords)} if tracker else obs


def mean_half95(values, scenes) -> dict:
    """A metric over one run's episodes: its mean and the half-width of its 95 % interval, the kit's one interval
    (replicate/intervals.py, docs/grid.md §4: one seed, the episodes clustered by val scene); None for one episode."""
    est = interval(np.asarray(values, float)[None, :], scenes)
    half = est["hi"] - est["mean"]
    return {"mean": round(float(est["mean"]), 4), "half95": round(float(half), 4) if half == half else None}


def _summary(cfg, checkpoint, ckpt, split, episodes, rec, trace, out_dir) -> dict:
    """The split's summary (mean and 95 % CI per metric) with the traced trajectories; written to out_dir if given."""
    records = rec.records
    if not records:
        raise KitError(f"split '{split}': no episodes were evaluated")
    order = {(e.scene_id, e.episode_id): i for i, e in enumerate(episodes)}
    records.sort(key=lambda r: order[(r["scene_id"], r["episode_id"])])  # the split's order, not finishing order
    summary = {"split": split, "checkpoint": str(checkpoint), "frames": int(ckpt.get("frames", 0)),  # its training
               "episodes": len(records), "code_hash": code_hash(),  # the code that evaluated it (docs/grid.md §3)
               "setting": {"allow_sliding": cfg.sim.allow_sliding, "actuation": cfg.sim.actuation,
                           "redwood": cfg.sim.redwood},
               "goal_sensor": rec.env.goal_sensor,  # pointgoal_with_gps_compass: a GPS+Compass agent with its sensor
               **({"odometry": cfg.eval.odometry} if cfg.eval.odometry else {}),
               **{k: mean_half95([r[k] for r in records], [r["scene_id"] for r in records]) for k in EPISODE_KEYS}}
    if trace:
        summary["trajectories"] = sorted(rec.trajectories, key=lambda r: order[(r["scene_id"], r["episode_id"])])
    if out_dir is not None:
        out_dir = Path(out_dir)
        atomic_write_text(out_dir / f"eval_{split}_episodes.jsonl", "".join(json.dumps(r) + "\n" for r in records))
        atomic_write_json(out_dir / f"eval_{split}.json", {k: v for k, v in summary.items() if k != "trajectories"})
    return summary
